"""The AIBO's sensors: the head's pan (a fixed sweep or commanded), the camera's pole
detections (field of view, range, occlusion, detection probability, noise, mirror-twin
misidentification, unidentified poles) and the odometry (the gait motion walked, with slip noise).

All randomness comes from one ``numpy.random.Generator`` through :class:`NoiseSource`.
The camera sits at the robot's centre. A detection is measured in its camera frame, relative
to the robot's true pose then; with motion compensation (``sensor.motion_compensation``, the
default) the vision system then re-expresses it in the robot frame at the end of the motion
step, using the gait motion it commanded between the frame and the step end (what the
odometry integrates, not the physics truth), as a real robot's software stamps percepts to
its current pose.

The gait moves the body one physics substep late (the control body's lag, see
:mod:`slam_env.physics`): the first substep of a step still walks the previous command.
:func:`gait_step_motion` is that executed motion, which the odometry reports.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from scenarios import Scenario
from scenarios.schema import PAN_LIMIT_DEG
from slam_env.field import FieldGeometry
from slam_env.physics import World
from slam_env.se2 import clip_symmetric, wrap_angle

#: How many standard deviations of noise the observation bounds leave room for; measurements
#: beyond them (probability below 1e-22) are clipped to the bounds.
BOUND_SIGMAS = 10.0


class Detections(NamedTuple):
    """One step's detections in K fixed slots (K = ``sensor.max_detections``), the first
    ``count`` holding detections in the order they were made, the rest empty.

    Empty slots of ``pose``, ``pan`` and ``time`` hold 0, not NaN: Gymnasium's ``check_env``
    compares infos with ``np.allclose``, for which NaN never equals NaN.
    """

    range: np.ndarray
    """(K,) measured range [m]; 0 in empty slots."""
    bearing: np.ndarray
    """(K,) measured bearing [rad] in the robot frame, wrapped; 0 in empty slots."""
    signature: np.ndarray
    """(K,) int64 the identity the vision system reports, -1 = unidentified or empty."""
    valid: np.ndarray
    """(K,) int8 1 where the slot holds a detection."""
    true_signature: np.ndarray
    """(K,) int64 the pole really seen; -1 in empty slots."""
    pose: np.ndarray
    """(K, 3) the true robot pose (x [m], y [m], theta [rad]) at the detection's camera frame."""
    pan: np.ndarray
    """(K,) the head pan [rad] at that frame."""
    time: np.ndarray
    """(K,) the frame's time [s]."""


class NoiseSource:
    """Scalar standard-normal, uniform [0, 1) and (for the outlier model) Student-t draws from
    ``generator``, taken in blocks (one numpy call per block instead of one per draw). The
    sequence of draws is a deterministic function of the generator's state, so a seeded
    generator gives bit-identical streams."""

    def __init__(self, generator: np.random.Generator, block: int = 1024) -> None:
        self._generator = generator
        self._block = block
        self._normals: list[float] = []
        self._uniforms: list[float] = []
        self._next_normal = self._next_uniform = 0
        self._student_t: dict[float, list[float]] = {}

    def normal(self) -> float:
        index = self._next_normal
        if index == len(self._normals):
            self._normals = self._generator.standard_normal(self._block).tolist()
            index = 0
        self._next_normal = index + 1
        return self._normals[index]

    def uniform(self) -> float:
        index = self._next_uniform
        if index == len(self._uniforms):
            self._uniforms = self._generator.random(self._block).tolist()
            index = 0
        self._next_uniform = index + 1
        return self._uniforms[index]

    def student_t(self, dof: float) -> float:
        """A Student-t draw with ``dof`` degrees of freedom, from blocks of their own (one
        buffer per ``dof``; the error models use one)."""
        draws = self._student_t.get(dof)
        if not draws:
            draws = self._generator.standard_t(dof, self._block).tolist()
            draws.reverse()
            self._student_t[dof] = draws
        return draws.pop()


class HeadSchedule:
    """Head pan angle [rad] over time: ``amplitude * sin(2 pi t / period + phase)``
    (``head.mode = "sweep"``)."""

    def __init__(self, scenario: Scenario) -> None:
        head = scenario.head
        self.amplitude = head.pan_amplitude
        self._angular_frequency = 2.0 * math.pi / head.pan_period
        self._phase = head.pan_phase

    def reset(self) -> None:
        """The schedule has no state: a function of time alone."""

    def pan(self, time: float) -> float:
        return self.amplitude * math.sin(self._angular_frequency * time + self._phase)


