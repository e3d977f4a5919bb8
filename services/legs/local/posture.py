"""Where each leg's stroke is centred: the legs beside a lost leg step towards the gap
(docs/behaviours.md, "a disabled leg").

Not one of Cruse's rules: a posture change of ours, measured (docs/behaviours.md). With a middle
leg lost the front and hind legs of its side, stepping around their usual centres, leave a long
gap between their feet over which the body tips; with a hind leg lost nothing stands under that
rear corner. So the centre of a leg's stroke moves by ``GaitConfig.gap_shift`` stroke units
towards a disabled neighbour on its side: backwards when the leg behind it is lost, forwards
when the leg in front of it is. The middle leg in front of a lost hind leg moves back by
``gap_shift_hind``, further: it takes over the rear of the body. Which legs are lost the leg
learns from its neighbours' ``legs/<j>/behaviour`` messages (``disabled``), as for the Cruse
rules, so one process and six agree. The motor layer moves the leg's rest posture to the centre;
the behaviours sense the foot relative to it. The centre moves at the step widths' rate
(``shared.stroke_rate``), so a lost leg learned of at the first tick shifts the posture smoothly.
"""

from __future__ import annotations

from .cruse import ANTERIOR, POSTERIOR, SEGMENT, Neighbours


def gap_centre(leg: int, states: Neighbours, shift: float, shift_hind: float) -> float:
    """The stroke centre leg ``leg`` steps around (stroke units, + forward): ``+shift`` with the
    leg in front of it on its side lost, ``-shift`` with the leg behind it lost (``-shift_hind``
    where that is a hind leg), their sum with both."""
    def lost(j: int | None) -> bool:
        b = states.get(j) if j is not None else None
        return b is not None and b.disabled

    behind = POSTERIOR.get(leg)
    back = (shift_hind if SEGMENT[behind] == "hind" else shift) if behind is not None and lost(behind) else 0.0
    return (shift if lost(ANTERIOR.get(leg)) else 0.0) - back
