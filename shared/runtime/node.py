"""The shape every lockstep service shares: its inputs from the dataflow (shared/schema/dataflow.py),
its outputs declared, the liveliness token, then one step per tick.

A service describes its work as ``step(tick, stamp, inputs)`` returning the (key, message) pairs
of that tick; ``run_lockstep`` wires it and runs it until the service stops. ``stamp`` is the
tick's simulated time (tick x the control tick). Services with more than one participant (the
Braitenberg vehicle's clock and camera) or that drive the clock (the sim) keep their own loop.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from phasmid.shared.runtime.lockstep import Participant, node_inputs
from phasmid.shared.runtime.service import Service

Step = Callable[[int, float, dict[str, Any]], Iterable[tuple[str, Any]]]


def run_lockstep(svc: Service, node: str, outputs: Iterable[str], step: Step, **expand: Any) -> int:
    """Run ``step`` once per tick with the inputs ``node`` declares (``legs=``, ``sources=`` as in
    ``dataflow.inputs``), publishing what it returns on the declared ``outputs``; 0 at the end."""
    part = Participant(svc, node_inputs(svc, node, **expand), node)
    for key in outputs:
        part.output(key)
    svc.announce()
    dt = svc.config.tick_dt
    for tick, inputs in part.ticks():
        for key, msg in step(tick, round(tick * dt, 9), inputs):
            part.publish(tick, key, msg)
        svc.status["tick"] = tick
    return 0
