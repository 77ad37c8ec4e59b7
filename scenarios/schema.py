"""The scenario schema: one frozen dataclass per TOML table. Each field declares its kind, its
constraint and (where the hardware fixes it) its default; cross-field rules live in each
class's ``check``. ``docs/scenarios.md`` documents every key and the reasoning behind the
shipped values.

Units are SI; angles a person chooses are written in degrees in keys ending in ``_deg`` and
exposed in radians by the properties without that suffix.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from scenarios.error_models import (
    ERROR_MODEL_TABLES,
    Clutter,
    CorrelatedBearing,
    CorrelatedOdometryNoise,
    DetectionFalloff,
    OdometryGaps,
    OdometryHeadingBias,
    OdometryScale,
    Outliers,
    RangeBias,
)
from scenarios.errors import ScenarioError
from scenarios.kinds import (
    Array,
    Context,
    EstimatorTables,
    Flag,
    FrozenMap,
    Integer,
    OptionalTable,
    Real,
    Table,
    Tables,
    Text,
    build,
    document,
    join,
    option,
)
from scenarios.landmarks import COLORS as COLORS  # re-exported: the schema's face
from scenarios.landmarks import Field
from scenarios.landmarks import LandmarkTable as LandmarkTable
from scenarios.landmarks import Pole as Pole
from scenarios.overrides import apply_overrides
from scenarios.toml_text import format_document

#: How the robot moves: the AIBO's legged gait (forward, sideways, turn) or a differential-drive
#: base (unicycle: forward and turn, no sideways).
ROBOT_KINDS = ("legged", "differential")

#: Sony ERS-210 head pan limits (Tekkotsu ERS210Info.h): software limit and top speed.
PAN_LIMIT_DEG = 89.6
PAN_SPEED_LIMIT = 3.011

#: The most detection slots K a step may have: every step allocates and copies K-slot arrays
#: (more than any camera's frames per step times the poles of a field fill).
MAX_DETECTION_SLOTS = 4096
#: The most physics substeps a motion step may have (each is a Python call into pymunk).
MAX_SUBSTEPS = 100_000

_POSITIVE = Real(0.0, low_open=True)
_NON_NEGATIVE = Real(0.0)
_PROBABILITY = Real(0.0, 1.0)
_HEADING_DEG = Real(-180.0, 180.0, low_open=True)
_XY = Array(Real(), length=2)

_frozen = dataclasses.dataclass(frozen=True, kw_only=True)


@_frozen
class Robot:
    """The robot's body (a box), how it moves and where it starts."""

    kind: str = option(
        Text(ROBOT_KINDS),
        "legged",
        doc='"legged" (the AIBO gait: forward, sideways, turn) or "differential" (a '
        "differential-drive base: forward and turn, no sideways)",
    )
    start_position: tuple[float, float] = option(_XY, doc="(x, y) at reset [m]")
    start_heading_deg: float = option(_HEADING_DEG, doc="heading at reset [deg], from +x")
    length: float = option(_POSITIVE, 0.30, doc="body length [m] (ERS-210 about 0.3 m)")
    width: float = option(_POSITIVE, 0.15, doc="body width [m]")
    mass: float = option(_POSITIVE, 1.5, doc="mass [kg] (ERS-210 about 1.5 kg)")
    max_force: float = option(_POSITIVE, 30.0, doc="largest force the gait exerts [N]")
    max_torque: float = option(_POSITIVE, 3.0, doc="largest torque the gait exerts [N m]")
    friction: float = option(_NON_NEGATIVE, 0.5, doc="friction coefficient against walls and poles")

    @property
    def start_heading(self) -> float:
        return math.radians(self.start_heading_deg)


@_frozen
class Gait:
    """Gait limits = the action bounds (symmetric)."""

    max_forward: float = option(_POSITIVE, 0.2, doc="largest forward/backward speed [m/s]")
    max_sideways: float = option(
        _POSITIVE, 0.1, doc="largest sideways speed [m/s] (legged robots; differential: 0)"
    )
    max_turn: float = option(_POSITIVE, 1.0, doc="largest turn rate [rad/s]")


@_frozen
class Physics:
    """Integration of the world."""

    substeps: int = option(Integer(1, MAX_SUBSTEPS), doc="pymunk steps per motion step")


#: How the head moves: on its fixed sinusoid, or toward the pan an agent commands.
HEAD_MODES = ("sweep", "commanded")


