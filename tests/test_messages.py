"""Messages: validation that names the field and value, schemas for MCAP/Foxglove."""

from __future__ import annotations

import json

import pytest

from phasmid.shared.runtime.codec import Decoder, encode
from phasmid.shared.schema import messages as m
from phasmid.shared.schema.dataflow import publisher_text
from phasmid.shared.schema.keys import Keys
from phasmid.shared.schema.topics import TOPICS, topic_for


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


def test_a_person_sends_tiny_commands_and_omitted_fields_take_defaults():
    cmd, rej = Decoder(m.ControlCommand, 1000).decode(b'{"direction": "left"}')
    assert rej is None and cmd.direction == "left" and cmd.pattern is None and cmd.speed == 1.0
    assert "Invalid enum value 'sideways'" in Decoder(m.ControlCommand, 1000).decode(b'{"direction": "sideways"}')[1].reason


def test_round_trip_through_json():
    c = m.LegCommand(tick=1, stamp=0.01, leg=2, q=[0.1, -0.1, 1.5, -2.0], walking=True, primitive="swing")
    assert Decoder(m.LegCommand, 1000).decode(encode(c))[0] == c


@pytest.mark.parametrize("t", m.ALL_MESSAGES, ids=lambda t: t.__name__)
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
    k = Keys("lauron")
    assert topic_for(k.suffix(k.leg_command(3))).type is m.LegCommand
    assert publisher_text(topic_for("legs/3/behaviour")) == "legs-local"
    assert topic_for("nothing/here") is None
    assert len({t.pattern for t in TOPICS}) == len(TOPICS)
