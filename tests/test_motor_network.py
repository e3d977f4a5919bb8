"""The spiking motor primitives: the fast executor against nengo.Simulator, and the network
really computing the joint commands (accuracy, noise, gating)."""

from __future__ import annotations

import numpy as np
import pytest

from phasmid.services.legs.motor.executor import POPS, FastExecutor, NengoExecutor
from phasmid.services.legs.motor.network import base_trajectories, describe, ideal_command
from phasmid.services.legs.motor.params import MotorParams as MotorConfig
from phasmid.shared.settings.config import GaitConfig
from phasmid.shared.world import robot as R

GAIT = GaitConfig()
STAND = np.asarray(R.STANDING_POSE)


MOTOR = MotorConfig()


def _fast(legs, motor=MOTOR, seed=1):
    mn = describe(legs, motor, GAIT, seed)
    return mn, FastExecutor(mn, 0.001, motor.tau_rc, motor.tau_ref, motor.synapse)


def _drive(mn, u, active, s):
    """Set u for both primitives, activate one ("swing"/"stance"/None), step width s."""
    mn.u[:] = u
    mn.inhibition[:] = [0.0 if active == "swing" else 1.0, 0.0 if active == "stance" else 1.0] * len(mn.legs)
    mn.step_width[:] = s


def test_fast_executor_is_spike_for_spike_the_nengo_simulator():
    # Same built model (same seeds), same inputs: the spike trains of every population agree
    # and so does the goal-out. The two differ only in the order of floating-point additions,
    # which flips a spike only when a neuron lands within ~1e-15 of its threshold: over these
    # 1,500 steps none does, so the bound is exact equality of the spike counts and 1e-9 rad.
    legs = (0, 3)
    mn_f, fast = _fast(legs)
    mn_n = describe(legs, MotorConfig(), GAIT, 1)
    ref = NengoExecutor(mn_n, 0.001)
    rng = np.random.default_rng(7)
    for _tick in range(150):
        u, act, s = rng.uniform(0, 1), rng.choice(["swing", "stance", None]), rng.uniform(-1, 1)
        for mn in (mn_f, mn_n):
            _drive(mn, u, act, s)
        out_f, out_n = fast.run(10), ref.run(10)
        counts_f, counts_n = fast.take_counts(), ref.take_counts()
        for name in POPS:
            assert np.array_equal(counts_f[name], counts_n[name]), f"{name} spikes differ at tick {_tick}"
        assert np.abs(out_f - out_n).max() < 1e-9


def test_decoded_commands_follow_the_base_trajectories():
    mn, fast = _fast((1,))
    errs = []
    for kind in ("swing", "stance"):
        for u in np.linspace(0.05, 0.95, 10):
            _drive(mn, u, kind, 1.0)
            fast.run(200)  # let the synapses settle (5 ms, the lift's output 30 ms)
            out = np.mean([fast.run(1)[0] for _ in range(40)], axis=0)  # average the spike noise
            errs.append(np.abs(STAND + out - ideal_command(1, kind, u, 1.0, GAIT)).max())
    assert max(errs) < 0.06, f"decoded command off by up to {max(errs):.3f} rad"
    assert np.mean(errs) < 0.03


def test_fewer_neurons_make_the_commands_noisier():
    def noise(n):
        motor = MotorConfig(n_u=n, n_f=n, n_fore_aft=n, n_lift=n)
        mn, fast = _fast((2,), motor, seed=3)
        _drive(mn, 0.4, "swing", 1.0)
        fast.run(80)
        outs = np.array([fast.run(10)[0] for _ in range(60)])
        return float(np.abs(outs - (ideal_command(2, "swing", 0.4, 1.0, GAIT) - STAND)).mean())

    assert noise(12) > 2 * noise(200)


def test_the_lift_synapse_filters_a_stance_foots_spike_noise():
    # a stance foot held by its posture height: the lift's spike noise moves it on a stiff servo
    def beta_noise(lift_synapse):
        motor = MotorConfig(lift_synapse=lift_synapse)
        mn, fast = _fast((0,), motor, seed=2)
        _drive(mn, 0.5, "stance", 1.0)
        mn.elevate[:] = -0.1
        fast.run(200)
        return float(np.std([fast.run(10)[0][2] for _ in range(100)]))  # per 10 ms tick

    assert beta_noise(0.03) < 0.4 * beta_noise(0.005)