@_frozen
class Head:
    """The head's pan: ``"sweep"``, the schedule pan(t) = amplitude * sin(2 pi t / period +
    phase); ``"commanded"``, slewed at ``pan_speed`` toward the pan target an agent sets
    (``AiboFieldEnv.point_head``), starting at ``start_pan_deg``, within the pan limits."""

    mode: str = option(Text(HEAD_MODES), "sweep", doc='"sweep" or "commanded"')
    pan_period: float = option(_POSITIVE, doc="period of one full swing [s]")
    pan_amplitude_deg: float = option(
        Real(0.0, PAN_LIMIT_DEG), PAN_LIMIT_DEG, doc="swing amplitude [deg]"
    )
    pan_phase_deg: float = option(_HEADING_DEG, 0.0, doc="phase at t = 0 [deg]")
    pan_speed: float = option(
        Real(0.0, PAN_SPEED_LIMIT, low_open=True),
        PAN_SPEED_LIMIT,
        doc="commanded mode: the speed the head slews at [rad/s] (ERS-210 at most 3.011)",
    )
    start_pan_deg: float = option(
        Real(-PAN_LIMIT_DEG, PAN_LIMIT_DEG), 0.0, doc="commanded mode: the pan at reset [deg]"
    )

    @property
    def pan_amplitude(self) -> float:
        return math.radians(self.pan_amplitude_deg)

    @property
    def start_pan(self) -> float:
        return math.radians(self.start_pan_deg)

    @property
    def pan_phase(self) -> float:
        return math.radians(self.pan_phase_deg)

    def check(self, key: str, context: Context) -> None:
        peak_speed = self.pan_amplitude * 2.0 * math.pi / self.pan_period
        if peak_speed > PAN_SPEED_LIMIT:
            shortest = self.pan_amplitude * 2.0 * math.pi / PAN_SPEED_LIMIT
            raise context.fail(
                join(key, "pan_period"),
                f"a period >= {shortest:.4g} s so that the peak pan speed stays within the "
                f"ERS-210's {PAN_SPEED_LIMIT} rad/s at amplitude {self.pan_amplitude_deg:g} deg",
                self.pan_period,
            )


@_frozen
class Sensor:
    """The camera and the vision system's pole detections."""

    max_range: float = option(_POSITIVE, doc="largest distance at which a pole is detected [m]")
    min_range: float = option(
        _NON_NEGATIVE,
        0.0,
        doc="shortest distance at which a pole is detected [m] (a camera tilted up, as "
        "MRCLAM's, misses what stands close)",
    )
    frame_rate: float = option(_POSITIVE, doc="camera frames per second")
    detection_probability: float = option(
        _PROBABILITY, doc="probability that a visible pole in a frame is detected"
    )
    range_std_fraction: float = option(
        _NON_NEGATIVE, doc="range noise standard deviation as a fraction of the true range"
    )
    bearing_std_deg: float = option(_NON_NEGATIVE, doc="bearing noise standard deviation [deg]")
    max_detections: int = option(
        Integer(1, MAX_DETECTION_SLOTS), doc="detection slots per step (K)"
    )
    fov_deg: float = option(
        Real(0.0, 180.0, low_open=True), 57.6, doc="horizontal field of view [deg] (ERS-210)"
    )
    misidentification_rate: float = option(
        _PROBABILITY, 0.0, doc="probability that a detection reports the mirror twin's id"
    )
    unidentified_rate: float = option(
        _PROBABILITY, 0.0, doc="probability that a detection reports signature -1"
    )
    motion_compensation: bool = option(
        Flag(),
        True,
        doc="report detections in the robot frame at the end of the step (the commanded "
        "motion since the camera frame compensated), not at the frame",
    )
    range_bias: RangeBias | None = option(
        OptionalTable(RangeBias), None, doc="a fixed range bias per landmark"
    )
    correlated_bearing: CorrelatedBearing | None = option(
        OptionalTable(CorrelatedBearing),
        None,
        doc="a bearing error shared by a frame's detections, correlated in time",
    )
    outliers: Outliers | None = option(
        OptionalTable(Outliers), None, doc="heavy-tailed range and bearing errors"
    )
    clutter: Clutter | None = option(
        OptionalTable(Clutter), None, doc="false detections at a rate per frame"
    )
    detection_falloff: DetectionFalloff | None = option(
        OptionalTable(DetectionFalloff), None, doc="detection probability falling with range"
    )

    @property
    def fov(self) -> float:
        return math.radians(self.fov_deg)

    @property
    def bearing_std(self) -> float:
        return math.radians(self.bearing_std_deg)

    def check(self, key: str, context: Context) -> None:
        if not self.min_range < self.max_range:
            raise context.fail(
                join(key, "min_range"), f"a range < max_range = {self.max_range:g}", self.min_range
            )
        if self.misidentification_rate + self.unidentified_rate > 1.0:
            raise context.fail(
                join(key, "unidentified_rate"),
                f"a rate <= 1 - misidentification_rate = {1.0 - self.misidentification_rate:g}",
                self.unidentified_rate,
            )


