"""``phasmid export RECORDING --ros2 OUT``: a phasmid recording as a rosbag2 folder (docs/ros2-export.md).

The bag is written by rosbags: MCAP storage, CDR serialization, the ROS 2 message definitions
stored in the file (schema encoding ``ros2msg``) and a ``metadata.yaml``, so ``ros2 bag``,
rosbags, PlotJuggler, rqt and Foxglove open it without phasmid. Topics with a standard ROS 2
message (joints, IMU, camera, pose, transforms, clock, log) are converted to it; every other
channel goes out as ``std_msgs/msg/String`` holding the message's recorded JSON. Each recorded
message becomes exactly one message on each of its channel's ROS topics, so per-topic counts
equal the recording's per-channel counts.

rosbags is imported when a conversion is built (``Ros2Messages()``), not with this module, so a
missing package is one line from ``main_export``, as ``phasmid layout`` does for foxglove-sdk.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import msgspec

from phasmid.shared.ros2.mapping import ROBOT_DESCRIPTION, STRING, Ros2Messages, Route, routes_for
from phasmid.shared.schema.topics import topic_for

from ..options import command, one_recording

if TYPE_CHECKING:
    from phasmid.evaluation.reader import Channel

# rosbag2 metadata version: 8 keeps each topic's offered QoS as one YAML string, the form
# Humble's ``ros2 bag`` parses; version 9 (Jazzy on) made it a list, which Humble cannot read,
# and every later rosbag2 still reads version 8.
BAG_VERSION: Final = 8
URDF_ATTACHMENT: Final = "robot.urdf"  # what the recorder attaches (services/recorder)

# what Recording opens: a file, a run folder, a base with its segments, or the segment files of one run
RecordingPath = str | Path | Sequence[str | Path]


class ExportError(Exception):
    """The export cannot be done (the message says why, in one line)."""


@dataclass
class TopicExport:
    """One ROS 2 topic of the bag: its type, the phasmid channel it came from and its message count."""

    topic: str
    msgtype: str
    source: str  # the phasmid key suffix, or the attachment
    count: int = 0


@dataclass
class ExportResult:
    """What ``export_ros2`` wrote."""

    folder: Path
    files: list[Path]
    topics: list[TopicExport] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.topics)

    def counts(self) -> dict[str, int]:
        """Messages per ROS 2 topic."""
        return {t.topic: t.count for t in self.topics}


@dataclass
class _Output:
    route: Route
    topic: TopicExport
    connection: Any  # rosbags Connection
    last_ns: int = 0


@dataclass
class _ChannelPlan:
    suffix: str
    decoder: msgspec.json.Decoder | None
    outputs: list[_Output]
    seen: int = 0


def plan_topics(channels: Mapping[str, Channel], robot: str) -> list[tuple[str, Route, str]]:
    """(phasmid suffix, route, ROS topic) for every channel, in the recording's channel order; a ROS
    name that two channels would share (keys that differ only in characters ROS names lack) gets
    ``_2``, ``_3``, … on the later ones."""
    used: set[str] = {ROBOT_DESCRIPTION}
    out = []
    for suffix in channels:
        for route in routes_for(suffix):
            name, n = route.ros_topic(robot), 1
            while name in used:
                n += 1
                name = f"{route.ros_topic(robot)}_{n}"
            used.add(name)
            out.append((suffix, route, name))
    return out


def _check_out(out: Path) -> None:
    """OUT may be a new path or an empty folder (a bag is never written over anything)."""
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise ExportError(f"{out} exists and is not empty; give a new or empty folder")


def export_ros2(recording: RecordingPath, out: str | Path, progress: Callable[[int, int], None] | None = None) -> ExportResult:
    """Write ``recording`` (a file, a run folder, a base with its segments, or segment files) as a rosbag2 folder
    ``out`` (new or empty). Bag timestamps are the recording's log times (made non-decreasing per
    topic); header stamps are sim time. Raises ExportError (and RecordingError for a recording
    that does not open); a folder left half-written by a failure is removed."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    from phasmid.evaluation.reader import Recording

    t0 = time.monotonic()
    out = Path(out)
    ros = Ros2Messages()
    _check_out(out)
    unset = QosTime(0, 0)  # no deadline, lifespan or lease: the ROS defaults

    def qos(latched: bool) -> list[Qos]:
        # what a default rclcpp publisher offers (keep last 10, reliable); latched topics keep their last one
        return [Qos(QosHistory.KEEP_LAST, 1 if latched else 10, QosReliability.RELIABLE,
                    QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE, unset, unset,
                    QosLiveliness.AUTOMATIC, unset, False)]

    with Recording(recording) as rec:
        segments = rec.segments()
        if not rec.channels or not sum(s.messages for s in segments):
            raise ExportError(f"{rec.path} holds no messages")
        urdf = rec.attachments().get(URDF_ATTACHMENT)
        run = rec.metadata().get("run", {})
        existed = out.is_dir()
        if existed:
            out.rmdir()  # empty (checked): rosbags creates the folder itself, never into an existing one
        writer = Writer(out, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        # zstd chunks inside the MCAP (the storage's own compression, which every MCAP reader
        # undoes): a 100 s run's bag shrinks fivefold, from 121 MB to 23 MB
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in (("phasmid.recording", str(rec.path)), ("phasmid.run_id", run.get("run_id", "")),
                           ("phasmid.robot", rec.robot)):
            if value:
                writer.set_custom_data(key, value)
        result = ExportResult(folder=out, files=[])
        try:
            with writer:
                if urdf is not None:
                    conn = writer.add_connection(ROBOT_DESCRIPTION, STRING, typestore=ros.typestore,
                                                 offered_qos_profiles=qos(True))
                    start = min(s.start_ns for s in segments)
                    writer.write(conn, start, ros.serialize(ros.classes[STRING](data=urdf.decode("utf-8")), STRING))
                    result.topics.append(TopicExport(ROBOT_DESCRIPTION, STRING, f"attachment {URDF_ATTACHMENT}", 1))
                plans: dict[str, _ChannelPlan] = {}
                for suffix, route, name in plan_topics(rec.channels, rec.robot):
                    plan = plans.get(suffix)
                    if plan is None:
                        typed = topic_for(suffix) if any(not r.raw for r in routes_for(suffix)) else None
                        plan = plans[suffix] = _ChannelPlan(suffix, msgspec.json.Decoder(typed.type) if typed else None, [])
                    conn = writer.add_connection(name, route.msgtype, typestore=ros.typestore,
                                                 offered_qos_profiles=qos(False))
                    topic = TopicExport(name, route.msgtype, suffix)
                    result.topics.append(topic)
                    plan.outputs.append(_Output(route, topic, conn))

                def write(suffix: str, _msg: object, record: Any) -> None:
                    plan = plans[suffix]
                    plan.seen += 1
                    try:
                        value = None if plan.decoder is None else plan.decoder.decode(record.data)
                        for o in plan.outputs:
                            data = ros.serialize(o.route.convert(ros, record.data if o.route.raw else value), o.route.msgtype)
                            # rosbag2 readers expect a topic's times not to go back (a wall clock stepped back would)
                            o.last_ns = max(o.last_ns, record.log_time)
                            writer.write(o.connection, o.last_ns, data)
                            o.topic.count += 1
                    except (msgspec.ValidationError, msgspec.DecodeError, UnicodeDecodeError, ValueError, TypeError) as e:
                        raise ExportError(f"{suffix}: message {plan.seen} cannot be converted: {e}") from e

                rec.scan([(suffix, write, True) for suffix in plans], progress)
        except BaseException:
            shutil.rmtree(out, ignore_errors=True)  # a bag without its index and metadata.yaml is no bag
            if existed:
                out.mkdir()  # the empty folder given stays as it was
            raise
    result.files = sorted(out.glob("*.mcap"))
    result.seconds = time.monotonic() - t0
    return result


def format_result(result: ExportResult) -> str:
    """The folder, then one line per ROS 2 topic: name, type, count and the phasmid channel it came from."""
    width = max(len(t.topic) for t in result.topics)
    type_width = max(len(t.msgtype) for t in result.topics)
    lines = [f"{result.folder}: rosbag2 (MCAP, CDR), {result.messages:,} messages on {len(result.topics)} topics"
             f" in {result.seconds:.1f} s"]
    lines += [f"  {t.topic:<{width}}  {t.msgtype:<{type_width}}  {t.count:>8,}  <- {t.source}" for t in result.topics]
    return "\n".join(lines)


def _name(recording: RecordingPath) -> str:
    return str(recording) if isinstance(recording, str | Path) else " ".join(map(str, recording))


def main_export(recording: RecordingPath, out: str | Path) -> int:
    """``phasmid export RECORDING --ros2 OUT``: 0 with the folder and per-topic counts printed, 1 with
    one line on stderr when the recording or OUT will not do (or rosbags is not installed)."""
    from phasmid.cli.commands.evaluate import ReadProgress
    from phasmid.evaluation.reader import RecordingError

    read = ReadProgress()
    announced = False

    def progress(done: int, total: int) -> None:
        nonlocal announced
        if not announced:  # the reading has begun: the recording opened and OUT will do
            announced = True
            print(f"exporting {_name(recording)} to {out} ...", file=sys.stderr, flush=True)
        read(done, total)

    try:
        result = export_ros2(recording, Path(out), progress=progress)
    except ImportError as e:
        print(f"phasmid export --ros2 needs the rosbags package (pip install rosbags): {e}", file=sys.stderr)
        return 1
    except (ExportError, RecordingError) as e:
        print(f"phasmid export: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # a recording damaged in a way nobody foresaw, a full disk: one line, no traceback
        print(f"phasmid export: cannot export {_name(recording)}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(format_result(result))
    return 0


def register(sub: Any) -> None:
    """The ``export`` command and its options."""
    ex = command(sub, "export", cmd_export, "a recording for ROS 2 tools: a rosbag2 folder (MCAP, CDR, ROS 2 "
                 "messages)", config=False)
    ex.add_argument("recordings", nargs="+", metavar="RECORDING", help="a file, a run folder or segment files: one recording")
    ex.add_argument("--ros2", required=True, metavar="OUT", help="the rosbag2 folder to write (new, or empty)")


def cmd_export(_cfg: None, a: argparse.Namespace) -> int:
    """Export the one recording named."""
    recording = one_recording(a.recordings, "export")
    if recording is None:
        return 2
    return main_export(recording, Path(a.ros2))
