"""The AIBO's sensors: the head's pan schedule, the camera's pole detections (field of view,
range, occlusion, detection probability, noise, mirror-twin misidentification, unidentified
poles) and the odometry (the commanded gait motion with slip noise).

All randomness comes from one ``numpy.random.Generator`` through :class:`NoiseSource`.
The camera sits at the robot's centre; a detection's range and bearing are relative to the
robot's pose at that camera frame (bearing in the body frame, head pan accounted for).
"""

from __future__ import annotations

import math

import numpy as np

from scenarios import Scenario
from slam_env.field import FieldGeometry, wrap_angle
from slam_env.physics import World

#: How many standard deviations of noise the observation bounds leave room for; measurements
#: beyond them (probability below 1e-22) are clipped to the bounds.
BOUND_SIGMAS = 10.0


class NoiseSource:
    """Scalar standard-normal and uniform [0, 1) draws from ``generator``, taken in blocks (one
    numpy call per block instead of one per draw). The sequence of draws is a deterministic
    function of the generator's state, so a seeded generator gives bit-identical streams."""

    def __init__(self, generator: np.random.Generator, block: int = 1024) -> None:
        self._generator = generator
        self._block = block
        self._normals: list[float] = []
        self._uniforms: list[float] = []
        self._next_normal = self._next_uniform = 0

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


class HeadSchedule:
    """Head pan angle [rad] over time: ``amplitude * sin(2 pi t / period + phase)``."""

    def __init__(self, scenario: Scenario) -> None:
        head = scenario.head
        self.amplitude = head.pan_amplitude
        self._angular_frequency = 2.0 * math.pi / head.pan_period
        self._phase = head.pan_phase

    def pan(self, time: float) -> float:
        return self.amplitude * math.sin(self._angular_frequency * time + self._phase)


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
    frame in pole order; detections beyond K in one step are dropped (``dropped`` counts them).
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
        self._tan_half_fov_squared = math.tan(0.5 * sensor.fov) ** 2
        self._detection_probability = sensor.detection_probability
        self._range_std_fraction = sensor.range_std_fraction
        self._bearing_std = sensor.bearing_std
        self._misidentified = sensor.misidentification_rate
        self._unidentified = sensor.misidentification_rate + sensor.unidentified_rate
        self.capacity = sensor.max_detections
        self.range_limit = sensor.max_range * (1.0 + BOUND_SIGMAS * sensor.range_std_fraction)
        self.dropped = 0
        self._detections: list[tuple] = []
        self._empty_signature = np.full(self.capacity, -1, dtype=np.int64)

    def begin_step(self) -> None:
        self._detections = []

    def capture(self, x: float, y: float, theta: float, pan: float, noise: NoiseSource) -> None:
        """Detect poles in one camera frame taken at robot pose (x, y, theta), head ``pan``."""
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
            if squared > max_range_squared:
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
            label = noise.uniform()
            if label < self._misidentified and twin >= 0:
                signature = twin
            elif self._misidentified <= label < self._unidentified:
                signature = -1
            else:
                signature = pole_id
            if len(self._detections) < self.capacity:
                self._detections.append(
                    (
                        measured_range,
                        wrap_angle(bearing),
                        signature,
                        pole_id,
                        x,
                        y,
                        wrap_angle(theta),
                        pan,
                    )
                )
            else:
                self.dropped += 1

    def slots(self) -> tuple[np.ndarray, ...]:
        """The step's detections as (range (K,), bearing (K,), signature (K,) int64,
        valid (K,) int8, true_signature (K,) int64, detection_pose (K, 3), detection_pan (K,)),
        empty slots holding 0, 0, -1, 0, -1, 0, 0.

        Empty slots of ``detection_pose`` and ``detection_pan`` hold 0, not NaN: Gymnasium's
        ``check_env`` compares infos with ``np.allclose``, for which NaN never equals NaN."""
        capacity = self.capacity
        ranges = np.zeros(capacity)
        bearings = np.zeros(capacity)
        signatures = self._empty_signature.copy()
        valid = np.zeros(capacity, dtype=np.int8)
        true_signatures = self._empty_signature.copy()
        poses = np.zeros((capacity, 3))
        pans = np.zeros(capacity)
        count = len(self._detections)
        if count:
            columns = list(zip(*self._detections, strict=True))
            ranges[:count] = columns[0]
            bearings[:count] = columns[1]
            signatures[:count] = columns[2]
            valid[:count] = 1
            true_signatures[:count] = columns[3]
            poses[:count, 0] = columns[4]
            poses[:count, 1] = columns[5]
            poses[:count, 2] = columns[6]
            pans[:count] = columns[7]
        return ranges, bearings, signatures, valid, true_signatures, poses, pans