@_frozen
class Odometry:
    """Odometry noise: the commanded gait motion with slip noise (standard deviations)."""

    translation_std_fraction: float = option(
        _NON_NEGATIVE, doc="std of dx and dy as a fraction of the step's translation"
    )
    rotation_std_fraction: float = option(
        _NON_NEGATIVE, doc="std of dtheta as a fraction of the step's rotation"
    )
    rotation_std_per_meter: float = option(
        _NON_NEGATIVE, doc="extra std of dtheta per metre of translation [rad/m]"
    )
    scale: OdometryScale | None = option(
        OptionalTable(OdometryScale), None, doc="systematic scale errors per motion kind"
    )
    correlated: CorrelatedOdometryNoise | None = option(
        OptionalTable(CorrelatedOdometryNoise), None, doc="Gauss-Markov velocity error"
    )
    heading_bias: OdometryHeadingBias | None = option(
        OptionalTable(OdometryHeadingBias), None, doc="heading error per metre, fixed per run"
    )
    gaps: OdometryGaps | None = option(
        OptionalTable(OdometryGaps), None, doc="steps whose odometry record is missing"
    )


@_frozen
class WaypointRoute:
    """A joystick operator walking the robot through marked points, pausing at each."""

    route: tuple[int, ...] = option(
        Array(Integer(0), min_items=1), doc="indices of field.marked_points, visited in a loop"
    )
    cruise_speed: float = option(_POSITIVE, doc="forward speed away from the points [m/s]")
    approach_radius: float = option(_POSITIVE, doc="distance at which it starts slowing [m]")
    turn_gain: float = option(_POSITIVE, doc="turn rate per radian of heading error [1/s]")
    max_turn_rate: float = option(_POSITIVE, doc="largest turn rate it commands [rad/s]")
    turn_in_place_deg: float = option(
        Real(0.0, 180.0, low_open=True), doc="heading error above which it stops and turns [deg]"
    )
    pause: float = option(_NON_NEGATIVE, doc="time it stands at a reached point [s]")
    acceleration: float = option(_POSITIVE, doc="largest change of forward speed [m/s^2]")
    turn_acceleration: float = option(_POSITIVE, doc="largest change of turn rate [rad/s^2]")

    @property
    def turn_in_place(self) -> float:
        return math.radians(self.turn_in_place_deg)


@_frozen
class LoopRoute:
    """A closed rounded-rectangle loop walked at constant speed, a fixed number of steps per
    round, counter-clockwise unless ``clockwise``; it starts at the middle of its lower
    (``clockwise``: upper) side."""

    half_length: float = option(_POSITIVE, doc="half extent of the loop along x [m]")
    half_width: float = option(_POSITIVE, doc="half extent of the loop along y [m]")
    corner_radius: float = option(_POSITIVE, doc="radius of the rounded corners [m]")
    steps_per_round: int = option(Integer(2), doc="motion steps per round")
    center: tuple[float, float] = option(_XY, (0.0, 0.0), doc="centre of the loop [m]")
    clockwise: bool = option(Flag(), False, doc="walk the loop clockwise")

    @property
    def length(self) -> float:
        """The length of one round [m]."""
        straight = 4 * (self.half_length + self.half_width) - 8 * self.corner_radius
        return straight + 2 * math.pi * self.corner_radius

    def check(self, key: str, context: Context) -> None:
        if self.corner_radius > min(self.half_length, self.half_width):
            raise context.fail(
                join(key, "corner_radius"),
                f"a radius <= min(half_length, half_width) = "
                f"{min(self.half_length, self.half_width):g}",
                self.corner_radius,
            )


@_frozen
class Pilot:
    """The scripted driver of ``slam_env.autopilot``: exactly one of its two tables."""

    waypoints: WaypointRoute | None = option(OptionalTable(WaypointRoute), None)
    loop: LoopRoute | None = option(OptionalTable(LoopRoute), None)

    def check(self, key: str, context: Context) -> None:
        if (self.waypoints is None) == (self.loop is None):
            raise context.invalid(
                key, f"expected exactly one of the tables {key}.waypoints and {key}.loop"
            )