class CommandedHead:
    """Head pan angle [rad] over time when an agent points the head (``head.mode =
    "commanded"``): from the pan it has when a target is set, the head slews toward the target
    at ``head.pan_speed`` (at most the ERS-210's 3.011 rad/s) and holds it once there. Targets
    lie within the software limit ``+-PAN_LIMIT_DEG``, so the pan never leaves it."""

    def __init__(self, scenario: Scenario) -> None:
        self.limit = math.radians(PAN_LIMIT_DEG)
        self.speed = scenario.head.pan_speed
        self._start_pan = scenario.head.start_pan
        self.reset()

    def reset(self) -> None:
        """At ``head.start_pan_deg``, holding it."""
        self._origin = self._target = self._start_pan
        self._since = 0.0

    @property
    def target(self) -> float:
        """The pan [rad] the head is slewing toward or holding."""
        return self._target

    def point(self, target: float, time: float) -> None:
        """Slew toward ``target`` [rad, within +-limit] from where the head is at ``time`` [s]."""
        self._origin = self.pan(time)
        self._since = time
        self._target = target

    def pan(self, time: float) -> float:
        """The pan at ``time`` [s], no earlier than the last :meth:`point`."""
        travel = self.speed * (time - self._since)
        remaining = self._target - self._origin
        if abs(remaining) <= travel:
            return self._target
        return self._origin + math.copysign(travel, remaining)


def twist_motion(
    forward: float, sideways: float, turn: float, duration: float
) -> tuple[float, float, float]:
    """The exact SE(2) motion (dx [m], dy [m], dtheta [rad]), in the start frame, of the body
    twist (forward, sideways [m/s], turn [rad/s]) held for ``duration`` [s]: the chord of the
    arc, ``duration * sinc(half) * R(half) (forward, sideways)`` with half the turned angle,
    a form without cancellation at small angles."""
    half = 0.5 * turn * duration
    if half == 0.0:
        return forward * duration, sideways * duration, 0.0
    cos_half, sin_half = math.cos(half), math.sin(half)
    scale = duration * sin_half / half
    return (
        scale * (cos_half * forward - sin_half * sideways),
        scale * (sin_half * forward + cos_half * sideways),
        2.0 * half,
    )


def gait_step_motion(
    previous: tuple[float, float, float],
    command: tuple[float, float, float],
    duration: float,
    lag: float,
) -> tuple[float, float, float]:
    """(dx, dy, dtheta) the gait walks in a step of ``duration`` [s] when ``command`` follows
    ``previous``: ``previous`` for the first ``lag`` seconds (one physics substep), then
    ``command``, composed on SE(2), in the frame of the step's start pose.

    :func:`twist_motion` twice and their composition, written out: this runs every step."""
    forward, sideways, turn = command
    rest = duration - lag
    half = 0.5 * turn * rest
    if half == 0.0:
        bx, by = forward * rest, sideways * rest
    else:
        cos_half, sin_half = math.cos(half), math.sin(half)
        scale = rest * sin_half / half
        bx = scale * (cos_half * forward - sin_half * sideways)
        by = scale * (sin_half * forward + cos_half * sideways)
    forward, sideways, turn = previous
    first_half = 0.5 * turn * lag
    if first_half == 0.0:
        return forward * lag + bx, sideways * lag + by, 2.0 * half
    cos_half, sin_half = math.cos(first_half), math.sin(first_half)
    scale = lag * sin_half / first_half
    ax = scale * (cos_half * forward - sin_half * sideways)
    ay = scale * (sin_half * forward + cos_half * sideways)
    # The rotation of the first part, from the half angle without more trigonometry.
    cos_a = cos_half * cos_half - sin_half * sin_half
    sin_a = 2.0 * sin_half * cos_half
    return ax + cos_a * bx - sin_a * by, ay + sin_a * bx + cos_a * by, 2.0 * (first_half + half)


