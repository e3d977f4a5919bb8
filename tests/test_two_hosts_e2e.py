"""Two hosts for real: the sim host (router, sim, recorder, experiment) and the brain host
(legs-local, legs-motor, patterns, control) in two network namespaces joined by a veth pair,
talking only through the router's address on that link (tests/netns.py); once over TLS with
certificates made by the test."""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from netns import can_make_namespaces, namespaces_left, two_hosts

from phasmid.evaluation.reader import Recording
from phasmid.shared.recording.segments import segments_of

pytestmark = [pytest.mark.e2e,
              pytest.mark.skipif(can_make_namespaces() is not None, reason=str(can_make_namespaces()))]

PORT = 17447  # inside the sim host's own namespace: nothing else listens there
BRAIN = "ground,legs-local,legs-motor,patterns,control"
PHASMID = [sys.executable, "-m", "phasmid.cli.main"]

EXPERIMENT = """name = "two-hosts"
description = "walk forward briefly (two-host test)"
duration = 6.0
world = "flat"

[[schedule]]
at = 0.3
command = { direction = "forward" }

[criteria]
distance = { min = 0.05 }
body_contact_ticks = { max = 0 }
"""


def _sim_payloads(path) -> dict[str, list[bytes]]:
    """Payloads of the sim's topics in a recording, per topic, in the order recorded."""
    out: dict[str, list[bytes]] = {}
    with open(path, "rb") as f:
        for _s, ch, msg in make_reader(f).iter_messages(log_time_order=False):
            if "/sim/" in ch.topic and not ch.topic.endswith(("camera", "world")):
                out.setdefault(ch.topic, []).append(msg.data)
    return out


def _brain_up(host, endpoint: str, run_dir, *extra: str, by_role: bool = False) -> subprocess.Popen:
    share = ["--role", "brain"] if by_role else ["--no-router", "--services", BRAIN]
    return subprocess.Popen(host.command(*PHASMID, "up", *share, "--router", endpoint, "--run-dir", str(run_dir), *extra),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _read_until(p: subprocess.Popen, marker: str, seen: list[str]) -> None:
    while True:
        line = p.stdout.readline()
        seen.append(line)
        if marker in line:
            return
        if not line:
            pytest.fail(f"no {marker!r} in the output:\n" + "".join(seen))


def test_a_lockstep_run_split_over_two_hosts_gives_the_one_host_payloads_through_a_partition(tmp_path):
    exp = tmp_path / "two-hosts.toml"
    exp.write_text(EXPERIMENT)
    common = ["run", str(exp), "--seed", "3", "--set", "sim.camera.enabled=false"]
    one = subprocess.run([*PHASMID, *common, "--run-dir", str(tmp_path / "one")], capture_output=True, text=True,
                         timeout=300)
    assert one.returncode == 0, one.stdout + one.stderr
    with two_hosts() as (sim_host, brain_host):
        endpoint = f"tcp/{sim_host.address}:{PORT}"
        owner = subprocess.Popen(sim_host.command(*PHASMID, *common, "--run-dir", str(tmp_path / "two"),
                                                  "--listen", endpoint, "--services", "sim,recorder"),
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        brain = _brain_up(brain_host, endpoint, tmp_path / "brain")
        seen: list[str] = []
        _read_until(brain, "Ctrl-C stops", seen)
        time.sleep(1.0)  # into the run, then a partition of 3 s: lockstep waits, then goes on
        sim_host.link(up=False)
        time.sleep(3.0)
        sim_host.link(up=True)
        out, _ = owner.communicate(timeout=300)
        assert owner.returncode == 0, out
        rest, _ = brain.communicate(timeout=60)  # it stops by itself once the run's owner has left
        brain_out = "".join(seen) + rest
    assert "joining the run of" in brain_out and "owner" in brain_out and "has left" in brain_out, brain_out
    assert namespaces_left() == []
    a, b = _sim_payloads(segments_of(tmp_path / "one" / "run.mcap")[0]), _sim_payloads(
        segments_of(tmp_path / "two" / "run.mcap")[0])
    assert len(a["phasmid/lauron/sim/joints"]) == 601
    for topic in a:
        assert a[topic] == b[topic], f"{topic} differs between the one-host and the two-host run"
    with Recording(segments_of(tmp_path / "two" / "run.mcap")) as rec:
        # the recorder recorded the configuration the brain host joined
        assert f"(configuration {rec.metadata()['run']['config_digest']})" in brain_out
        for suffix in ("legs/0/command", "legs/5/behaviour", "patterns/state", "control/drive", "log/legs-motor"):
            assert rec.has(suffix), f"the sim host's recording lacks {suffix} from the brain host"
        # the partition was a stall of the sim, naming what it waited for and who publishes it
        stalls = [e for _s, e, _t in rec.messages("log/sim") if e.event == "stall" and (e.tick or 0) > 20]
    assert stalls and "legs-motor" in stalls[0].message, [e.message for e in stalls]


def _certificates(folder: Path, address: str) -> tuple[Path, Path]:
    """A CA and the router's certificate for ``address``, made here with openssl; the zenoh
    configuration files of the sim host (router: key and certificate) and the brain host (the CA)."""
    def ssl(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=folder)

    ssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2",
        "-subj", "/CN=phasmid test CA")
    ssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "router.key", "-out", "router.csr", "-subj", "/CN=phasmid router")
    (folder / "san.cnf").write_text(f"subjectAltName=IP:{address}\n")
    ssl("x509", "-req", "-in", "router.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out", "router.pem",
        "-days", "2", "-extfile", "san.cnf")
    sim_side, brain_side = folder / "sim.json5", folder / "brain.json5"
    sim_side.write_text(f'{{ transport: {{ link: {{ tls: {{ root_ca_certificate: "{folder / "ca.pem"}", '
                        f'listen_private_key: "{folder / "router.key"}", listen_certificate: "{folder / "router.pem"}" }} }} }} }}\n')
    brain_side.write_text(f'{{ transport: {{ link: {{ tls: {{ root_ca_certificate: "{folder / "ca.pem"}" }} }} }} }}\n')
    return sim_side, brain_side


