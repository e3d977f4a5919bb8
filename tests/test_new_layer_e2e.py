"""A new layer is one node module and one NODES entry (docs/architecture.md, Adding a layer): the
host builds it from the dataflow, wires its inputs and runs it beside the others, alone in its
process or packed with another node, next to a real sim process."""

from __future__ import annotations

import sys
import textwrap
import threading

import msgspec
import pytest
from bus_client import BusClient

from phasmid.shared.runtime.host import Host
from phasmid.shared.runtime.service import Service
from phasmid.shared.schema import dataflow, topics
from phasmid.shared.schema import messages as m

pytestmark = pytest.mark.e2e

# The layer: the body's mean leg load per tick, from the feet's sensed contact forces.
NODE_MODULE = '''
"""The body-load node: the mean load of the legs on the ground, every tick."""

from phasmid.shared.runtime.node import TickNode
from phasmid.shared.schema import messages as m


class BodyLoad(m.Stamped, kw_only=True):
    """``body/load``: the mean contact force of the feet on the ground (N) and how many there are."""

    mean: float
    loaded: int


class BodyLoadNode(TickNode):
    def __init__(self, ctx):
        self.keys = ctx.keys

    def step(self, tick, stamp, inputs):
        c = inputs[self.keys.key("sim/contacts")]
        on = [f for f, touching in zip(c.force, c.contact) if touching]
        mean = round(sum(on) / len(on), 6) if on else 0.0
        return [(self.keys.key("body/load"), BodyLoad(tick=tick, stamp=stamp, mean=mean, loaded=len(on)))]


def build(ctx):
    return BodyLoadNode(ctx)
'''


@pytest.fixture
def body_load_node(tmp_path, monkeypatch):
    """The new layer's module on the path and its one entry in NODES (with the topic it brings)."""
    package = tmp_path / "bodyload"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "node.py").write_text(textwrap.dedent(NODE_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    from bodyload.node import BodyLoad

    monkeypatch.setattr(topics, "_introduced", [])
    entry = dataflow.Node("body-load", "bodyload", (dataflow.Consumes("sim/contacts", 0),), ("body/load",), 20,
                          "the body's mean leg load", topics=(topics.Topic("body/load", BodyLoad, True),))
    monkeypatch.setattr(dataflow, "NODES", (*dataflow.NODES, entry))
    topics.introduce(entry.topics[0])
    yield BodyLoad
    sys.modules.pop("bodyload.node", None)
    sys.modules.pop("bodyload", None)


@pytest.mark.parametrize("nodes", [["body-load"], ["sweep", "body-load"]], ids=["alone", "packed-with-the-sweep"])
def test_a_new_layer_runs_from_its_node_module_and_dataflow_entry(procs, body_load_node, nodes):
    BodyLoad = body_load_node
    assert dataflow.check() == []
    over = ("sim.camera.enabled=false", "time.max_ticks=150", "sweep.hold=true")
    cfg = procs.config(*over)
    bus = BusClient(cfg)
    svc = Service("loads", cfg, install_signals=False)
    try:
        if "sweep" not in nodes:
            procs.start("legs-motor", "phasmid.services", "--nodes", "sweep", overrides=over)
        with svc:
            host = Host(svc, nodes)
            runner = threading.Thread(target=host.run, daemon=True)
            runner.start()
            procs.start("sim", "phasmid.services", "--nodes", "sim", overrides=over)
            assert bus.wait_for(lambda: bus.count("body/load") >= 150, timeout=120), procs.log("sim")[-2000:]
            svc.stop()
            runner.join(timeout=10)
        loads = {x.tick: x for x in (msgspec.json.decode(b, type=BodyLoad) for b in bus.samples["body/load"])}
        contacts = {c.tick: c for c in (msgspec.json.decode(b, type=m.FootContacts) for b in bus.samples["sim/contacts"])}
        assert sorted(loads)[:150] == list(range(150))  # one per tick, from the first
        for tick, load in loads.items():
            c = contacts[tick]
            on = [f for f, touching in zip(c.force, c.contact, strict=True) if touching]
            assert load.loaded == len(on) and load.mean == pytest.approx(sum(on) / max(len(on), 1), abs=1e-5)
        assert loads[100].loaded == 6 and loads[100].mean > 50  # standing: ~42 kg on six feet
        # it went on the bus in its process's bundle, under its own node's name
        assert any(k.startswith("bundle/loads/") and k.endswith("body-load") for k in bus.samples), sorted(bus.samples)
    finally:
        bus.close()


def test_a_dataflow_entry_whose_topic_nobody_declared_is_reported(monkeypatch):
    entry = dataflow.Node("orphan", "nowhere", (dataflow.Consumes("sim/contacts", 0),), ("body/unknown",), 20, "x")
    monkeypatch.setattr(dataflow, "NODES", (*dataflow.NODES, entry))
    assert dataflow.check() == ["orphan publishes body/unknown, which no topic declares"]


def test_the_host_refuses_a_node_given_twice_or_an_own_loop_node_beside_others(procs):
    with Service("twice", procs.config(), install_signals=False) as svc:
        with pytest.raises(ValueError, match="given twice"):
            Host(svc, ["patterns", "patterns"])
        with pytest.raises(ValueError, match="cannot share a process"):
            Host(svc, ["recorder", "patterns"])

