"""Typed configuration of a phasmid run: its run-wide sections here, each node's own parameters
in its module (``Params``), validated and digested together once per run.

A run's configuration is one ``Config`` value. It is built from the defaults below, then an
optional TOML file, then ``--set section.key=value`` overrides, and validated by msgspec. The
sections below are the run's own: what several layers, the launcher or the evaluation read (the
bus, time, the world, the gait and the patterns' rules, the control interface). A node's own
parameters are its module's ``Params`` Struct, in the section of the node's name
(``--set body-load.scale=2``; ``Config.params``), validated against it here. The run's
dataflow (``--dataflow FILE``, ``Config.dataflow``) says which nodes there are. The launcher
serves the resolved configuration to every process of the run, so all agree, and the recorder
stores it as MCAP metadata.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta, Struct

from phasmid.shared.model.patterns import PatternName
from phasmid.shared.schema import dataflow as dataflows
from phasmid.shared.schema.dataflow import DataflowError, DataflowSpec
from phasmid.shared.schema.messages import WorldObject
from phasmid.shared.settings.experiment import Experiment
from phasmid.shared.world.terrain import Rough, Stairs

PositiveFloat = Annotated[float, Meta(gt=0)]
NonNegFloat = Annotated[float, Meta(ge=0)]
Fraction = Annotated[float, Meta(ge=0, le=1)]
PositiveInt = Annotated[int, Meta(gt=0)]

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


class BusConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """Where the Zenoh bus is: every process connects to the router's endpoints."""

    robot: Annotated[str, Meta(pattern=r"^[A-Za-z0-9_\-]+$")] = "lauron"
    connect: list[str] = msgspec.field(default_factory=lambda: [DEFAULT_ROUTER])
    # "client" (default): every message goes through the router, so only the router's port must be
    # reachable (hosts, containers, NAT); since zenoh 1.9 peers need direct links between every
    # pair (docs/deployment.md, bus modes; `make bench`: bus_hop).
    mode: Literal["peer", "client"] = "client"
    listen: list[str] = msgspec.field(default_factory=list)
    # A zenoh configuration file (json5) under phasmid's own settings: TLS certificates, user and
    # password, access control (docs/deployment.md, security). "" = zenoh's defaults.
    zenoh_config: str = ""
    # Largest payload a subscriber accepts; larger ones are rejected with a log event.
    max_payload: PositiveInt = 4_000_000
    # A lockstep participant sends its per-tick messages of a tick as one sample
    # (bundle/<process>/<nodes>) instead of one per key: every sample costs each process it passes
    # (publisher, router, receivers) its own work (docs/architecture.md, Bundles). "lockstep":
    # in lockstep runs (phasmid run, sweeps), where speed counts, while a realtime robot
    # (phasmid up) keeps one sample per key for any zenoh tool that subscribes to one ("always",
    # "never": in both modes).
    bundle: Literal["lockstep", "always", "never"] = "lockstep"


class TimeConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The time model (docs/architecture.md, time)."""

    mode: Literal["lockstep", "realtime"] = "lockstep"
    physics_dt: PositiveFloat = 0.002  # guide value (docs/architecture.md)
    control_dt: PositiveFloat = 0.01  # guide value (docs/architecture.md)
    snn_dt: PositiveFloat = 0.001  # the spiking network's step (docs/motor-primitives.md)
    # A lockstep participant missing an input this long names it in a stall log event.
    stall_timeout: PositiveFloat = 2.0
    # ...and re-publishes its last outputs this often while it waits, so a participant that
    # joined late (or restarted) gets the tick it needs; receivers drop the duplicates.
    resend_after: PositiveFloat = 0.25
    # A message's tick is believed only up to the newest tick a process believes plus this
    # lead, plus what the run can have simulated since at this many times real time
    # (shared/runtime/tick_horizon.py). The lead covers the sim's tick ahead of the legs and
    # bursts out of order; the fastest loop measured (the stand loop, physics only) runs ~10x
    # real time (benchmarks: stand_loop_no_camera), a tenth of the ceiling.
    ahead_slack: Annotated[int, Meta(ge=1)] = 100
    max_speedup: PositiveFloat = 100.0
    # Stop the sim after this many ticks (0 = run until stopped).
    max_ticks: Annotated[int, Meta(ge=0)] = 0
    # Realtime: past a tick's scheduled start the sim waits up to this share of a control tick
    # for commands still on their way, then steps without them (the next tick keeps its own
    # schedule). Most late commands are only a few ms late (benchmarks: realtime; docs/decisions.md).
    realtime_grace: Annotated[float, Meta(ge=0, le=0.9)] = 0.3


class DriveConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """PhysX joint position drives.

    Tuned: 2000 N·m/rad holds the 42.5 kg body at the standing height within 6 mrad of the
    target (t_stand, 2 s); damping 50 N·m·s/rad removes the bounce of a touch-down without
    slowing a 0.3 s swing.
    """

    stiffness: PositiveFloat = 2000.0
    damping: NonNegFloat = 50.0
    force_limit: PositiveFloat = 1000.0


class CameraConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The head camera. 64x48 with the minimal shader costs ~0.8 ms per frame here."""

    enabled: bool = True
    width: PositiveInt = 64
    height: PositiveInt = 48
    every: PositiveInt = 10  # publish a frame every N control ticks (10 Hz at 10 ms ticks)
    hfov: PositiveFloat = 1.047  # docs/robot.md (camera)
    # "trivial": each surface in its flat base colour, no lighting. lavapipe compiles its pipeline
    # in 0.2 s where "minimal" (lit) takes 10 s on this machine before the first frame, and the red
    # detector (hue, saturation) sees the same objects (docs/decisions.md). "minimal"/"default":
    # lit pictures.
    shader: Literal["minimal", "default", "trivial"] = "trivial"


class ImuConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The body's IMU (``sim/imu``): what a real robot's inertial unit reports, with its errors.

    Defaults after a MEMS unit of the Bosch BMI088 class with the unit's own attitude filter,
    sampled at the control rate (100 Hz, ~50 Hz bandwidth): gyro noise density 0.014 °/s/√Hz,
    accelerometer 175 µg/√Hz; the gyro bias left after the start-up calibration (the robot stands
    still first) and its in-run drift as a random walk; the filter's roll and pitch follow gravity
    (tilted by the accelerometer's bias), its heading integrates the gyro's bias (no compass).
    All of it is seeded by the run."""

    gyro_noise: NonNegFloat = 0.0017  # rad/s per sample: 0.014 °/s/√Hz over 50 Hz
    gyro_bias_sigma: NonNegFloat = 3.5e-4  # rad/s (0.02 °/s) per axis: residual bias after calibration, seeded
    gyro_bias_walk: NonNegFloat = 2.6e-5  # rad/s/√s: the bias's random walk (~2 °/h instability over a run)
    gyro_bias: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])  # rad/s: a fixed bias on top
    accel_noise: NonNegFloat = 0.012  # m/s^2 per sample: 175 µg/√Hz over 50 Hz
    accel_bias_sigma: NonNegFloat = 0.02  # m/s^2 per axis (2 mg after calibration), seeded
    accel_bias: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])  # m/s^2: a fixed bias on top
    orientation_noise: NonNegFloat = 0.001  # rad, standard deviation per sample (roll, pitch, yaw)


class AntennaConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The head's two antennae (``sim/antennae``): each samples the ground ahead of its front leg
    as range readings along fixed rays, the stick insect's touch of what lies in front, as a range
    sensor gives it. The rays start at the head's place on the body (fixed to the body: the head's
    pan and tilt do not move them) and point down to the ground a standing body would have at
    ``ahead`` (m before the body's centre) and ``side`` (m to the side, mirrored left and right):
    the front feet land 0.46-0.6 m ahead, ±0.36 m to the side. The head camera, level, sees the
    ground only beyond where they land (docs/ground.md)."""

    enabled: bool = True
    origin: Annotated[list[float], Meta(min_length=3, max_length=3)] = msgspec.field(
        default_factory=lambda: [0.33, 0.08, 0.2])  # m, body frame (left; mirrored)
    # m; at most 32 rays an antenna (AntennaRanges carries 64)
    ahead: Annotated[list[Annotated[float, Meta(gt=0, le=5)]], Meta(min_length=1, max_length=32)] = msgspec.field(
        default_factory=lambda: [0.45, 0.52, 0.59, 0.66, 0.73, 0.8, 0.87, 0.94])
    side: float = 0.3  # m
    reach: Annotated[float, Meta(gt=0, le=100)] = 1.5  # m along a ray: beyond it the antenna touches nothing (range -1)
    noise: NonNegFloat = 0.003  # m, standard deviation of a range, seeded by the run


class SimConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The SAPIEN world and its robot."""

    world: str = "flat"  # a world file name under experiments/worlds/ or a path to a TOML file
    objects: list[WorldObject] = msgspec.field(default_factory=list)  # added to the world file's
    # Terrain generators added to the world file's (shared/world/terrain.py); the sim expands them
    # into boxes with the run's seed. The robot starts on whatever stands under its feet.
    stairs: list[Stairs] = msgspec.field(default_factory=list)
    rough: list[Rough] = msgspec.field(default_factory=list)
    start_position: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0])
    start_yaw: float = 0.0
    drives: DriveConfig = msgspec.field(default_factory=DriveConfig)
    camera: CameraConfig = msgspec.field(default_factory=CameraConfig)
    imu: ImuConfig = msgspec.field(default_factory=ImuConfig)
    antennae: AntennaConfig = msgspec.field(default_factory=AntennaConfig)
    solver_position_iterations: PositiveInt = 8
    solver_velocity_iterations: PositiveInt = 2
    # Processes the sim waits for (their liveliness tokens) before its first tick. The launchers
    # put the run's recorder here when they start one: services start side by side, and a
    # recorder that came up 4 s after the sim missed the world's start message and the first ticks.
    start_after: list[str] = msgspec.field(default_factory=list)
    start_after_timeout: PositiveFloat = 120.0  # s; then the sim starts anyway and says so
    # Realtime: a leg whose newest command is older than this (s of sim time) is driven to the
    # standing pose until commands come again (a lost link must not freeze a leg mid-swing).
    # 0.5 s: commands lagged up to 0.3 s here with a sweep of runs beside a realtime walk.
    stale_command_after: PositiveFloat = 0.5
    # Objects ``sim/world add`` may put into a world beyond those its files built: each is an actor
    # in every physics step, so a sender adding without end would slow the run and grow the sim.
    # The files' own objects do not count against it (a rough patch is ~60 blocks; the terrain
    # generators have their own bound, terrain.MAX_ROUGH_BLOCKS).
    max_objects: Annotated[int, Meta(ge=1)] = 64


class GaitConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """Step timing and stroke of the leg-local behaviours and motor primitives (docs/behaviours.md, docs/motor-primitives.md).

    Tuned on the open-loop tripod (t_walk, 20 s): 0.5 s phases and a 0.2 rad stroke walk the
    robot at ~0.15 m/s with body height within 5 mm; the lift clears 0.12 m at the foot.
    """

    swing_time: PositiveFloat = 0.5  # s for u to run 0 -> 1 in swing (at speed 1)
    # s for a full stroke in stance at speed 1. 0.4: the CPG tripod's walking speed, with the stance
    # foot held within reach of the sensed foot (0.5 s: about half; tuned on forward, seed 0;
    # docs/decisions.md).
    stance_time: PositiveFloat = 0.4
    # Yaw amplitude of the stroke, rad each way (the lab's values: alpha/delta +-0.25 each = +-0.35 rad yaw;
    # here +-0.2 rad yaw: ~0.16 m stroke at the middle legs, and no leg collides with its neighbour).
    protraction: Annotated[float, Meta(gt=0, le=0.6)] = 0.2
    # 1: the feet move straight fore-aft, all alike (shared/world/robot.py, fore_aft_joints); 0: each
    # leg only yaws, its foot on an arc about its mount (what the paper's primitives do); between:
    # a blend. 0.5: five legs keep their line and the circle keeps its turn (the arc's sideways
    # pushes of the outer legs help a turn); tuned on Cruse with a middle leg lost and on circle
    # (docs/decisions.md, five legs).
    straight_stroke: Fraction = 0.5
    lift_beta: Annotated[float, Meta(ge=0, le=0.7)] = 0.6  # rad added to beta at mid-swing (1.5 -> 2.1)
    lift_gamma: Annotated[float, Meta(ge=0, le=0.65)] = 0.6  # rad taken from gamma at mid-swing (-2.0 -> -2.6)
    stance_press: Annotated[float, Meta(ge=0, le=0.5)] = 0.0  # lift units the stance foot presses down at mid-stance
    # The swing ends this far (in units of lift_beta) below the standing foot height, so the foot
    # searches for the ground instead of hovering over it: 0.05 -> 1 cm at the foot. Without it
    # the decoded lift (noise ~0.02 around 0) often left the foot a few mm short of contact.
    touchdown_reach: Annotated[float, Meta(ge=0, le=0.3)] = 0.05
    # Touch-down ends a swing once u passed this (earlier contacts are brushes, not steps).
    touchdown_after: Fraction = 0.7
    # A swing at its end without touch-down searches for the ground: the foot reaches up to
    # ``search_depth`` (lift units: 1 = the swing's lift, 0.12 m at the foot) further down over
    # ``search_time`` s, then the swing ends as a missed step. 0.8: an 8 cm step down is 0.67 of
    # the lift; the rest is the body sinking on its stance legs. 0.3 s: the search moves the foot
    # down at ~0.3 m/s, about the swing's own touch-down speed.
    search_depth: Annotated[float, Meta(ge=0, le=1)] = 0.8
    search_time: PositiveFloat = 0.3
    # s the search's command leads its foot (the lift's 30 ms synapse and the servo): a touch-down
    # in the search takes the reach back by this much, to where the foot touched, so it does not
    # press the body up at every step (tuned on forward, seed 0; docs/decisions.md).
    search_lag: NonNegFloat = 0.05
    # s a swing at its end waits for contact before it searches: the foot is still coming down
    # when its command has arrived, and its contact flickers as it lands (the servo presses it
    # onto stiff ground). 0: a wait lengthened the walks but tipped Cruse over the 12 cm box
    # (seeds 0-2; measured with the lift's 5 ms synapse, docs/decisions.md).
    search_delay: NonNegFloat = 0.0
    # Loss of contact extends a stance (docs/behaviours.md): without ground contact a stance leg carries
    # nothing, so its goal (the body carried through its stroke) advances at this rate only.
    stance_without_contact: Fraction = 0.8  # 0.5 slowed the CPG tripod by a third (front legs)
    # The primitive is commanded at most this far (in u) ahead of where the sensed foot is: about
    # the servo's tracking lag (behaviour -> motor -> sim is two ticks, plus ~40 ms of synapses and
    # drive lag: ~0.14 of a 0.5 s swing). A foot held back cannot progress more than this.
    sensed_lead: Annotated[float, Meta(gt=0, le=1)] = 0.25
    # ...and in stance, in stroke units: the foot moves back at ~5 units/s at speed 1 and the
    # servo trails it by ~60 ms; the spiking decoders' per-leg amplitude errors add up to ~0.1.
    sensed_lead_stroke: Annotated[float, Meta(gt=0, le=2)] = 0.4
    # Elevator reflex: a swinging foot held back this many ticks in a row (commanded further than
    # ``sensed_lead`` ahead of it), or touching ground past ``elevator_from`` but before
    # ``touchdown_after``, has met an obstacle: it retracts by ``elevator_retract`` (u), lifts
    # higher and tries again, at most ``elevator_tries`` times per swing.
    blocked_ticks: PositiveInt = 4
    elevator_from: Fraction = 0.2
    elevator_retract: Fraction = 0.3
    elevator_tries: Annotated[int, Meta(ge=0)] = 3
    # ...lifting by up to this much more (units of the lift amplitude; more at each try) until the
    # last quarter of the swing, where it fades out so the foot still comes down (on or beyond the
    # obstacle). 1: the last try reaches the leg's whole lift range (the joint
    # limits stop beta at 1.19 lift units, 0.14 m at the foot).
    elevator_lift: Annotated[float, Meta(ge=0, le=1)] = 1.0
    # ...of which the first try lifts this share (0.5: half the lift amplitude, what clears the
    # 8 cm box at the first try), the last all of it
    elevator_first: Annotated[float, Meta(ge=0, le=1)] = 0.5
    # Legs beside a lost one (``--disable-leg``) step around a centre moved this far (stroke
    # units) towards the gap (services/legs/local/posture.py); 0: where they always step.
    # 0.4: a front or middle leg lost stays within the five-legs bounds (tuned on seeds 0-5;
    # docs/decisions.md, five legs).
    gap_shift: Annotated[float, Meta(ge=0, le=0.8)] = 0.4
    # ...and the middle leg in front of a lost hind leg, which carries the rear of the body: 0.8
    # keeps a lost hind leg within the bounds (tuned on seeds 0-5; docs/decisions.md, five legs).
    gap_shift_hind: Annotated[float, Meta(ge=0, le=0.8)] = 0.8
    # Random start: before walking, each foot stands at a random stroke position within
    # +-random_start_range (seeded by the run's seed); all legs start in stance.
    random_start: bool = False
    random_start_range: Fraction = 0.8
    # Behaviour activity follows activation with this time constant: the hand-over. One tick:
    # the primitives' inhibition silences both while their activities cross (at 20 ms a foot
    # dipped from stroke 0.96 to 0.13 for ~4 ticks at every touch-down); the network's synapses
    # still smooth the switch.
    activity_tau: PositiveFloat = 0.01
    # A reflection at or below this counts as "goal reached" for the patterns.
    done_below: Fraction = 0.02
    # Legs held lifted, out of the gait (``phasmid run --disable-leg 2`` or ``--disable-leg 0,5``):
    # their neighbours bridge them. Any set that leaves a statically stable stance (checked when a
    # run starts: cli/commands/run.py).
    disabled_legs: list[Annotated[int, Meta(ge=0, le=5)]] = msgspec.field(default_factory=list)


class PatternsConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The coordination patterns (docs/patterns.md) and the heading hold of straight walking."""

    # Patterns (and their per-pattern leg behaviours) hand over with this time constant. Over two
    # ticks or more: at one tick the complementary set has a tick with neither active (the old
    # one's activity still inhibits the new one), and the robot would stop walking for it.
    switch_tau: PositiveFloat = 0.02
    # Walking forward or backward, the patterns hold the heading the robot had when the command
    # began, by narrowing the step width on the side to turn towards (the primitives' turning
    # mechanism). Without it, the per-leg decoding bias of the spiking primitives (different
    # neurons per leg) turned the robot by up to 25 degrees in 30 s, seed-dependent.
    heading_hold: bool = True
    heading_gain: NonNegFloat = 2.0  # step-width change per rad of heading error
    heading_integral: NonNegFloat = 0.5  # ... per rad·s of accumulated error (no steady heading offset)
    # at most this much narrower: 0.6 holds the heading within ±15° with a middle leg lost (0.3: -44°
    # to +54° in 30 s); below a 9° error the cap is not reached at gain 2
    heading_max: Fraction = 0.6
    # ...and aim at a point this far (m) along the line the walk began on: holding the heading
    # alone let the robot crab sideways (0.25 m over 3.8 m with yaw within ±2°, forward, seed 0).
    # 0 holds the heading only.
    line_lookahead: NonNegFloat = 1.0
    # Cruse rules 1-3 (docs/patterns.md) as shifts of the receiver's posterior extreme position (PEP),
    # in stroke units (+1 front of the stroke, -1 rear). Walknet's shifts are in metres for a
    # stroke of ~0.2 m on its robot; ours is ~0.16 m, i.e. 0.08 m per stroke unit: x 10 (rounded).
    cruse_pep: Annotated[float, Meta(ge=-1, le=1)] = -0.6  # where a stance ends with no rule active
    cruse_rule1_same: float = 2.0  # sender (posterior, same side) in swing: PEP back by this (blocks lift-off)
    cruse_rule1_across: float = 1.3  # contralateral sender in swing (front and hind pairs)
    cruse_rule1_across_middle: float = 0.65  # Walknet's -0.065 m for the middle pair
    # Not Walknet's: the anterior neighbour in swing inhibits too (services/legs/local/cruse.py says why).
    cruse_rule1_backward: float = 2.0
    cruse_rule2_same: float = 0.8  # sender (posterior, same side) just touched down: PEP forward
    cruse_rule2_across: float = 0.2
    # rule 2 acts from this long (s) after the sender's touch-down, for ``cruse_rule2_window``.
    # Walknet's published timing is 0.37-0.42 s (delay 0.37, window 0.05). 0: Walknet's timing let
    # a lost hind left leg drift sideways (seed 0; docs/decisions.md, five legs).
    cruse_rule2_delay: NonNegFloat = 0.0
    cruse_rule2_window: PositiveFloat = 0.15  # a third of a stance at speed 1
    cruse_rule3_same_front: float = 0.45  # sender (anterior, same side) far back in its stance: PEP forward
    cruse_rule3_same_hind: float = 0.6
    cruse_rule3_across_front: float = 1.0
    cruse_rule3_across_middle: float = 0.5
    cruse_rule3_across_hind: float = 0.33
    cruse_rule3_from: Annotated[float, Meta(ge=-1, le=1)] = 0.0  # rule 3 grows as the sender passes this
    cruse_min_stance: Fraction = 0.3  # a stance lasts at least this fraction of stance_time
    # Not a Cruse rule: the stance legs wait while one of them stands at its stroke's rear end,
    # waiting to lift (pattern_behaviours.CruseLegBehaviour.stance_speed says why).
    cruse_wait_for_legs: bool = False
    # Not a Cruse rule: a lift-off waits while the other standing feet would leave the centre of
    # mass less than this (m) inside their polygon (shared/world/statics.py); None: off.
    cruse_stability_margin: float | None = -0.01
    # ...counting only the stance feet that have not been in the air for posture.ground_after
    # (the search before a missed step included). Off: with it the stairs with Cruse pitch past
    # ±15° on seed 0 (measured on the boxes, seeds 0-5, and the stairs, seeds 0-2; docs/decisions.md).
    cruse_support_needs_ground: bool = False
    cruse_end_wait: NonNegFloat = 0.5  # s a stance leg may stand at its stroke's end held back, then it lifts
    # ...and a swing is faster, up to this many times, the closer the body's centre of mass is to
    # the edge of the other standing feet (pattern_behaviours.CruseLegBehaviour.swing_pace); 1: off.
    cruse_swing_pace_max: Annotated[float, Meta(ge=1, le=3)] = 2.0
    cruse_swing_margin: PositiveFloat = 0.06  # m of margin from which a swing keeps its nominal time


class ControlConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """The control interface (docs/architecture.md, control interface): who may command, and for how long a command lasts."""

    # Higher wins. A person at the CLI overrides the Braitenberg vehicle; an experiment's
    # schedule overrides both (it is the experiment).
    priorities: dict[str, int] = msgspec.field(
        default_factory=lambda: {"experiment": 30, "cli": 20, "gamepad": 20, "ros2": 20, "braitenberg": 10})
    default_priority: int = 0
    # Deadman: a command without "hold" stays valid this long (simulated seconds).
    default_hold: PositiveFloat = 1.0
    # The longest hold (simulated s) a source's command may ask for; a longer one is cut to it,
    # with a log event: a held command must not latch the robot for a day. The experiment's
    # schedule holds a step for up to its whole run; people renew theirs (`phasmid cmd` repeats).
    max_holds: dict[str, PositiveFloat] = msgspec.field(default_factory=lambda: {"experiment": 3600.0, "cli": 600.0})
    default_max_hold: PositiveFloat = 60.0
    default_pattern: PatternName = "cpg"
    # Sources control waits for every tick in lockstep (their command of tick k - 1 acts at k);
    # the experiment runner is one, so experiment runs repeat exactly.
    lockstep_sources: list[str] = msgspec.field(default_factory=list)
    # Sources held at once: each made-up source name would otherwise stay in memory until its
    # hold ends (up to a day). Far more than a robot has (four named above).
    max_sources: Annotated[int, Meta(ge=1)] = 32


class RunConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """What identifies a run."""

    seed: int = 0
    name: str = ""
    # The run's identity, set once by the launcher that owns the run (`phasmid run`, `up`, `demo`)
    # and carried in every recording segment's metadata, so segments of two runs in one folder
    # are never read as one recording. Not a random source: nothing computed depends on it.
    id: Annotated[str, Meta(max_length=64)] = ""
    # CPU wake-up latency (µs) the launcher requests from the kernel while it runs (PM QoS); 0
    # keeps idle cores polling: a cross-core hand-over costs ~9x less CPU on this VM (cli/orchestration/cpu_latency.py).
    # -1 leaves the host's setting alone.
    cpu_latency_us: int = 0
    # A headless run (`phasmid run`, `phasmid demo`) starts its own router on a free 127.0.0.1
    # port instead of bus.connect, so a command sent on the shared bus cannot steer it and two
    # runs can go side by side. False (what `--router` sets) joins bus.connect, starting no router.
    isolated: bool = True
    # The bus mode of such a run's own bus when all its processes are on this host (no --listen).
    # Client: every message through the router, so the run depends on the router's links alone;
    # peer: direct links between every pair (docs/deployment.md, bus modes; docs/decisions.md).
    own_bus_mode: Literal["peer", "client"] = "client"
    # s a headless run waits for the sim's next tick before it gives up and names the stalled
    # inputs (the processes' stall events); a stalled run otherwise waits for ever. Generous: a
    # sim beside two other runs can take over 60 s to come up.
    stall_abort: PositiveFloat = 120.0


class SuperviseConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """How a launcher watches its processes (cli/orchestration/supervision.py), after systemd's WatchdogSec,
    RestartSec and StartLimitBurst: a hung process is named, killed and restarted like a dead one."""

    # s a process may go without answering its status query, or without a pass of its main loop
    # (`loop_age` in its status), before it counts as hung. Generous: a process starved by a busy
    # 2-core machine must not be killed for it. Start-up is not watched (from the first answer on).
    hang_after: PositiveFloat = 8.0
    check_every: PositiveFloat = 1.0  # s between status queries
    # s before the first restart of a process, doubled at each further restart up to restart_delay_max
    restart_delay: NonNegFloat = 0.5
    restart_delay_max: NonNegFloat = 8.0
    # s a restarted process must run before its restart budget (`phasmid up --restarts`) is whole again
    healthy_after: PositiveFloat = 60.0


class RenderConfig(Struct, kw_only=True, forbid_unknown_fields=True):
    """``phasmid render``: a recording played back into the sim's scene and filmed offscreen
    (services/sim/playback.py, cli/commands/render.py)."""

    width: PositiveInt = 640
    height: PositiveInt = 360
    # frames per second of video. 20: a 30 s walk films in ~0.7 of the time walked on 2 cores
    # (25: ~0.85, too close to the walk on a slow day; benchmarks/run.py --only render)
    rate: PositiveFloat = 20.0
    camera: Literal["chase", "side", "top", "head"] = "chase"
    # lit like the sim's "minimal" pictures; "trivial" (flat colours) renders about twice as fast
    shader: Literal["minimal", "default", "trivial"] = "minimal"
    fovy_deg: PositiveFloat = 45.0  # vertical field of view of the film cameras
    look_height: NonNegFloat = 0.1  # m above the base the film cameras aim at
    chase_distance: PositiveFloat = 2.2  # m behind the robot: its 0.85 m body and a stride each side in view
    chase_height: PositiveFloat = 1.1
    chase_smoothing: PositiveFloat = 1.0  # s, time constant of the chase camera's heading (a gait sways the body)
    side_distance: PositiveFloat = 2.6
    side_height: PositiveFloat = 0.6
    top_height: PositiveFloat = 4.0
    grid_spacing: PositiveFloat = 0.5  # m between the ground's grid lines, which show the motion
    grid_margin: PositiveFloat = 6.0  # m of grid beyond the walk's extent, up to the picture's edges
    quality: Annotated[float, Meta(ge=0, le=10)] = 7.0  # imageio-ffmpeg's H.264 quality (10 best)


class Config(Struct, kw_only=True, forbid_unknown_fields=True):
    """The whole configuration of a phasmid run."""

    bus: BusConfig = msgspec.field(default_factory=BusConfig)
    time: TimeConfig = msgspec.field(default_factory=TimeConfig)
    sim: SimConfig = msgspec.field(default_factory=SimConfig)
    gait: GaitConfig = msgspec.field(default_factory=GaitConfig)
    patterns: PatternsConfig = msgspec.field(default_factory=PatternsConfig)
    control: ControlConfig = msgspec.field(default_factory=ControlConfig)
    run: RunConfig = msgspec.field(default_factory=RunConfig)
    supervise: SuperviseConfig = msgspec.field(default_factory=SuperviseConfig)
    render: RenderConfig = msgspec.field(default_factory=RenderConfig)
    # The run's experiment as `phasmid run` resolved it (variant, speed, placed objects, duration):
    # its node runs this schedule, and every process of the run agrees on it (the digest covers it).
    experiment: Experiment | None = None
    # The run's dataflow, resolved from its files (shared/schema/dataflow.py): None is phasmid's own.
    # A path given here (``--dataflow FILE``) is resolved when the configuration is built.
    dataflow: DataflowSpec | None = None
    # Each node's own parameters by section (its module's Params; --set <node>.<key>=value), with
    # their defaults filled in.
    params: dict[str, dict[str, Any]] = msgspec.field(default_factory=dict)

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return max(1, round(self.time.control_dt / self.time.physics_dt))

    @property
    def tick_dt(self) -> float:
        """The length of one control tick as the sim runs it (whole physics steps)."""
        return self.substeps * self.time.physics_dt


class ConfigError(ValueError):
    """A configuration value, file or override is not valid."""


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _set_path(tree: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    node = tree
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ConfigError(f"cannot set {dotted}: {p} is not a section")
    node[parts[-1]] = value


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def build_config(file: str | Path | None = None, overrides: list[str] | None = None,
                 base: dict[str, Any] | None = None) -> Config:
    """Defaults, then ``base``, then a TOML file, then ``key=value`` overrides; validated, the
    dataflow resolved and each node's parameters checked against its module's ``Params``."""
    tree: dict[str, Any] = msgspec.to_builtins(Config())
    if base:
        tree = _merge(tree, base)
    if file:
        try:
            tree = _merge(tree, tomllib.loads(Path(file).read_text()))
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ConfigError(f"config file {file}: {e}") from e
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"override {item!r} is not section.key=value")
        k, v = item.split("=", 1)
        _set_path(tree, k.strip(), _parse_value(v.strip()))
    if isinstance(tree.get("dataflow"), str):  # a file (or "phasmid"): resolved into the spec it makes
        try:
            spec = dataflows.load(tree["dataflow"])
        except DataflowError as e:
            raise ConfigError(str(e)) from e
        tree["dataflow"] = None if spec.name == dataflows.SHIPPED else msgspec.to_builtins(spec)
    fields = set(Config.__struct_fields__)
    for section in [k for k in tree if k not in fields]:  # a node's parameters
        value = tree.pop(section)
        tree["params"] = _merge(tree.get("params") or {}, {section: value})
    try:
        cfg = msgspec.convert(tree, Config)
    except msgspec.ValidationError as e:
        raise ConfigError(f"invalid configuration: {e}") from e
    return _with_params(cfg)


def _with_params(cfg: Config) -> Config:
    """``cfg`` with each node's parameters validated against its ``Params``, defaults filled in;
    ConfigError for a section no node has or a value its Params refuse."""
    df = dataflows.from_spec(cfg.dataflow)
    owners = {n.section: n for n in df.nodes if n.params is not None}
    failed = {n.section for n in df.nodes if n.source is None}  # the dataflow's check names those
    params: dict[str, dict[str, Any]] = {}
    for section in cfg.params:
        if section not in owners and section not in failed:
            known = ", ".join(sorted({*Config.__struct_fields__} - {"params", "dataflow"} | set(owners)))
            raise ConfigError(f"invalid configuration: no section [{section}]: no node of the dataflow "
                              f"({df.describe()}) has parameters there (sections: {known})")
    for section, n in owners.items():
        try:
            value = msgspec.convert(cfg.params.get(section, {}), n.params)
        except msgspec.ValidationError as e:
            raise ConfigError(f"invalid configuration: [{section}] (node {n.name}'s Params): {e}") from e
        params[section] = msgspec.to_builtins(value)
    params.update({k: v for k, v in cfg.params.items() if k in failed and k not in params})
    return msgspec.structs.replace(cfg, params=params)


def node_params(cfg: Config, section: str, params: type[Any]) -> Any:
    """A node's parameters from a configuration ``build_config`` made."""
    return msgspec.convert(cfg.params.get(section, {}), params)


def config_to_json(cfg: Config) -> str:
    """The configuration as one JSON line (for child processes and recording metadata)."""
    return msgspec.json.encode(cfg).decode()


def config_from_json(text: str) -> Config:
    """Inverse of ``config_to_json``, validated (a node's section of an older recording, at the top
    level, is taken as its parameters)."""
    try:
        return build_config(base=msgspec.json.decode(text))
    except msgspec.DecodeError as e:
        raise ConfigError(f"invalid configuration: {e}") from e
