"""Key expressions of phasmid: ``phasmid/<robot>/<topic>``, built for one robot.

A topic is named once, as its pattern in the topic table (shared/schema/topics.py) and the
dataflow; ``Keys.key`` puts the robot's prefix before it (nodes never do: their host adds it).
The builders below are the keys of the processes themselves, which are no topics of the table:
bundles, logs, liveliness, status and the run's configuration.
"""

from __future__ import annotations

from typing import Final

ROOT: Final = "phasmid"


def keys_of(key: str) -> Keys | None:
    """The key builders of the robot a full key belongs to (None for a key outside phasmid's or a
    robot wildcard)."""
    parts = key.split("/", 2)
    if len(parts) < 3 or parts[0] != ROOT or "*" in parts[1]:
        return None
    return Keys(parts[1])


class Keys:
    """Key builders for one robot."""

    def __init__(self, robot: str) -> None:
        self.robot = robot
        self.prefix = f"{ROOT}/{robot}"

    def key(self, suffix: str) -> str:
        """Full key of a topic suffix, e.g. ``sim/clock`` -> ``phasmid/lauron/sim/clock``."""
        return f"{self.prefix}/{suffix}"

    def suffix(self, key: str) -> str:
        """Inverse of ``key``; raises ValueError for a key of another robot."""
        head = self.prefix + "/"
        if not key.startswith(head):
            raise ValueError(f"{key} is not below {self.prefix}")
        return key[len(head):]

    def bundle(self, process: str, nodes: list[str]) -> str:
        """Where ``process`` sends the per-tick messages of these nodes (dataflow names) as one bundle."""
        return self.key("/".join(["bundle", process, *nodes]))

    # process infrastructure
    def log(self, process: str) -> str:
        return self.key(f"log/{process}")

    def alive(self, process: str) -> str:
        return self.key(f"alive/{process}")

    @property
    def run_config(self) -> str:
        """Queryable: the run's configuration, served by the launcher that owns the run."""
        return self.key("run/config")

    @property
    def run_owner(self) -> str:
        """Liveliness token of the launcher that owns the run (joined launchers stop when it goes)."""
        return self.key("run/owner")

    @property
    def alive_all(self) -> str:
        return self.key("alive/*")

    def status(self, process: str) -> str:
        """Queryable: a process's status (JSON)."""
        return self.key(f"status/{process}")

    def viz(self, name: str) -> str:
        """A derived Foxglove channel (``transforms``, ``robot``, ``world``, ``log``): recordings and the view only."""
        return self.key(f"viz/{name}")

    @property
    def recording_unlisted(self) -> str:
        """In recordings only: the samples of keys without a channel of their own, with their key."""
        return self.key("recording/unlisted")

    @property
    def all(self) -> str:
        return self.key("**")
