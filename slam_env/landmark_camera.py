"""The camera for fields of many landmarks and for the sensing error models:
:class:`LandmarkCamera`, and :func:`make_camera`, which picks it or the plain
:class:`~slam_env.sensors.Camera` for a scenario.

With many landmarks the field-of-view test runs over all of them at once in numpy (the
plain camera's per-pole Python loop is the fastest for the AIBO's six poles, not for a
thousand); the landmarks it finds are then handled one by one in landmark order, with the
same draws in the same order as the plain camera, so that without error models both cameras
give bit-identical detections (tested). The error models (``slam_env.sensing_errors``) add
their draws only when they are on.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios import Scenario
from slam_env.field import FieldGeometry
from slam_env.physics import World
from slam_env.se2 import wrap_angle
from slam_env.sensing_errors import (
    CLUTTER_SIGNATURE,
    OUTLIER_BOUND_SCALES,
    ClutterDraws,
    LandmarkBiases,
    OutlierDraws,
)
from slam_env.sensors import Camera, DetectionRecord, NoiseSource, compensate

#: Above this many landmarks the field-of-view test is vectorised over them (measured: the
#: Python loop costs about 0.25 us a landmark, the numpy test about 20 us a frame, the same at
#: about 70 landmarks).
VECTORISED_LANDMARKS = 64

#: The info keys of the sensing error models' ground truth (each only where its model is on).
TRUTH_KEYS = ("detection_range_bias", "detection_outlier", "detection_bearing_drift")

Candidate = tuple[int, float, float, float]
"""A landmark in view of a frame: (index, dx, dy, squared distance) with (dx, dy) its offset
from the camera [m] in the field frame."""


def make_camera(scenario: Scenario, geometry: FieldGeometry, world: World) -> Camera:
    """The camera of ``scenario``: the plain :class:`~slam_env.sensors.Camera` for a few
    landmarks without sensing error models (the shipped scenarios), else a
    :class:`LandmarkCamera`."""
    sensor = scenario.sensor
    modelled = any(
        model is not None
        for model in (
            sensor.range_bias,
            sensor.correlated_bearing,
            sensor.outliers,
            sensor.clutter,
            sensor.detection_falloff,
        )
    )
    if modelled or len(geometry.pole_ids) > VECTORISED_LANDMARKS:
        return LandmarkCamera(scenario, geometry, world)
    return Camera(scenario, geometry, world)


class LandmarkCamera(Camera):
    """The :class:`~slam_env.sensors.Camera` with a vectorised field-of-view test and the
    sensing error models (docs/simulator.md, "Error models"):

    - range bias: each landmark's bias (drawn at the episode's start) is added to its measured
      range; ``info["detection_range_bias"]`` (K,) holds the bias of each slot's detection;
    - correlated bearing: a Gauss-Markov bearing error, advanced at each frame by the time
      since the last (one normal) and added to every landmark detection's bearing of the
      frame; ``info["detection_bearing_drift"]`` (K,) [rad] holds each slot's (0 for clutter);
    - outliers: a detection is an outlier with probability ``rate`` (one uniform); its range
      and bearing errors are then the outlier distribution's instead of the Gaussian noise;
      ``info["detection_outlier"]`` (K,) int8 marks them;
    - detection fall-off: the detection draw compares against ``detection_probability``
      times the fall-off factor at the landmark's true range;
    - clutter: after a frame's landmarks, its false detections (``true_signature`` -2), with
      the frame's pose, pan and time, compensated like the others.

    The range bound (:attr:`range_limit`) grows by the largest bias and to
    ``OUTLIER_BOUND_SCALES`` outlier scales; ranges are clipped to ``[0, range_limit]``.

    Args:
        vectorised: test the field of view in numpy; None: when there are more than
            :data:`VECTORISED_LANDMARKS` landmarks.
    """

    def __init__(
        self,
        scenario: Scenario,
        geometry: FieldGeometry,
        world: World,
        *,
        vectorised: bool | None = None,
    ) -> None:
        super().__init__(scenario, geometry, world)
        sensor = scenario.sensor
        self._xs = geometry.pole_positions[:, 0].copy()
        self._ys = geometry.pole_positions[:, 1].copy()
        self._ids = geometry.pole_ids.tolist()
        self._twins = geometry.pole_twins.tolist()
        count = len(geometry.pole_ids)
        self._vectorised = count > VECTORISED_LANDMARKS if vectorised is None else vectorised
        self._falloff = sensor.detection_falloff
        self._outliers = None if sensor.outliers is None else OutlierDraws(sensor.outliers)
        self._clutter = (
            None
            if sensor.clutter is None
            else ClutterDraws(sensor.clutter, sensor.fov, sensor.max_range, geometry.pole_ids)
        )
        self._bias_model = (
            None
            if sensor.range_bias is None
            else LandmarkBiases(sensor.range_bias, geometry.pole_ids)
        )
        self._biases: list[float] = [0.0] * count
        self._drift_model = sensor.correlated_bearing
        self._drift = 0.0
        self._frame_time = 0.0
        if self._outliers is not None:
            self.range_limit = max(
                self.range_limit,
                sensor.max_range * (1.0 + OUTLIER_BOUND_SCALES * self._outliers.range_scale),
            )
        if self._bias_model is not None:
            self.range_limit += self._bias_model.largest
        self._slot_biases: list[float] = []
        self._slot_outliers: list[int] = []
        self._slot_drifts: list[float] = []

    def begin_step(self) -> None:
        super().begin_step()
        self._slot_biases = []
        self._slot_outliers = []
        self._slot_drifts = []

    def start_episode(self, noise: NoiseSource) -> None:
        """Draw the episode's range biases and start the correlated bearing error, stationary
        (when those models are on)."""
        if self._bias_model is not None:
            self._biases = self._bias_model.draw(noise)
        if self._drift_model is not None:
            self._drift = self._drift_model.std * noise.normal()
            self._frame_time = 0.0

    def _advance_drift(self, time: float, noise: NoiseSource) -> float:
        """The correlated bearing error [rad] of the frame at ``time`` [s] (one normal)."""
        model = self._drift_model
        decay = math.exp(-(time - self._frame_time) / model.correlation_time)
        self._drift = decay * self._drift + math.sqrt(1.0 - decay * decay) * model.std * (
            noise.normal()
        )
        self._frame_time = time
        return self._drift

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
        """Detect the landmarks of one camera frame, then its false detections (the class
        docstring; the arguments as :meth:`Camera.capture`)."""
        axis = theta + pan
        cos_axis, sin_axis = math.cos(axis), math.sin(axis)
        candidates = (
            self._in_view_vectorised(x, y, cos_axis, sin_axis)
            if self._vectorised
            else self._in_view(x, y, cos_axis, sin_axis)
        )
        falloff, outliers = self._falloff, self._outliers
        drift = 0.0 if self._drift_model is None else self._advance_drift(time, noise)
        for index, dx, dy, squared in candidates:
            probability = self._detection_probability
            if falloff is not None:
                probability *= falloff.factor(math.sqrt(squared))
            if noise.uniform() >= probability:
                continue
            if not self._world.line_of_sight(x, y, index):
                continue
            true_range = math.sqrt(squared)
            outlier = outliers is not None and outliers.hit(noise)
            if outlier:
                range_error, bearing_error = outliers.errors(noise)
                measured_range = true_range * (1.0 + outliers.range_scale * range_error)
                bearing = math.atan2(dy, dx) - theta + outliers.bearing_scale * bearing_error
            else:
                measured_range = true_range * (1.0 + self._range_std_fraction * noise.normal())
                bearing = math.atan2(dy, dx) - theta + self._bearing_std * noise.normal()
            if drift:
                bearing += drift
            bias = self._biases[index]
            if self._bias_model is not None:
                measured_range += bias
            if measured_range < 0.0:
                measured_range = 0.0
            elif measured_range > self.range_limit:
                measured_range = self.range_limit
            if motion is not None:
                measured_range, bearing = compensate(
                    measured_range, bearing, motion, self.range_limit
                )
            pole_id = self._ids[index]
            signature = self.label(noise, pole_id, self._twins[index])
            self._keep_with_truth(
                DetectionRecord(
                    measured_range,
                    wrap_angle(bearing),
                    signature,
                    pole_id,
                    x,
                    y,
                    wrap_angle(theta),
                    pan,
                    time,
                ),
                bias,
                int(outlier),
                drift,
            )
        if self._clutter is not None:
            self._capture_clutter((x, y, theta, pan, time), noise, motion)

    def _capture_clutter(
        self,
        frame: tuple[float, float, float, float, float],
        noise: NoiseSource,
        motion: tuple[float, float, float] | None,
    ) -> None:
        """The false detections of the frame at pose (x, y, theta), pan and time ``frame``."""
        x, y, theta, pan, time = frame
        clutter = self._clutter
        for _ in range(clutter.count(noise)):
            measured_range, offset, signature = clutter.detection(noise)
            bearing = pan + offset
            if motion is not None:
                measured_range, bearing = compensate(
                    measured_range, bearing, motion, self.range_limit
                )
            self._keep_with_truth(
                DetectionRecord(
                    measured_range,
                    wrap_angle(bearing),
                    signature,
                    CLUTTER_SIGNATURE,
                    x,
                    y,
                    wrap_angle(theta),
                    pan,
                    time,
                ),
                0.0,
                0,
                0.0,
            )

    def _keep_with_truth(
        self, detection: DetectionRecord, bias: float, outlier: int, drift: float
    ) -> None:
        if self.keep(detection):
            self._slot_biases.append(bias)
            self._slot_outliers.append(outlier)
            self._slot_drifts.append(drift)

    def _in_view(self, x: float, y: float, cos_axis: float, sin_axis: float) -> list[Candidate]:
        """The landmarks within the field of view and range, one by one (the plain camera's
        test)."""
        tan_squared, max_range_squared = self._tan_half_fov_squared, self._max_range_squared
        found = []
        for index, pole_x, pole_y, _, _ in self._poles:
            dx, dy = pole_x - x, pole_y - y
            along = dx * cos_axis + dy * sin_axis
            if along < 0.0:
                continue
            across = dy * cos_axis - dx * sin_axis
            if across * across > along * along * tan_squared:
                continue
            squared = dx * dx + dy * dy
            if self._min_range_squared <= squared <= max_range_squared:
                found.append((index, dx, dy, squared))
        return found

    def _in_view_vectorised(
        self, x: float, y: float, cos_axis: float, sin_axis: float
    ) -> list[Candidate]:
        """:meth:`_in_view` over all landmarks at once: the same floating-point operations
        elementwise, so the same landmarks with the same offsets, in landmark order."""
        dx = self._xs - x
        dy = self._ys - y
        along = dx * cos_axis + dy * sin_axis
        across = dy * cos_axis - dx * sin_axis
        squared = dx * dx + dy * dy
        inside = (
            (along >= 0.0)
            & (across * across <= along * along * self._tan_half_fov_squared)
            & (squared <= self._max_range_squared)
            & (squared >= self._min_range_squared)
        )
        indices = np.flatnonzero(inside)
        return list(
            zip(
                indices.tolist(),
                dx[indices].tolist(),
                dy[indices].tolist(),
                squared[indices].tolist(),
                strict=True,
            )
        )

    def extra_info(self) -> dict[str, np.ndarray]:
        """``detection_range_bias`` (K,) [m] with the range bias model,
        ``detection_outlier`` (K,) int8 with the outlier model, ``detection_bearing_drift``
        (K,) [rad] with the correlated bearing model (0 in empty slots)."""
        info = {}
        count = len(self._slot_biases)
        if self._bias_model is not None:
            biases = np.zeros(self.capacity)
            biases[:count] = self._slot_biases
            info["detection_range_bias"] = biases
        if self._outliers is not None:
            outliers = np.zeros(self.capacity, dtype=np.int8)
            outliers[:count] = self._slot_outliers
            info["detection_outlier"] = outliers
        if self._drift_model is not None:
            drifts = np.zeros(self.capacity)
            drifts[:count] = self._slot_drifts
            info["detection_bearing_drift"] = drifts
        return info
