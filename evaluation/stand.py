"""Standing and sweep summary of a recording (the foundation demo's evaluation)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from phasmid.shared.world import robot as R

from .reader import Recording

HEIGHT_TOLERANCE = 0.03  # m, the foundation issue's acceptance band around the standing height


@dataclass
class StandSummary:
    ticks: int
    height_mean: float
    height_min: float
    height_max: float
    feet_in_contact_at_2s: int
    body_contact_ticks: int
    beta_range: list[float]
    channels: dict[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return (abs(self.height_mean - R.standing_height()) <= HEIGHT_TOLERANCE
                and self.feet_in_contact_at_2s == R.LEG_COUNT and self.body_contact_ticks == 0)

    def text(self) -> str:
        lines = [
            f"ticks recorded:           {self.ticks}",
            f"body height (m):          mean {self.height_mean:.3f}, min {self.height_min:.3f}, max {self.height_max:.3f}"
            f"  (standing {R.standing_height():.3f} ± {HEIGHT_TOLERANCE})",
            f"feet in contact at 2 s:   {self.feet_in_contact_at_2s}/6",
            f"ticks with body contact:  {self.body_contact_ticks}",
            "beta swept (rad):         " + ", ".join(f"leg {i} {r:.2f}" for i, r in enumerate(self.beta_range)),
            f"channels:                 {len(self.channels)} ("
            + ", ".join(f"{k} {v}" for k, v in sorted(self.channels.items()) if not k.startswith("log/")) + ")",
            f"verdict:                  {'PASS' if self.ok else 'FAIL'}",
        ]
        return "\n".join(lines)


def summarise(path: Path | list[Path]) -> StandSummary:
    """Heights, contacts and joint ranges from sim/pose, sim/contacts and sim/joints."""
    with Recording(path) as rec:
        z, feet_2s, body = [], 0, 0
        beta: list[list[float]] = [[] for _ in range(R.LEG_COUNT)]
        ticks = 0
        for suffix, msg, _ in rec.messages("sim/pose", "sim/contacts", "sim/joints"):
            if suffix == "sim/pose":
                z.append(msg.pose.position.z)
                ticks += 1
            elif suffix == "sim/contacts":
                body += msg.body_contact
                if abs(msg.stamp - 2.0) < 1e-9:
                    feet_2s = sum(msg.contact)
            else:
                for i in range(R.LEG_COUNT):
                    beta[i].append(msg.position[i][2])
        zs = np.array(z[len(z) // 10:] or [0.0])
        return StandSummary(
            ticks=ticks, height_mean=float(zs.mean()), height_min=float(zs.min()), height_max=float(zs.max()),
            feet_in_contact_at_2s=feet_2s, body_contact_ticks=body,
            beta_range=[float(np.ptp(b)) if b else 0.0 for b in beta],
            channels={k: c.count for k, c in rec.channels.items()},
        )
