"""Which run a sample belongs to: every process of a run attaches the run's id (``run.id``) to
what it publishes, and drops a sample that names another run, with a ``rejected_input`` event
(a process left over from an earlier run, a second launcher's services on the same router).
A sample that names no run (a person's ``zenoh put``, ``phasmid cmd``) is judged by its content
alone."""

from __future__ import annotations

import functools

import zenoh

from phasmid.shared.runtime.codec import Rejection

RUN_ATTACHMENT = b"run="  # then the run's id


@functools.cache
def run_attachment(run_id: str) -> bytes | None:
    """What a run's samples carry beside their payload (None outside a run: nothing)."""
    return RUN_ATTACHMENT + run_id.encode() if run_id else None


def foreign_run(sample: zenoh.Sample, run_id: str) -> Rejection | None:
    """Why a sample is not this run's (None: it is, or it does not say): it names another run."""
    attachment = sample.attachment
    if not run_id or attachment is None:
        return None
    data = attachment.to_bytes()
    if data == run_attachment(run_id) or not data.startswith(RUN_ATTACHMENT):
        return None
    other = data[len(RUN_ATTACHMENT):][:64].decode(errors="replace")
    return Rejection(f"from another run ({other}; this run is {run_id})", "attachment", other)
