"""The dataflow (services/dataflow.toml, shared/schema/dataflow.py): consistent with the topic
table, expanded into the right lockstep inputs, and what the running services actually wait for
and publish."""

from __future__ import annotations

import json
import time

import pytest
from conftest import free_port, phasmid_up, stop_up

from phasmid.cli.orchestration.services import HOST_MODULE, specs, startable
from phasmid.shared.runtime.bus import open_session
from phasmid.shared.runtime.lockstep import resend_ticks
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.topics import TOPICS
from phasmid.shared.settings.config import build_config

K = Keys("lauron")
D = dataflow.shipped_dataflow()


def test_every_consumed_and_published_topic_is_declared_and_every_topic_has_a_publisher():
    assert D.check() == []
    assert {t.pattern for t in TOPICS} <= {p for n in D.nodes for p in n.publishes} | set(dataflow.OTHER_PUBLISHERS)


def test_the_launcher_starts_every_process_through_the_host_entry_in_the_declared_stop_order():
    for spec in specs(startable()):
        n = D.node(spec.name)
        assert (spec.module, spec.args, spec.stop_order, spec.nodes) == (HOST_MODULE, ["--nodes", n.name, *spec.args[2:]],
                                                                         n.stop_order, [n.name])
    with pytest.raises(KeyError, match="known"):
        D.node("nonesuch")


def test_leg_inputs_are_expanded_for_the_process_s_own_legs_and_the_others():
    local = D.inputs("legs-local", K, legs=[0, 3])
    keys = {k: lag for k, _t, lag, _p, _c in local}
    assert keys[K.key("sim/joints")] == 0 and keys[K.key("patterns/motivation")] == 1
    assert {k for k in keys if "/behaviour" in k} == {K.key(f"legs/{i}/behaviour") for i in (1, 2, 4, 5)}
    motor = D.inputs("legs-motor", K, legs=[2])
    assert [(k, t, lag) for k, t, lag, _p, _c in motor] == [(K.key("legs/2/behaviour"), m.LegBehaviour, 1)]
    assert len(D.inputs("legs-local", K)) == 5  # joints, contacts, IMU, motivation, ground profile: no neighbours


def test_control_waits_for_its_paced_sources_or_else_for_the_clock():
    paced = D.inputs("control", K, sources=["experiment", "braitenberg"])
    assert [(k, lag, p) for k, _t, lag, p, _c in paced] == [(K.key("control/cmd/braitenberg"), 1, "braitenberg"),
                                                         (K.key("control/cmd/experiment"), 1, "experiment")]
    assert [(k, lag) for k, _t, lag, _p, _c in D.inputs("control", K)] == [(K.key("sim/clock"), 0)]
    assert D.as_it_comes("control", K) == [(K.key("control/cmd/*"), m.ControlCommand)]


def test_the_topic_table_names_publishers_and_consumers_from_the_dataflow():
    t = {t.pattern: t for t in TOPICS}
    assert D.publisher_text(t["legs/*/command"]) == "legs-motor, sweep"
    assert "recorder" in D.publisher_text(t["viz/transforms"]) and "derived" in D.publisher_text(t["viz/transforms"])
    assert ("sim", 1) in D.consumers_of("legs/*/command")
    assert ("legs-local", 1) in D.consumers_of("patterns/motivation")


def test_the_shipped_nodes_describe_themselves_in_their_modules():
    assert [n.name for n in D.nodes if n.clock] == ["sim"]
    assert {n.name for n in D.nodes if n.per_leg} == {"legs-local", "legs-motor"}
    assert {n.name for n in D.nodes if n.own_loop} == {"recorder", "view", "ros2"}
    assert {n.name for n in D.nodes if n.start == "always"} == {"sim", "ground", "legs-local", "legs-motor", "patterns",
                                                               "control", "recorder"}
    assert {(n.name, n.section) for n in D.nodes if n.params is not None} == {
        ("ground", "ground"), ("legs-local", "posture"), ("legs-motor", "motor"), ("braitenberg", "braitenberg"),
        ("sweep", "sweep"), ("ros2", "ros2"),
        ("recorder", "recorder")}


@pytest.mark.e2e
def test_the_running_services_wait_for_and_publish_what_the_dataflow_declares(tmp_path):
    port = free_port()
    up, _ = phasmid_up(tmp_path, port, "--lockstep", "--no-record")
    try:
        cfg = build_config(overrides=[f'bus.connect=["tcp/127.0.0.1:{port}"]'])
        with open_session(cfg.bus) as session:
            time.sleep(1.0)
            for name in ("sim", "legs-local", "legs-motor", "patterns", "control"):
                replies = [r.ok for r in session.get(K.status(name), timeout=5.0) if r.ok is not None]
                assert replies, name
                flow = json.loads(replies[0].payload.to_string())["lockstep"]
                declared = {(k, lag) for k, _t, lag, _p, _c in D.inputs(name, K)}
                assert {(i["key"], i["lag"]) for i in flow["inputs"]} == declared, name
                published = {o.removeprefix("phasmid/lauron/") for o in flow["outputs"]}
                patterns = D.node(name).publishes
                assert all(any(p == o or (p.startswith("legs/*/") and o.endswith(p[6:])) for p in patterns)
                           for o in published), (name, published)
    finally:
        stop_up(up)


def test_the_loop_lag_is_the_longest_loop_of_waited_for_inputs_and_the_resend_window_covers_it():
    # sim -> braitenberg (0) -> control (1) -> patterns (1) -> legs-local (1) -> legs-motor (1) -> sim (1)
    assert D.loop_lag() == 5
    assert D.loop_lag() <= resend_ticks()
