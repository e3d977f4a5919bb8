"""Messages: validation that names the field and value, schemas for MCAP/Foxglove."""

from __future__ import annotations

import json

import msgspec
import pytest

from phasmid.shared.runtime.codec import Decoder, decode_untyped, encode
from phasmid.shared.schema import dataflow
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.topics import ALL_MESSAGES, TOPICS, topic_for


def test_decoder_names_the_path_and_value_of_a_wrong_field():
    d = Decoder(m.LegCommand, 10_000)
    msg, rej = d.decode(b'{"tick": 3, "stamp": 0.03, "leg": 1, "q": [0, 0, "up", -2]}')
    assert msg is None
    assert rej.path == "$.q[2]" and rej.value == '"up"' and "str" in rej.reason


def test_decoder_rejects_unknown_fields_out_of_range_and_truncated_input():
    d = Decoder(m.LegCommand, 10_000)
    assert "unknown field" in d.decode(b'{"tick":0,"stamp":0,"leg":1,"q":[0,0,0,0],"x":1}')[1].reason
    rej = d.decode(b'{"tick":0,"stamp":0,"leg":7,"q":[0,0,0,0]}')[1]
    assert rej.path == "$.leg" and rej.value == "7"
    assert "malformed" in d.decode(b'{"tick":')[1].reason
    assert "exceeds" in Decoder(m.LegCommand, 10).decode(b"x" * 11)[1].reason



@pytest.mark.parametrize("payload", [b"[" * 3000, b'{"tick": 0, "stamp": 0, "leg": 0, "q": ' + b"[" * 3000,
                                     b'{"tick": 0, "q": [1], "x": ' + b'{"a": ' * 3000])
def test_payloads_nested_too_deeply_are_rejected_never_raised(payload):
    for decode in (Decoder(m.LegCommand, 100_000).decode, Decoder(m.LogEvent, 100_000).decode,
                   lambda d: decode_untyped(d, 100_000)):
        msg, rej = decode(payload)
        assert msg is None and rej.reason and rej.describe()


def test_stamps_and_ticks_past_the_runs_ceiling_are_rejected_by_the_schema():
    d = Decoder(m.LegCommand, 10_000)
    for field, value in (("stamp", "1e300"), ("stamp", "2e10"), ("tick", str(10**15)), ("stamp", "-1")):
        fields = {"tick": "0", "stamp": "0", field: value}
        rej = d.decode(f'{{"tick": {fields["tick"]}, "stamp": {fields["stamp"]}, "leg": 0, "q": [0, 0, 0, 0]}}'.encode())[1]
        assert rej is not None and rej.path == f"$.{field}", (field, value)
    assert d.decode(b'{"tick": 1000000000000, "stamp": 1e9, "leg": 0, "q": [0, 0, 0, 0]}')[0] is not None
    assert m.MAX_STAMP * 1e9 < 2**64  # every admitted stamp fits MCAP's nanoseconds


def test_a_person_sends_tiny_commands_and_omitted_fields_take_defaults():
    cmd, rej = Decoder(m.ControlCommand, 1000).decode(b'{"direction": "left"}')
    assert rej is None and cmd.direction == "left" and cmd.pattern is None and cmd.speed == 1.0
    assert "Invalid enum value 'sideways'" in Decoder(m.ControlCommand, 1000).decode(b'{"direction": "sideways"}')[1].reason


def test_round_trip_through_json():
    c = m.LegCommand(tick=1, stamp=0.01, leg=2, q=[0.1, -0.1, 1.5, -2.0], walking=True, primitive="swing")
    assert Decoder(m.LegCommand, 1000).decode(encode(c))[0] == c


@pytest.mark.parametrize("t", ALL_MESSAGES, ids=lambda t: t.__name__)
def test_every_message_has_a_self_contained_object_schema(t):
    s = m.json_schema(t)
    assert s["type"] == "object"
    assert "$ref" not in json.dumps(s) and "$defs" not in s


def test_foxglove_types_use_their_well_known_names_and_layout():
    assert m.schema_name(m.CameraImage) == "foxglove.RawImage"
    assert m.schema_name(m.BodyPose) == "foxglove.PoseInFrame"
    img = m.json_schema(m.CameraImage)["properties"]
    assert {"timestamp", "frame_id", "width", "height", "encoding", "step", "data"} <= set(img)
    assert img["data"]["contentEncoding"] == "base64"
    assert m.schema_name(m.LegCommand) == "phasmid.LegCommand"


def test_every_key_below_the_robot_maps_to_one_topic():
    assert topic_for("legs/3/command").type is m.LegCommand
    assert dataflow.active().publisher_text(topic_for("legs/3/behaviour")) == "legs-local"
    assert topic_for("control/cmd/experiment").per_tick and not topic_for("control/cmd/cli").per_tick
    assert topic_for("nothing/here") is None
    assert len({t.pattern for t in TOPICS}) == len(TOPICS)


def test_every_message_type_of_the_schema_module_travels_on_a_topic():
    declared = {v for v in vars(m).values() if isinstance(v, type) and issubclass(v, m.Message) and v is not m.Message
                and v.__module__ == m.__name__}
    nested = {t for t in declared if any(t is not x and (_contains(x, t) or issubclass(x, t)) for x in ALL_MESSAGES)}
    queries = {m.WorldRequest, m.WorldReply}  # the sim/world queryable's question and answer, not a topic
    assert declared - nested - queries - set(ALL_MESSAGES) == set(), "message types on no topic: add their topic to TOPICS"


def _contains(outer: type, inner: type) -> bool:
    return inner.__name__ in json.dumps(msgspec.json.schema(outer))


def test_the_key_builders_name_no_topic_the_topics_are_spelled_once_in_the_table():
    k = Keys("lauron")
    built = [k.bundle("brain", ["legs-local"]), k.log("sim"), k.alive("sim"), k.status("sim"), k.run_config, k.run_owner,
             k.viz("transforms"), k.recording_unlisted]
    assert all(key.startswith("phasmid/lauron/") for key in built)
    # the process's own keys (liveliness, status, the run's configuration) are no topics of the table;
    # bundles, logs and the recording's channels are, under the infrastructure's patterns
    assert [topic_for(k.suffix(key)) is None for key in built] == [False, False, True, True, True, True, False, False]
    topic_builders = [n for n in dir(Keys) if n.startswith(("sim_", "leg_", "pattern_", "control_", "experiment_"))]
    assert topic_builders == [], "a topic is named in the table (shared/schema/topics.py) and the dataflow, not by a builder"
