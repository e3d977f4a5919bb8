"""The short fuzzing profile (tests/fuzz_harness.py; ``make fuzz`` is the long one): generated
payloads on every consumed key of a real run cost nothing, in lockstep and in realtime."""

from __future__ import annotations

import pytest
from fuzz_harness import REAL_KINDS, fuzz_lockstep, fuzz_realtime, report

pytestmark = pytest.mark.e2e


def test_fuzzed_lockstep_run_finishes_with_the_same_sim_joints_as_an_unfuzzed_one(tmp_path):
    v = fuzz_lockstep(tmp_path, count=1500, duration=20.0)  # at up to 4.3x realtime: ~5 s to fuzz in
    print(report([v]))
    # as many as the run lasted for at the fuzzer's rate (900 to 1,200 here): enough of every kind
    assert sum(v.sent.by_kind.values()) > 300 and len(v.sent.by_kind) == 12, v.sent.by_kind
    # each kind that mutates a real message did mutate real ones (learnt from inside the bundles)
    assert all(v.sent.real_by_kind[k] > 0 for k in REAL_KINDS), v.sent.real_by_kind
    assert v.crashes == 0 and v.wedges == 0, v.detail
    assert v.identical, v.detail
    assert sum(v.rejected.values()) > 100, v.rejected  # the consumers saw them and said so


def test_a_realtime_robot_walks_on_while_fuzzed(tmp_path):
    v = fuzz_realtime(tmp_path, count=1200, rate=400.0)
    print(report([v]))
    assert v.crashes == 0, v.detail
    assert v.wedges == 0, f"walked {v.walked_m} m while fuzzed"
    assert sum(v.rejected.values()) > 100, v.rejected
    assert all(v.sent.real_by_kind[k] > 0 for k in REAL_KINDS), v.sent.real_by_kind
    assert all(g < 150 for g in v.memory_growth_mb.values()), v.memory_growth_mb
