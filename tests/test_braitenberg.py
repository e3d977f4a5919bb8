"""The Braitenberg vehicle: red detection, the spiking circuit's behaviour, and experiment 5."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest
from bus_client import BusClient
from test_walking_e2e import packed_run

from phasmid.evaluation.reader import Recording
from phasmid.services.braitenberg.circuit import BraitenbergCircuit, command
from phasmid.services.braitenberg.params import BraitenbergParams as BraitenbergConfig
from phasmid.services.braitenberg.vision import Fractions, fractions, frame_problem, red_mask
from phasmid.shared.schema import messages as m

CFG = BraitenbergConfig()


def _image(rgb: np.ndarray) -> m.CameraImage:
    h, w, _ = rgb.shape
    return m.CameraImage(tick=0, stamp=0.0, timestamp=m.Time(sec=0, nsec=0), width=w, height=h, step=3 * w,
                         data=rgb.astype(np.uint8).tobytes())


def test_red_mask_takes_red_and_nothing_else():
    px = np.array([[[220, 10, 10], [120, 20, 30], [20, 20, 200], [200, 180, 20]],
                   [[20, 5, 5], [250, 250, 250], [200, 60, 150], [40, 180, 40]]], dtype=np.uint8)
    assert red_mask(px).tolist() == [[True, True, False, False], [False, False, False, False]]


def test_fractions_of_each_half():
    img = np.full((48, 64, 3), 90, dtype=np.uint8)
    img[10:20, 4:12] = [230, 0, 0]  # 80 red pixels in the left half
    f = fractions(_image(img))
    assert f.red_left == pytest.approx(80 / (48 * 32)) and f.red_right == 0.0
    assert f.non_red == pytest.approx(1 - 80 / (48 * 64))


def test_a_frame_whose_size_does_not_add_up_is_refused():
    good = _image(np.zeros((4, 6, 3)))
    assert frame_problem(good) == ""
    assert "step" in frame_problem(msgspec.structs.replace(good, step=10))
    assert "bytes" in frame_problem(msgspec.structs.replace(good, data=good.data[:-3]))


def _settle(c: BraitenbergCircuit, f: Fractions, seconds: float = 3.0):
    c.set_input(f)
    reading = None
    for _ in range(round(seconds / 0.01)):
        reading = c.step(0.01)
    return reading


def test_go_on_neuron_fires_tonically_near_17_hz_with_no_input():
    c = BraitenbergCircuit(CFG, seed=5)
    spikes = sum(_settle(c, Fractions(0.0, 0.0, 0.0), 0.01).spikes[5] for _ in range(200))
    assert 12 <= spikes / 2.0 <= 22  # Hz over 2 s: V_th below rest, 10 ms refractory, reset -61.6 mV


def test_searching_turns_from_the_tonic_neuron_without_any_noise():
    # no camera input at all: every Poisson generator silent. The spin comes from neuron 5's
    # intrinsic firing, the same for every seed (noise plays no part in starting the search)
    outputs = set()
    for seed in (1, 2):
        c = BraitenbergCircuit(CFG, seed=seed)
        r = _settle(c, Fractions(0.0, 0.0, 0.0), 3.0)
        assert command(r.left, r.right, CFG)[:2] == ("left", 1.0)
        outputs.add((round(r.left, 9), round(r.right, 9)))
    assert len(outputs) == 1


def test_the_circuit_stepped_in_run_contexts_spikes_as_with_a_simulate_per_tick():
    rng = np.random.default_rng(1)
    frames = [Fractions(*map(float, f)) for f in rng.uniform(0, 1, (40, 3))]
    ticks = 600  # 10 ms each; a new input every 10 ticks, and a stretch without one (a blind camera)

    def view(i: int) -> Fractions:
        return frames[min(i // 10, 25)]

    c = BraitenbergCircuit(CFG, seed=3)
    stepped = []
    for i in range(ticks):
        c.set_input(view(i))
        r = c.step(0.01)
        stepped.append((r.spikes, r.v))
    c.close()
    ref = BraitenbergCircuit(CFG, seed=3)  # the same network again, a Simulate per tick
    nest, first = ref.nest, ref.neurons[0].global_id
    simulated = []
    for i in range(ticks):
        f = view(i)
        ref.gen_left.rate, ref.gen_right.rate = f.red_left * CFG.red_rate, f.red_right * CFG.red_rate
        ref.gen_non_red.rate = f.non_red * CFG.non_red_rate
        nest.Simulate(10.0)
        senders = np.asarray(ref.recorder.get("events")["senders"], dtype=int)
        ref.recorder.n_events = 0
        simulated.append((np.bincount(senders - first, minlength=8)[:8].tolist(),
                          [float(x) for x in ref.neurons.get("V_m")]))
    assert sum(sum(s) for s, _v in stepped) > 1000
    assert stepped == simulated


def test_no_red_spins_red_ahead_walks_red_right_turns_right():
    circuit = BraitenbergCircuit(CFG, seed=3)  # NEST has one kernel per process: one circuit at a time
    r = _settle(circuit, Fractions(0.0, 0.0, 1.0))
    assert command(r.left, r.right, CFG)[:2] == ("left", 1.0)  # spin on the spot
    r = _settle(circuit, Fractions(0.2, 0.2, 0.8))
    assert command(r.left, r.right, CFG)[0] == "forward"
    r = _settle(circuit, Fractions(0.0, 0.08, 0.96))
    assert command(r.left, r.right, CFG)[0] == "right"


@pytest.mark.e2e
@pytest.mark.parametrize("pattern", ["cpg", "cruse"])
def test_braitenberg_finds_the_red_target_turning_first(tmp_path, pattern):
    rc, result, out = phasmid_run_cam(tmp_path, "braitenberg", "--pattern", pattern)
    assert rc == 0, out
    mt = result["metrics"]
    assert mt["target_surface_distance_min"] <= 1.0 and mt["turned_before_red_deg"] >= 30
    # the sequence: no red -> spin (output 7 dominant, go-on 5 active) -> red seen (red inputs
    # fire, go-on silent) -> approach (both outputs, forward)
    with Recording(result["recording"]) as rec:
        rows = [n for _s, n, _ in rec.messages("braitenberg/neurons")]
        reached = [e.tick for _s, e, _ in rec.messages("experiment/events") if e.event == "step"][-1]
        ends = [e.end_tick for _s, e, _ in rec.messages("experiment/end")]
        last = max(c.tick for _s, c, _ in rec.messages("sim/clock"))
    # the run ended 3 s (end_after) after the step that stopped the robot at the target, not at 60 s
    assert ends == [reached + 300] and last == reached + 300 < 6000
    first_red = next(i for i, n in enumerate(rows) if n.red_left + n.red_right > 0)
    blind = rows[50:first_red]
    assert sum(n.spikes[7] for n in blind) > 5 * (1 + sum(n.spikes[6] for n in blind))
    assert sum(n.spikes[5] for n in blind) > 0
    seeing = [n for n in rows[first_red:] if n.red_left + n.red_right > 0.01]
    assert sum(n.spikes[0] + n.spikes[1] + n.spikes[2] + n.spikes[3] for n in seeing) > 0
    assert sum(n.spikes[5] for n in seeing) < 0.2 * max(1, sum(n.spikes[5] for n in blind)) * len(seeing) / len(blind)
    assert any(n.forward > 0.25 for n in seeing)


def phasmid_run_cam(tmp_path, name: str, *extra: str):
    """phasmid run, packed, with the camera on (the Braitenberg vehicle needs it)."""
    return packed_run(tmp_path, name, "--set", "sim.camera.enabled=true", *extra)


@pytest.mark.e2e
@pytest.mark.parametrize("variant, pattern", [("left", "cpg"), ("right", "cpg"), ("distractor", "cpg"),
                                              ("left", "cruse"), ("right", "cruse"), ("distractor", "cruse")])
def test_braitenberg_variants_pass(tmp_path, variant, pattern):
    rc, result, out = phasmid_run_cam(tmp_path, "braitenberg", "--variant", variant, "--pattern", pattern)
    assert rc == 0 and result["pass"], out


@pytest.mark.e2e
@pytest.mark.parametrize("pattern", ["cpg", "cruse"])
def test_braitenberg_reaches_a_target_8_m_away(tmp_path, pattern):
    rc, result, out = phasmid_run_cam(tmp_path, "braitenberg", "--variant", "far", "--pattern", pattern)
    assert rc == 0, out
    assert result["metrics"]["target_surface_distance_start"] == pytest.approx(8.0, abs=0.05)


@pytest.mark.e2e
def test_a_run_that_ends_early_is_reproducible_tick_for_tick(tmp_path):
    """The early end (end_after) comes over the bus: two runs with one seed end at the same tick
    with identical per-tick payloads."""
    payloads = []
    for i in range(2):
        _rc, result, out = phasmid_run_cam(tmp_path / str(i), "braitenberg", "--place", "target=0@2")
        assert result["metrics"]["target_surface_distance_min"] <= 1.0, out
        with Recording(result["recording"]) as rec:
            payloads.append({s: [msgspec.json.encode(x) for _s, x, _ in rec.messages(s)]
                             for s in ("sim/clock", "sim/joints", "legs/0/command", "control/drive")})
    assert len(payloads[0]["sim/clock"]) < 2000  # ended soon after reaching the target 1 m ahead
    assert payloads[0] == payloads[1]


@pytest.mark.e2e
def test_malformed_frames_and_a_lost_camera_are_reported_and_send_no_motion(procs):
    over = ("time.mode=realtime",)
    procs.start("braitenberg", "phasmid.services", "--nodes", "braitenberg", overrides=over)
    procs.wait_alive("braitenberg")
    bus = BusClient(procs.config())
    procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=over, env={"VK_ICD_FILENAMES": "/nonexistent.json"})
    try:
        # the sim found no render device: the vehicle says so and releases control
        assert bus.wait_for(lambda: any(e.event == "camera_lost" for e in bus.logs("braitenberg")), timeout=20)
        lost = next(e for e in bus.logs("braitenberg") if e.event == "camera_lost")
        assert lost.level == "error" and "no camera" in lost.message
        assert bus.wait_for(lambda: bus.count("control/cmd/braitenberg") > 5)
        cmds = [msgspec.json.decode(b, type=m.ControlCommand) for b in bus.samples["control/cmd/braitenberg"]]
        assert all(c.release for c in cmds)
        assert any(e.event == "camera_disabled" for e in bus.logs("sim"))
        # malformed frames on the camera topic: rejected with the field that is wrong
        frame = _image(np.zeros((48, 64, 3)))
        bad_enc = msgspec.json.decode(msgspec.json.encode(frame))
        bad_enc["encoding"] = "bgr8"
        bus.put("sim/camera", msgspec.json.encode(bad_enc))
        bad_size = msgspec.json.decode(msgspec.json.encode(frame))
        bad_size["width"] = 0
        bus.put("sim/camera", msgspec.json.encode(bad_size))
        assert bus.wait_for(lambda: sum(e.event == "rejected_input" for e in bus.logs("braitenberg")) >= 2, timeout=10)
        paths = {e.path for e in bus.logs("braitenberg") if e.event == "rejected_input"}
        assert {"$.encoding", "$.width"} <= paths
        assert procs.procs["braitenberg"].poll() is None
    finally:
        bus.close()
