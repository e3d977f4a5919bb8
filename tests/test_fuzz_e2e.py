"""The short fuzzing profile (tests/fuzz_harness.py; ``make fuzz`` is the long one): generated
payloads on every key a real run reads from the bus cost nothing, per layer and packed, in
lockstep and in realtime."""

from __future__ import annotations

import pytest
from fuzz_harness import PER_KEY_KINDS, REAL_KINDS, fuzz_lockstep, fuzz_realtime, reference_joints, report

pytestmark = pytest.mark.e2e

DURATION = 20.0  # simulated s: more than the fuzzed span (the fuzzer stops a run once it has sent)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> list[bytes]:
    """The unfuzzed run's sim/joints (packed; per layer they are the same bytes)."""
    return reference_joints(tmp_path_factory.mktemp("reference"), 3, DURATION)


def _reached_every_key_with_every_kind(v) -> None:
    print(report([v]))
    # every key this deployment reads from the bus got every per-key kind, and its consumers
    # read fuzzed payloads there (they rejected some)
    assert v.targets and not v.unreached(), v.unreached()
    assert all(v.sent.real_by_kind[k] > 0 for k in REAL_KINDS), v.sent.real_by_kind
    assert all(v.sent.by_key_kind[(k, kind)] > 0 for k in v.targets for kind in PER_KEY_KINDS)
    assert not v.crashes and v.wedges == 0, (v.crashes, v.detail)
    assert all(g < 150 for g in v.memory_growth_mb.values()), v.memory_growth_mb


@pytest.mark.parametrize("deployment", ["layers", "packed"])
def test_fuzzed_lockstep_run_keeps_the_sim_joints_of_an_unfuzzed_one(tmp_path, reference, deployment):
    v = fuzz_lockstep(tmp_path, count=1500, duration=DURATION, reference=reference, deployment=deployment)
    _reached_every_key_with_every_kind(v)
    assert v.identical, v.detail
    # the bus keys follow the deployment: packed, the legs' behaviours stay in the process
    if deployment == "packed":
        assert not {"legs/0/behaviour", "patterns/motivation", "control/drive"} & set(v.targets), sorted(v.targets)
    else:
        assert {"legs/0/behaviour", "sim/joints", "patterns/motivation", "control/drive"} <= set(v.targets)


def test_a_realtime_robot_walks_on_while_fuzzed(tmp_path):
    v = fuzz_realtime(tmp_path, count=1200, rate=400.0, deployment="layers")
    _reached_every_key_with_every_kind(v)
    assert v.wedges == 0, f"walked {v.walked_m} m while fuzzed"