def test_goal_out_passes_the_active_primitive_and_holds_the_standing_pose_when_none_is():
    mn, fast = _fast((4,))
    _drive(mn, 0.5, "swing", 1.0)  # mid-swing: the lift is at its top
    fast.run(80)
    lifted = fast.run(10)[0]
    assert lifted[2] > 0.4  # beta raised by most of lift_beta (0.6)
    _drive(mn, 0.5, "stance", 1.0)  # the same u in stance: no lift, the foot on the ground
    fast.run(80)
    assert abs(fast.run(10)[0][2]) < 0.06
    _drive(mn, 0.5, None, 1.0)  # neither active (not walking): both g stages silent
    fast.run(500)  # the lift's 30 ms output synapse empties too
    fast.take_counts()
    assert np.abs(fast.run(10)[0]).max() < 1e-6
    counts = fast.take_counts()
    assert counts["lift"].sum() == 0 and counts["plus"].sum() == 0


def test_negative_step_width_is_the_backward_primitive():
    mn, fast = _fast((5,))
    outs = {}
    for s in (1.0, -1.0):
        _drive(mn, 0.1, "stance", s)  # early stance: the foot is in front when walking forward
        fast.run(80)
        outs[s] = np.mean([fast.run(1)[0] for _ in range(30)], axis=0)
    d_fwd, d_back = outs[1.0][0], outs[-1.0][0]
    assert np.sign(d_fwd) == -np.sign(d_back) and abs(d_fwd) > 0.08


def test_base_trajectories_match_the_spec():
    f = base_trajectories(np.array([0.0, 0.25, 0.5, 1.0]))
    assert f[:, 0] == pytest.approx([0.0, (1 - np.cos(np.pi / 4)) / 2, 0.5, 1.0])
    assert f[:, 1] == pytest.approx([0.0, 0.5, 1.0, 0.0], abs=1e-12)


def test_a_cached_network_is_the_one_the_builder_makes_and_a_warm_start_builds_nothing(tmp_path, monkeypatch):
    from phasmid.services.legs.motor.executor import build_model, built_parameters
    from phasmid.services.legs.motor.model_cache import leg_parameters
    from phasmid.shared.settings.config import build_config

    monkeypatch.setenv("PHASMID_CACHE_DIR", str(tmp_path))
    cfg = build_config(overrides=["run.seed=5"])
    said: list[str] = []
    cold, built = leg_parameters((1, 4), cfg, MOTOR, say=said.append)
    assert built == [1, 4] and "legs [1, 4]" in said[0]  # a cold start says what it builds
    warm, built = leg_parameters((4,), cfg, MOTOR)
    assert built == []  # leg 4 of the two-leg build serves a one-leg process too
    mn = describe((4,), MotorConfig(), cfg.gait, 5)
    direct = built_parameters(mn, build_model(mn, cfg.time.snn_dt))
    assert direct.keys() == warm.keys()
    for k in direct:
        assert np.array_equal(direct[k], warm[k]), k
        assert np.array_equal(cold[k][2:], warm[k]), k
    # another configuration is another file, not the stale one
    _, built = leg_parameters((4,), cfg, MotorConfig(synapse=0.006))
    assert built == [4]
    # an unreadable file (a process killed while writing) is built again
    for f in tmp_path.rglob("leg1-*.npz"):
        f.write_bytes(b"truncated")
    _, built = leg_parameters((1,), cfg, MOTOR)
    assert built == [1]


def test_a_legs_stroke_centre_moves_its_rest_posture_along_the_stroke(tmp_path, monkeypatch):
    from phasmid.services.legs.motor.layer import MotorLayer
    from phasmid.shared.schema import messages as m
    from phasmid.shared.settings.config import build_config

    monkeypatch.setenv("PHASMID_CACHE_DIR", str(tmp_path))
    cfg = build_config()
    layer = MotorLayer((3,), cfg)
    idle = m.BehaviourTrace(motivation=0.0, activity=0.0, reflection=1.0)

    def standing(centre: float) -> np.ndarray:
        b = m.LegBehaviour(tick=0, stamp=0.0, leg=3, swing=idle, stance=idle, phase="stance", u=0.0, centre=centre)
        layer.set_inputs({3: b})
        for _ in range(30):
            q, _counts = layer.step()
        return q[0]

    assert np.abs(standing(0.0) - STAND).max() < 1e-6  # no centre: the standing pose
    per_stroke = R.fore_aft_joints(R.LEGS[3], cfg.gait.protraction, cfg.gait.straight_stroke)
    assert np.allclose(standing(-0.4), STAND - 0.4 * per_stroke, atol=1e-6)  # 0.4 of a stroke further back