class Camera:
    """Pole detections of the camera frames of one motion step, in K fixed slots.

    In a frame with the robot at (x, y, theta) and the head at ``pan``, a pole at true range
    ``r`` and body-frame bearing ``phi`` is detected when ``r <= max_range``, the pole's centre
    lies within half the field of view of the camera axis (``|wrap(phi - pan)| <= fov / 2``),
    a uniform draw falls below ``detection_probability`` and the line of sight to it is free.
    A detection reports ``r + N(0, (range_std_fraction * r)^2)`` (clipped to
    ``[0, range_limit]``), ``wrap(phi + N(0, bearing_std^2))`` and a signature: the twin's id
    with probability ``misidentification_rate`` (poles without a twin keep theirs), -1 with
    probability ``unidentified_rate``, else the pole's id. Slots fill in frame order, within a
    frame in pole order; detections beyond K in one step are dropped (``dropped`` counts the
    step's).

    Motion compensation: :meth:`capture` may get ``motion`` = (dx, dy, dtheta), the robot's
    own account of its motion from the frame to the end of the step in the frame's body
    coordinates; the measured point ``p = r (cos phi, sin phi)`` is then reported as seen from
    the step-end pose: ``r' = |p - d|``, ``phi' = wrap(atan2(p - d) - dtheta)`` with
    ``d = (dx, dy)`` (``r'`` clipped to ``[0, range_limit]`` like ``r``). The noise is drawn in
    the frame, where the vision system makes its error.
    """

    def __init__(self, scenario: Scenario, geometry: FieldGeometry, world: World) -> None:
        sensor = scenario.sensor
        self._world = world
        self._poles = [
            (index, x, y, int(pole_id), int(twin))
            for index, ((x, y), pole_id, twin) in enumerate(
                zip(
                    geometry.pole_positions.tolist(),
                    geometry.pole_ids,
                    geometry.pole_twins,
                    strict=True,
                )
            )
        ]
        self._max_range_squared = sensor.max_range**2
        self._min_range_squared = sensor.min_range**2
        self._tan_half_fov_squared = math.tan(0.5 * sensor.fov) ** 2
        self._detection_probability = sensor.detection_probability
        self._range_std_fraction = sensor.range_std_fraction
        self._bearing_std = sensor.bearing_std
        self._misidentified = sensor.misidentification_rate
        self._unidentified = sensor.misidentification_rate + sensor.unidentified_rate
        self.capacity = sensor.max_detections
        self.range_limit = sensor.max_range * (1.0 + BOUND_SIGMAS * sensor.range_std_fraction)
        self.dropped = 0
        self._detections: list[DetectionRecord] = []
        self._empty_signature = np.full(self.capacity, -1, dtype=np.int64)

    def begin_step(self) -> None:
        self._detections = []
        self.dropped = 0

    def capture(
        self,
        x: float,
        y: float,
        theta: float,
        pan: float,
        time: float,
        noise: NoiseSource,
        motion: tuple[float, float, float] | None = None,
    ) -> None:
        """Detect poles in one camera frame taken at ``time`` [s] at robot pose (x, y, theta),
        head ``pan``; ``motion``: None, or the (dx, dy, dtheta) to compensate (class
        docstring)."""
        axis = theta + pan
        cos_axis, sin_axis = math.cos(axis), math.sin(axis)
        tan_squared, max_range_squared = self._tan_half_fov_squared, self._max_range_squared
        for index, pole_x, pole_y, pole_id, twin in self._poles:
            dx, dy = pole_x - x, pole_y - y
            # Inside the field of view: ahead of the camera and within half the FOV of its
            # axis, tested on the components along and across the axis (no trigonometry).
            along = dx * cos_axis + dy * sin_axis
            if along < 0.0:
                continue
            across = dy * cos_axis - dx * sin_axis
            if across * across > along * along * tan_squared:
                continue
            squared = dx * dx + dy * dy
            if squared > max_range_squared or squared < self._min_range_squared:
                continue
            # The detection draw comes before the (costlier) occlusion query; both must pass,
            # and the draw is made for every pole in view, so the order changes nothing else.
            if noise.uniform() >= self._detection_probability:
                continue
            if not self._world.line_of_sight(x, y, index):
                continue
            true_range = math.sqrt(squared)
            measured_range = true_range * (1.0 + self._range_std_fraction * noise.normal())
            if measured_range < 0.0:
                measured_range = 0.0
            elif measured_range > self.range_limit:
                measured_range = self.range_limit
            bearing = math.atan2(dy, dx) - theta + self._bearing_std * noise.normal()
            if motion is not None:
                measured_range, bearing = compensate(
                    measured_range, bearing, motion, self.range_limit
                )
            self.keep(
                DetectionRecord(
                    measured_range,
                    wrap_angle(bearing),
                    self.label(noise, pole_id, twin),
                    pole_id,
                    x,
                    y,
                    wrap_angle(theta),
                    pan,
                    time,
                )
            )

    def label(self, noise: NoiseSource, pole_id: int, twin: int) -> int:
        """The signature reported for a detection of pole ``pole_id`` (mirror twin ``twin``,
        -1 for none): one uniform draw decides between the twin's id, -1 and the pole's."""
        label = noise.uniform()
        if label < self._misidentified and twin >= 0:
            return twin
        if self._misidentified <= label < self._unidentified:
            return -1
        return pole_id

    def keep(self, detection: DetectionRecord) -> bool:
        """Put ``detection`` in the next free slot; False (and counted in :attr:`dropped`)
        when the K slots are full."""
        if len(self._detections) < self.capacity:
            self._detections.append(detection)
            return True
        self.dropped += 1
        return False

    def start_episode(self, noise: NoiseSource) -> None:
        """Draw what stays fixed over an episode (nothing here; see
        ``slam_env.landmark_camera``), before the reset's frame."""

    def extra_info(self) -> dict[str, np.ndarray]:
        """The step's info beyond the contract's keys (none here; see
        ``slam_env.landmark_camera``)."""
        return {}

    def slots(self) -> Detections:
        """The step's detections in the observation's K slots (see :class:`Detections`)."""
        capacity = self.capacity
        ranges = np.zeros(capacity)
        bearings = np.zeros(capacity)
        signatures = self._empty_signature.copy()
        valid = np.zeros(capacity, dtype=np.int8)
        true_signatures = self._empty_signature.copy()
        poses = np.zeros((capacity, 3))
        pans = np.zeros(capacity)
        times = np.zeros(capacity)
        count = len(self._detections)
        if count:
            columns = DetectionRecord(*zip(*self._detections, strict=True))
            ranges[:count] = columns.range
            bearings[:count] = columns.bearing
            signatures[:count] = columns.signature
            valid[:count] = 1
            true_signatures[:count] = columns.true_signature
            poses[:count, 0] = columns.x
            poses[:count, 1] = columns.y
            poses[:count, 2] = columns.theta
            pans[:count] = columns.pan
            times[:count] = columns.time
        return Detections(ranges, bearings, signatures, valid, true_signatures, poses, pans, times)