class Odometer:
    """Odometry: the commanded body twist (forward, sideways, turn) held over a step of ``dt``
    and integrated exactly on SE(2), plus slip noise with standard deviations
    ``translation_std_fraction * |d|`` on dx and dy and
    ``rotation_std_fraction * |dtheta| + rotation_std_per_meter * |d|`` on dtheta, where ``d`` is
    the commanded translation. Reported as (dx, dy, dtheta) in the frame of the previous pose,
    clipped to :attr:`limits` (``BOUND_SIGMAS`` standard deviations beyond the largest step)."""

    def __init__(self, scenario: Scenario) -> None:
        odometry, gait = scenario.odometry, scenario.gait
        self._dt = scenario.dt
        self._translation = odometry.translation_std_fraction
        self._rotation = odometry.rotation_std_fraction
        self._rotation_per_meter = odometry.rotation_std_per_meter
        largest_step = math.hypot(gait.max_forward, gait.max_sideways) * scenario.dt
        largest_turn = gait.max_turn * scenario.dt
        translation_limit = largest_step * (1.0 + BOUND_SIGMAS * self._translation)
        turn_limit = largest_turn * (1.0 + BOUND_SIGMAS * self._rotation)
        turn_limit += BOUND_SIGMAS * self._rotation_per_meter * largest_step
        self.limits = (translation_limit, translation_limit, min(turn_limit, math.pi))

    def commanded(self, forward: float, sideways: float, turn: float) -> tuple[float, ...]:
        """The noise-free (dx, dy, dtheta) of the command over one step."""
        dtheta = turn * self._dt
        if abs(dtheta) < 1e-9:
            return forward * self._dt, sideways * self._dt, dtheta
        sin_d, one_minus_cos = math.sin(dtheta), 1.0 - math.cos(dtheta)
        dx = (forward * sin_d - sideways * one_minus_cos) / turn
        dy = (forward * one_minus_cos + sideways * sin_d) / turn
        return dx, dy, dtheta

    def measure(
        self, forward: float, sideways: float, turn: float, noise: NoiseSource
    ) -> np.ndarray:
        """(3,) measured odometry of one step of the command."""
        dx, dy, dtheta = self.commanded(forward, sideways, turn)
        distance = math.sqrt(dx * dx + dy * dy)
        translation_std = self._translation * distance
        rotation_std = self._rotation * abs(dtheta) + self._rotation_per_meter * distance
        dx += translation_std * noise.normal()
        dy += translation_std * noise.normal()
        dtheta += rotation_std * noise.normal()
        limit_xy, _, limit_theta = self.limits
        if not (-limit_xy <= dx <= limit_xy and -limit_xy <= dy <= limit_xy):
            dx, dy = _clip(dx, limit_xy), _clip(dy, limit_xy)
        if not -limit_theta <= dtheta <= limit_theta:
            dtheta = _clip(dtheta, limit_theta)
        return np.array((dx, dy, dtheta))


def _clip(value: float, limit: float) -> float:
    """``value`` clipped to [-limit, limit]."""
    if -limit <= value <= limit:
        return value
    return math.copysign(limit, value)
