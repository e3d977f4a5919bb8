"""A segment file written by a thread of its own, so the recorder's loop never waits for the disk.

A slow or full disk used to block the loop in ``write``; zenoh's queue then filled and held up
the router, and with it every publisher: a realtime robot stalled because its recording did.
Here ``write`` only queues the bytes (the MCAP writer's chunks, each up to
``recorder.chunk_size``) and a thread writes them in order. The recorder asks ``backlog`` before
each message and drops the message, counted, while the disk is that far behind. A failed write
(ENOSPC, EIO) is kept and raised by the next ``write`` or ``flush``, so the loop learns of it
without waiting.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import BinaryIO


class WriteBehind:
    """A binary file's ``write``/``tell``/``flush``/``close`` with the writing done by a thread."""

    def __init__(self, f: BinaryIO) -> None:
        self._f = f
        self._queue: deque[bytes] = deque()
        self._cond = threading.Condition()
        self._position = 0  # bytes accepted: the offset the MCAP writer sees
        self.backlog = 0  # bytes accepted and not yet written
        self.error: OSError | None = None
        self._closing = False
        self._thread = threading.Thread(target=self._run, name="recorder-write-behind", daemon=True)
        self._thread.start()

    def write(self, data: bytes) -> int:
        """Queue ``data``; raises the error of an earlier write that failed."""
        if self.error is not None:
            raise self.error
        data = bytes(data)
        with self._cond:
            self._queue.append(data)
            self.backlog += len(data)
            self._position += len(data)
            self._cond.notify()
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing to wait for (the thread writes as bytes come); raises a failed write's error."""
        if self.error is not None:
            raise self.error

    def drain(self, timeout: float) -> None:
        """Wait until what is queued is written (at most ``timeout`` s); raises a failed write's error."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self.backlog and self.error is None and time.monotonic() < deadline:
                self._cond.wait(0.05)
        self.flush()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closing:
                    self._cond.wait()
                if not self._queue:
                    return
                data = self._queue.popleft()
            try:
                if self.error is None:
                    self._f.write(data)
                    self._f.flush()  # to the kernel: a SIGKILL of the recorder loses nothing written
            except OSError as e:
                self.error = e
            with self._cond:
                self.backlog -= len(data)
                self._cond.notify_all()

    def close(self, timeout: float = 10.0) -> None:
        """Write what is queued (at most ``timeout`` s), then close the file; raises a failed
        write's error after closing."""
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout)
        try:
            self._f.close()
        except OSError as e:
            self.error = self.error or e
        if self.error is not None:
            raise self.error