def compensate(
    measured_range: float,
    bearing: float,
    motion: tuple[float, float, float],
    range_limit: float,
) -> tuple[float, float]:
    """A measurement (range [m], bearing [rad], unwrapped) made in a camera frame, seen from
    the pose reached after ``motion`` (dx, dy, dtheta) in the frame's body coordinates: the
    point ``p = r (cos phi, sin phi)`` becomes ``(|p - d|, atan2(p - d) - dtheta)``, the range
    clipped to ``range_limit`` (:class:`Camera`, motion compensation)."""
    moved_x, moved_y, turned = motion
    seen_x = measured_range * math.cos(bearing) - moved_x
    seen_y = measured_range * math.sin(bearing) - moved_y
    measured_range = math.sqrt(seen_x * seen_x + seen_y * seen_y)
    if measured_range > range_limit:
        measured_range = range_limit
    return measured_range, math.atan2(seen_y, seen_x) - turned


class DetectionRecord(NamedTuple):
    """One detection as the camera notes it during a step, or, zipped, the columns of the
    step's detections: the true pose (x, y, theta) and head pan at its frame, and its time."""

    range: float
    bearing: float
    signature: int
    true_signature: int
    x: float
    y: float
    theta: float
    pan: float
    time: float


class Odometer:
    """Odometry: the gait motion executed over a step of ``dt``, :func:`gait_step_motion` (the
    previous command for the first physics substep, the body's lag, then the step's command,
    each integrated exactly on SE(2)), plus slip noise with standard deviations
    ``translation_std_fraction * |d|`` on dx and dy and
    ``rotation_std_fraction * |dtheta| + rotation_std_per_meter * |d|`` on dtheta, where ``d`` is
    the executed translation. Reported as (dx, dy, dtheta) in the frame of the previous pose,
    clipped to :attr:`limits` (``BOUND_SIGMAS`` standard deviations beyond the largest step)."""

    def __init__(self, scenario: Scenario) -> None:
        odometry = scenario.odometry
        self._dt = scenario.dt
        self._lag = scenario.substep
        self._translation = odometry.translation_std_fraction
        self._rotation = odometry.rotation_std_fraction
        self._rotation_per_meter = odometry.rotation_std_per_meter
        max_forward, max_sideways, max_turn = scenario.action_limits
        largest_step = math.hypot(max_forward, max_sideways) * scenario.dt
        largest_turn = max_turn * scenario.dt
        translation_limit = largest_step * (1.0 + BOUND_SIGMAS * self._translation)
        turn_limit = largest_turn * (1.0 + BOUND_SIGMAS * self._rotation)
        turn_limit += BOUND_SIGMAS * self._rotation_per_meter * largest_step
        self.limits = (translation_limit, translation_limit, min(turn_limit, math.pi))

    def executed_command(self, command: tuple[float, float, float]) -> tuple[float, float, float]:
        """The command the robot executes in the coming step when given ``command``: the
        same (an odometry gap model may hold an earlier one, ``slam_env.odometry_errors``)."""
        return command

    def executed(
        self, previous: tuple[float, float, float], command: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        """The noise-free (dx, dy, dtheta) of a step of ``command`` after ``previous``."""
        return gait_step_motion(previous, command, self._dt, self._lag)

    def measure(
        self,
        previous: tuple[float, float, float],
        command: tuple[float, float, float],
        noise: NoiseSource,
    ) -> np.ndarray:
        """(3,) measured odometry of a step of ``command`` (forward, sideways, turn) after a
        step of ``previous``."""
        executed = gait_step_motion(previous, command, self._dt, self._lag)
        return np.array(self.clip(self.slip(executed, executed, noise)))

    def slip(
        self,
        executed: tuple[float, float, float],
        reported: tuple[float, float, float],
        noise: NoiseSource,
    ) -> tuple[float, float, float]:
        """``reported`` (dx, dy, dtheta) plus the slip noise of the ``executed`` motion (three
        normal draws)."""
        dx, dy, dtheta = executed
        distance = math.sqrt(dx * dx + dy * dy)
        translation_std = self._translation * distance
        rotation_std = self._rotation * abs(dtheta) + self._rotation_per_meter * distance
        dx, dy, dtheta = reported
        dx += translation_std * noise.normal()
        dy += translation_std * noise.normal()
        dtheta += rotation_std * noise.normal()
        return dx, dy, dtheta

    def clip(self, motion: tuple[float, float, float]) -> tuple[float, float, float]:
        """``motion`` (dx, dy, dtheta) clipped to :attr:`limits`."""
        dx, dy, dtheta = motion
        limit_xy, _, limit_theta = self.limits
        if not (-limit_xy <= dx <= limit_xy and -limit_xy <= dy <= limit_xy):
            dx, dy = clip_symmetric(dx, limit_xy), clip_symmetric(dy, limit_xy)
        if not -limit_theta <= dtheta <= limit_theta:
            dtheta = clip_symmetric(dtheta, limit_theta)
        return dx, dy, dtheta

    def start_episode(self, noise: NoiseSource) -> None:
        """Draw the state an episode starts with (none here; see
        ``slam_env.odometry_errors``), at the reset."""

    #: (3,) the largest ``odometry_extra_variance`` the odometer reports, or None where it
    #: reports none (this one; see ``slam_env.odometry_errors``).
    extra_variance_limit: np.ndarray | None = None

    def extra_variance(self) -> np.ndarray | None:
        """The step's odometry variance beyond the slip noise, the observation's
        ``odometry_extra_variance`` (3,), or None for an odometer without such a model."""
        return None

    def extra_info(self) -> dict[str, Any]:
        """The step's info beyond the contract's keys (none here; see
        ``slam_env.odometry_errors``)."""
        return {}
