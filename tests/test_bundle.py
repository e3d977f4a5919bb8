"""Bundles (shared/runtime/bundle.py): one participant's per-tick messages of a tick as one sample."""

from __future__ import annotations

import msgspec
import zenoh

from phasmid.shared.runtime import bundle
from phasmid.shared.runtime.codec import encode
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.settings.config import build_config

K = Keys("lauron")


def _command(leg: int, tick: int = 7) -> bytes:
    return encode(m.LegCommand(tick=tick, stamp=tick * 0.01, leg=leg, q=[0.1, 0.2, 0.3, 0.4]))


def _rejections() -> tuple[list[tuple[str, str, str]], object]:
    seen: list[tuple[str, str, str]] = []
    return seen, lambda key, why: seen.append((key, why.path, why.describe()))


def test_an_unpacked_bundle_gives_each_message_byte_for_byte_under_its_own_key():
    payloads = [(f"legs/{i}/command", _command(i)) for i in range(6)]
    data = bundle.pack(7, payloads)
    seen, reject = _rejections()
    out = bundle.Unpacker(K, 1 << 20).expand(K.key("bundle/legs-motor/legs-motor"), data, reject)
    assert out == [(K.key(s), d) for s, d in payloads]
    assert seen == []


def test_a_sample_that_is_no_bundle_passes_through_expand_unchanged():
    data = _command(0)
    assert bundle.Unpacker(K, 1 << 20).expand(K.key("legs/0/command"), data, print) == [(K.key("legs/0/command"), data)]


def test_a_malformed_bundle_is_rejected_with_what_was_wrong_and_gives_nothing():
    seen, reject = _rejections()
    key = K.key("bundle/sim/sim")
    assert bundle.Unpacker(K, 1 << 20).items(b"\xff not json", reject, key) == []
    assert bundle.Unpacker(K, 1 << 20).items(b'{"tick": -1, "items": {}}', reject, key) == []
    assert [k for k, _p, _d in seen] == [key, key]
    assert "malformed JSON" in seen[0][2] and seen[1][1] == "$.tick"


def test_an_item_of_no_per_tick_topic_is_rejected_and_the_others_still_count():
    seen, reject = _rejections()
    data = msgspec.json.encode({"tick": 3, "items": {"sim/camera": {}, "made/up": {}, "legs/0/command":
                                                     msgspec.Raw(_command(0, 3))}})
    key = K.key("bundle/x/legs-motor")
    out = bundle.Unpacker(K, 1 << 20).items(data, reject, key)
    assert [k for k, _raw in out] == [K.key("legs/0/command")]
    assert sorted(p for _k, p, _d in seen) == ["$.items.made/up", "$.items.sim/camera"]
    assert all("per-tick" in d for _k, _p, d in seen)


def test_a_bundle_larger_than_the_payload_limit_is_rejected():
    seen, reject = _rejections()
    data = bundle.pack(1, [(f"legs/{i}/command", _command(i, 1)) for i in range(6)])
    assert bundle.Unpacker(K, 100).items(data, reject, "b") == []
    assert "exceeds the limit" in seen[0][2]


def test_the_carriers_of_a_key_are_the_bundles_of_the_nodes_that_publish_it_in_any_process():
    assert bundle.carriers(K, K.key("sim/joints")) == [K.key("bundle/*/**/sim/**")]
    assert bundle.carriers(K, K.key("legs/2/command")) == [K.key("bundle/*/**/legs-motor/**"), K.key("bundle/*/**/sweep/**")]
    assert bundle.carriers(K, K.key("legs/*/behaviour")) == [K.key("bundle/*/**/legs-local/**")]
    motor = zenoh.KeyExpr(bundle.carriers(K, K.key("legs/2/command"))[0])
    # a process of its own, a packed process whose bundle carries legs-motor's items, a split leg
    for key in ("bundle/legs-motor/legs-motor", "bundle/brain/legs-local/legs-motor", "bundle/legs-motor-3/legs-motor"):
        assert motor.intersects(zenoh.KeyExpr(K.key(key))), key
    # not a packed process's bundle without them, nor another node's process
    for key in ("bundle/brain/patterns/control", "bundle/legs-motor/sweep"):
        assert not motor.intersects(zenoh.KeyExpr(K.key(key))), key
    assert motor.intersects(zenoh.KeyExpr(bundle.nudge_key(str(motor))))
    assert bundle.carriers(K, K.key("sim/camera")) == []  # on some ticks only: a sample of its own
    assert bundle.carriers(K, K.key("control/cmd/cli")) == []
    assert bundle.carriers(K, "other/thing") == []


def test_only_per_tick_topics_are_bundled():
    assert bundle.bundled(K, K.key("sim/clock")) and bundle.bundled(K, K.key("patterns/state"))
    assert not bundle.bundled(K, K.key("sim/camera")) and not bundle.bundled(K, K.key("control/cmd/cli"))
    assert bundle.bundled(K, K.key("control/cmd/experiment"))  # the machine sources send one every tick
    assert not bundle.bundled(K, K.key("experiment/end")) and not bundle.bundled(K, "elsewhere/sim/clock")


def test_bundles_are_sent_in_lockstep_runs_by_default_and_where_configured():
    assert bundle.enabled(build_config())
    assert not bundle.enabled(build_config(overrides=["time.mode=realtime"]))
    assert bundle.enabled(build_config(overrides=["time.mode=realtime", "bus.bundle=always"]))
    assert not bundle.enabled(build_config(overrides=["bus.bundle=never"]))