@pytest.mark.parametrize("transport", ["tcp", "tls"])
def test_a_realtime_walk_commanded_from_the_brain_host_is_recorded_on_the_sim_host(tmp_path, transport):
    with two_hosts() as (sim_host, brain_host):
        endpoint = f"{transport}/{sim_host.address}:{PORT}"
        sim_tls: list[str] = []
        brain_tls: list[str] = []
        if transport == "tls":
            sim_side, brain_side = _certificates(tmp_path, sim_host.address)
            sim_tls, brain_tls = ["--zenoh-config", str(sim_side)], ["--zenoh-config", str(brain_side)]
        # over TLS the hosts take their share from the deployment file's roles (the same services)
        by_role = transport == "tls"
        share = ["--role", "sim"] if by_role else ["--services", "sim,recorder"]
        sim_up = subprocess.Popen(sim_host.command(*PHASMID, "up", *share, "--listen", endpoint,
                                                   "--set", "sim.camera.enabled=false", "--run-dir", str(tmp_path / "sim"),
                                                   *sim_tls),
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        seen_sim: list[str] = []
        _read_until(sim_up, "Ctrl-C stops", seen_sim)
        brain = _brain_up(brain_host, endpoint, tmp_path / "brain", *brain_tls, by_role=by_role)
        seen_brain: list[str] = []
        _read_until(brain, "Ctrl-C stops", seen_brain)
        assert "joining the run of" in "".join(seen_brain)
        # a process with a configuration of its own that is not the run's is refused, in one line
        refused = subprocess.run(brain_host.command(sys.executable, "-m", "phasmid.services", "--nodes", "braitenberg", "--router",
                                                    endpoint, "--set", "gait.swing_time=0.4", *brain_tls),
                                 capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2
        message = refused.stderr.strip()
        assert "\n" not in message and "refusing to join" in message and "digest" in message, refused.stderr
        cmd = subprocess.Popen(brain_host.command(*PHASMID, "cmd", "forward", "--router", endpoint, *brain_tls),
                               stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        time.sleep(6)
        brain_host.link(up=False)  # a partition: the sim stands while its commands are stale
        time.sleep(3)
        brain_host.link(up=True)
        time.sleep(6)
        cmd.send_signal(signal.SIGINT)
        cmd.wait(timeout=10)
        sim_up.send_signal(signal.SIGINT)
        sim_up.communicate(timeout=60)
        brain_out, _ = brain.communicate(timeout=60)
        assert "has left" in brain_out, brain_out
    assert namespaces_left() == []
    with Recording(segments_of(tmp_path / "sim" / "run.mcap")) as rec:
        for suffix in ("sim/joints", "legs/0/command", "legs/3/behaviour", "patterns/state", "control/drive",
                       "control/cmd/cli", "log/legs-motor"):
            assert rec.has(suffix), f"the sim host's recording lacks {suffix}"
        poses = [(p.tick, p.pose.position.x, p.pose.position.z) for _s, p, _t in rec.messages("sim/pose")]
        events = [(e.event, e.tick) for _s, e, _t in rec.messages("log/sim") if e.event.startswith("commands_")]
    assert poses[-1][1] - poses[0][1] > 0.2, f"the robot walked only {poses[-1][1] - poses[0][1]:.3f} m"
    # the partition is the longest stretch of stale commands (a loaded machine may add short ones)
    spans = [(a[1], b[1]) for a, b in itertools.pairwise(events)
             if a[0] == "commands_stale" and b[0] == "commands_fresh"]
    assert spans, events
    stale, fresh = max(spans, key=lambda s: s[1] - s[0])
    assert fresh - stale > 150, events  # 3 s of partition, less the 0.5 s before commands count as stale
    z_before = [z for t, _x, z in poses if t < stale]
    z_during = [z for t, _x, z in poses if stale <= t <= fresh]
    assert min(z_during) > min(z_before) - 0.04, "the body sank while the commands were stale"
    after = [x for t, x, _z in poses if t > fresh]
    assert after[-1] - after[0] > 0.1, "the robot did not walk on after the partition"
