"""Bounds on what a sender can do to a process: the tick horizon (a tick the run's clock cannot
have reached is not believed, shared/runtime/tick_horizon.py) and the tables a sender can grow."""

from __future__ import annotations

import io

import msgspec

from phasmid.shared.runtime.codec import encode
from phasmid.shared.runtime.tick_horizon import TickHorizon, ahead_of_clock
from phasmid.shared.schema import messages as m
from services.recorder.recording import Recording


def test_the_first_tick_stands_and_the_next_may_lead_it_by_the_slack():
    h = TickHorizon(tick_dt=0.01, max_speedup=100, slack=100)
    assert h.limit() is None and h.take(5000)
    assert h.take(5100) and not h.admits(5100 + 101 + 100)  # in less than 10 ms, at most ~100 more ticks
    assert not h.take(10**12) and h.newest == 5100
    assert h.take(3)  # older ticks are the receiver's business (copies, a restarted sim)
    assert h.newest == 5100


def test_the_horizon_moves_with_the_wall_clock_at_the_speed_ceiling():
    h = TickHorizon(tick_dt=0.01, max_speedup=100, slack=10)
    h.note(0)
    at = h._at
    assert h.limit(at + 2.0) == 10 + 2 * 100 * 100  # 2 s frozen: the run may have gone 20,000 ticks on
    assert h.limit(at - 1.0) == 10  # a clock read before the note never narrows it


def test_the_rejection_names_the_tick_and_the_limit():
    h = TickHorizon(tick_dt=0.01, max_speedup=100, slack=100)
    h.note(7)
    r = ahead_of_clock(10**12, h)
    assert r.path == "$.tick" and r.value == str(10**12) and "newest believed 7" in r.describe()


def test_the_recorder_drops_a_tick_far_ahead_and_keeps_recording_the_real_ones():
    rejected = []
    rec = Recording(io.BytesIO(), "lauron", horizon=TickHorizon(0.01, 100, 100),
                    on_reject=lambda key, why: rejected.append((key, why.describe())))
    key = "phasmid/lauron/legs/0/command"

    def command(tick: int) -> bytes:
        return encode(m.LegCommand(tick=tick, stamp=min(tick, 10) * 0.01, leg=0, q=[0.0, 0.0, 0.0, 0.0]))

    kept = [rec.add(key, command(t), 1000 + t) for t in (0, 1, 10**12, 2, 3)]
    assert kept == [True, True, False, True, True]
    assert rec.channels[key].count == 4 and rec.channels[key].last_tick == 3
    assert rejected and "ahead of the run's clock" in rejected[0][1]


def test_made_up_keys_share_one_recording_channel_with_their_keys(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "r.mcap"
    with open(path, "wb") as f:
        rec = Recording(f, "lauron", max_keys_per_topic=3)
        for i in range(500):
            assert rec.add(f"phasmid/lauron/made/up/{i}", b'{"any": "json"}', 1000 + i)
        event = encode(m.LogEvent(level="info", process="x", event="e", message="m"))
        for i in range(10):  # a declared pattern: three keys get a channel, the rest go unlisted
            assert rec.add(f"phasmid/lauron/log/p{i}", event, 2000 + i)
        assert not rec.add("phasmid/lauron/made/up/bad", b"[" * 3000, 3000)  # JSON at least
        assert len(rec.channels) == 4
        rec.finish()
    unlisted = []
    with open(path, "rb") as f:
        for _s, channel, message in make_reader(f).iter_messages():
            if channel.topic == "phasmid/lauron/recording/unlisted":
                unlisted.append(msgspec.json.decode(message.data, type=m.UnlistedSample))
    assert len(unlisted) == 507 and unlisted[0].key == "phasmid/lauron/made/up/0"
    assert msgspec.json.decode(unlisted[0].data) == {"any": "json"}
    assert unlisted[-1].key == "phasmid/lauron/log/p9"


def test_a_node_takes_at_most_queue_limit_messages_as_they_come_between_two_steps():
    from phasmid.shared.runtime.host import QUEUE_LIMIT, Hosted

    h = Hosted(ctx=None, node=None, spec=None, inputs=[], outputs=[], source=False)  # type: ignore[arg-type]
    for i in range(QUEUE_LIMIT + 10):
        h.enqueue("control/cmd/x", i)
    assert len(h.queue) == QUEUE_LIMIT and h.dropped == 10 and h.queue[0] == ("control/cmd/x", 10)


def test_a_process_counts_per_key_what_it_took_and_rejected_and_made_up_keys_share_one_row():
    from phasmid.shared.runtime.input_counts import KEYS_COUNTED, OTHER_KEYS, InputCounts

    counts = InputCounts("phasmid/lauron")
    counts.taken("phasmid/lauron/sim/joints")
    counts.taken("phasmid/lauron/sim/joints")
    counts.rejected("phasmid/lauron/sim/joints")
    counts.rejected("elsewhere/key")  # not below the robot's prefix: kept as it came
    for i in range(KEYS_COUNTED + 10):
        counts.rejected(f"phasmid/lauron/fuzz/{i}")
    table = counts.as_dict()
    assert table["sim/joints"] == {"taken": 2, "rejected": 1}
    assert table["elsewhere/key"] == {"taken": 0, "rejected": 1}
    assert len(table) == KEYS_COUNTED + 1 and table[OTHER_KEYS]["rejected"] == 12