@_frozen
class Occluder:
    """A moving body (a ball or another robot) that bounces around and blocks the view."""

    kind: str = option(Text(("ball", "robot")), doc='"ball" (a circle) or "robot" (a box)')
    position: tuple[float, float] = option(_XY, doc="(x, y) at reset [m]")
    heading_deg: float = option(_HEADING_DEG, doc="direction of motion at reset [deg]")
    speed: float = option(_NON_NEGATIVE, doc="speed at reset [m/s]")
    mass: float = option(_POSITIVE, doc="mass [kg]")
    radius: float = option(_POSITIVE, 0.04, doc='radius of a "ball" [m]')
    length: float = option(_POSITIVE, 0.30, doc='length of a "robot" [m]')
    width: float = option(_POSITIVE, 0.15, doc='width of a "robot" [m]')

    @property
    def heading(self) -> float:
        return math.radians(self.heading_deg)

    @property
    def half_extent(self) -> float:
        """Radius of a circle around the body [m]."""
        if self.kind == "ball":
            return self.radius
        return 0.5 * math.hypot(self.length, self.width)


@_frozen
class Scenario:
    """A validated scenario. ``text`` (the TOML it was read from) and ``source`` (its path, its
    shipped name or ``"<string>"``) do not take part in equality: ``loads(s.text) == s``."""

    name: str = option(Text(non_empty=True), doc="the scenario's name")
    description: str = option(Text(), "", doc="one line shown by `slam-env scenarios`")
    dt: float = option(_POSITIVE, doc="duration of a motion step [s]")
    max_episode_steps: int = option(Integer(1), doc="motion steps before truncation")
    field: Field = option(Table(Field))
    robot: Robot = option(Table(Robot))
    gait: Gait = option(Table(Gait), Gait())
    physics: Physics = option(Table(Physics))
    head: Head = option(Table(Head))
    sensor: Sensor = option(Table(Sensor))
    odometry: Odometry = option(Table(Odometry))
    pilot: Pilot = option(Table(Pilot))
    occluders: tuple[Occluder, ...] = option(Tables(Occluder), ())
    estimators: Mapping[str, Mapping[str, Any]] = option(EstimatorTables(), FrozenMap())
    text: str = dataclasses.field(default="", compare=False, repr=False)
    source: str = dataclasses.field(default="<string>", compare=False)

    @property
    def substep(self) -> float:
        """Duration of one physics substep [s]."""
        return self.dt / self.physics.substeps

    @property
    def substeps_per_frame(self) -> int:
        """Physics substeps between two camera frames."""
        return round(1.0 / (self.sensor.frame_rate * self.substep))

    @property
    def pole_ids(self) -> tuple[int, ...]:
        """The ids of every landmark (``field.all_landmarks``), in the simulator's order."""
        return tuple(pole.id for pole in self.field.all_landmarks)

    @property
    def action_limits(self) -> tuple[float, float, float]:
        """The symmetric action bounds (forward [m/s], sideways [m/s], turn [rad/s]): the
        gait limits, with no sideways motion for a differential-drive robot."""
        gait = self.gait
        sideways = 0.0 if self.robot.kind == "differential" else gait.max_sideways
        return gait.max_forward, sideways, gait.max_turn

    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario:
        """A new validated scenario with the dotted ``overrides`` applied, e.g.
        ``{"sensor.misidentification_rate": 0.1, "field.poles.0.radius": 0.04}``. Its ``text``
        is the whole overridden scenario, so ``scenarios.loads(new.text) == new``."""
        source = f"{self.source} (with overrides)"
        data = document(self)
        header = f"Scenario {self.name!r} from {self.source} with overrides:"
        text = apply_overrides(data, overrides, header=header, source=source)
        return build_scenario(data, text=text, source=source)

    def without_error_models(self, *tables: str) -> Scenario:
        """A new validated scenario with the error models ``tables`` off (dotted names of
        ``scenarios.error_models.ERROR_MODEL_TABLES``; none given: all of them), its ``text``
        the whole scenario written out. Raises :class:`ScenarioError` for another name."""
        chosen = tables or ERROR_MODEL_TABLES
        unknown = [name for name in chosen if name not in ERROR_MODEL_TABLES]
        if unknown:
            raise ScenarioError(
                f"{self.source}: {', '.join(unknown)}: not an error model; expected one of "
                f"{', '.join(ERROR_MODEL_TABLES)}"
            )
        data = document(self)
        for name in chosen:
            section, table = name.split(".")
            data[section].pop(table, None)
        source = f"{self.source} (without {', '.join(chosen)})"
        header = f"# Scenario {self.name!r} from {self.source} without {', '.join(chosen)}\n"
        return build_scenario(data, text=header + format_document(data), source=source)

    def check(self, key: str, context: Context) -> None:
        frames = 1.0 / (self.sensor.frame_rate * self.substep)
        if frames < 1.0 - 1e-9 or abs(frames - round(frames)) > 1e-6 * frames:
            raise context.fail(
                "sensor.frame_rate",
                f"a rate whose frame interval is a whole number of physics substeps "
                f"(dt / physics.substeps = {self.substep:.6g} s), e.g. "
                f"{1.0 / self.substep:.6g} or {1.0 / (2 * self.substep):.6g}",
                self.sensor.frame_rate,
            )
        self._check_robot_start(context)
        self._check_pilot(context)
        self._check_error_models(context)
        for index, occluder in enumerate(self.occluders):
            if not _inside(self.field, occluder.position, occluder.half_extent):
                raise context.fail(
                    f"occluders.{index}.position",
                    "a point at which the occluder lies inside the field",
                    list(occluder.position),
                )

    def _check_robot_start(self, context: Context) -> None:
        reach = 0.5 * math.hypot(self.robot.length, self.robot.width)
        position = self.robot.start_position
        if not _inside(self.field, position, reach):
            raise context.fail(
                "robot.start_position",
                f"a point at least {reach:.3g} m (half the robot's diagonal) inside the field",
                list(position),
            )
        for pole in self.field.all_landmarks:
            if pole.solid and math.dist(position, pole.position) < reach + pole.radius:
                raise context.fail(
                    "robot.start_position",
                    f"a point at least {reach + pole.radius:.3g} m from pole {pole.id}",
                    list(position),
                )

    def _check_pilot(self, context: Context) -> None:
        waypoints, loop = self.pilot.waypoints, self.pilot.loop
        if waypoints is not None:
            count = len(self.field.marked_points)
            for index, point in enumerate(waypoints.route):
                if point >= count:
                    raise context.fail(
                        f"pilot.waypoints.route.{index}",
                        f"an index of field.marked_points (0..{count - 1})",
                        point,
                    )
            if waypoints.cruise_speed > self.gait.max_forward:
                raise context.fail(
                    "pilot.waypoints.cruise_speed",
                    f"a speed <= gait.max_forward = {self.gait.max_forward:g}",
                    waypoints.cruise_speed,
                )
            if waypoints.max_turn_rate > self.gait.max_turn:
                raise context.fail(
                    "pilot.waypoints.max_turn_rate",
                    f"a rate <= gait.max_turn = {self.gait.max_turn:g}",
                    waypoints.max_turn_rate,
                )
        if loop is not None:
            cx, cy = loop.center
            if (
                abs(cx) + loop.half_length >= self.field.length / 2
                or abs(cy) + loop.half_width >= self.field.width / 2
            ):
                raise context.invalid(
                    "pilot.loop",
                    "expected a loop (center +- half_length, half_width) inside the field",
                )

    def _check_error_models(self, context: Context) -> None:
        sensor = self.sensor
        if sensor.range_bias is not None:
            known = set(self.pole_ids)
            for index, landmark in enumerate(sensor.range_bias.ids):
                if landmark not in known:
                    raise context.fail(
                        f"sensor.range_bias.ids.{index}", "the id of a landmark", landmark
                    )
        if sensor.clutter is not None and sensor.clutter.min_range >= sensor.max_range:
            raise context.fail(
                "sensor.clutter.min_range",
                f"a range < sensor.max_range = {sensor.max_range:g}",
                sensor.clutter.min_range,
            )


def _inside(field: Field, position: tuple[float, float], margin: float) -> bool:
    x, y = position
    return abs(x) + margin <= field.length / 2 and abs(y) + margin <= field.width / 2


def build_scenario(data: Mapping[str, Any], *, text: str, source: str) -> Scenario:
    """The validated scenario of the TOML ``data`` read from ``text``; ``source`` names it in
    error messages and becomes ``Scenario.source``."""
    scenario = build(Scenario, data, "", Context(source))
    return dataclasses.replace(scenario, text=text, source=source)
