"""The camera's optional error models (``[sensor.range_bias]``, ``[sensor.outliers]``,
``[sensor.clutter]``, ``[sensor.detection_falloff]``; docs/simulator.md, "Error models"): what
each draws and how it changes a detection. :class:`slam_env.landmark_camera.LandmarkCamera`
applies them; every draw comes from the episode's :class:`~slam_env.sensors.NoiseSource`, so
the same seed gives the same errors.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.error_models import Clutter, Outliers, RangeBias
from slam_env.sensors import NoiseSource

#: Signature of a false detection in ``info["true_signature"]`` (it saw no landmark).
CLUTTER_SIGNATURE = -2
#: How many outlier scales the range bound leaves room for: a heavy-tailed range error beyond
#: it is clipped to the bound (the observation space is bounded).
OUTLIER_BOUND_SCALES = 100.0
#: Standard deviations of the drawn range biases the range bound leaves room for (beyond it a
#: range is clipped; probability below 1e-22 per landmark).
BIAS_BOUND_SIGMAS = 10.0


class LandmarkBiases:
    """The range bias of each landmark for one episode: ``values`` where the scenario gives
    them, else drawn from N(mean, std^2) at the episode's start (one normal per drawn
    landmark, in landmark order; none when ``std`` is 0)."""

    def __init__(self, model: RangeBias, landmark_ids: np.ndarray) -> None:
        self._model = model
        self._ids = landmark_ids.tolist()
        self._given = dict(zip(model.ids, model.values, strict=True))
        self.largest = abs(model.mean) + BIAS_BOUND_SIGMAS * model.std
        if self._given:
            self.largest = max(self.largest, *(abs(value) for value in model.values))

    def draw(self, noise: NoiseSource) -> list[float]:
        """(n,) the biases [m] of the landmarks, in landmark order."""
        mean, std = self._model.mean, self._model.std
        biases = []
        for landmark in self._ids:
            if landmark in self._given:
                biases.append(self._given[landmark])
            elif std > 0.0:
                biases.append(mean + std * noise.normal())
            else:
                biases.append(mean)
        return biases


class OutlierDraws:
    """Whether a detection is an outlier (one uniform draw) and, if so, its standardised range
    and bearing errors: two Student-t draws with ``dof`` degrees of freedom or two normals."""

    def __init__(self, model: Outliers) -> None:
        self.rate = model.rate
        self.range_scale = model.range_std_fraction
        self.bearing_scale = model.bearing_std
        self._dof = model.dof if model.distribution == "student_t" else None

    def hit(self, noise: NoiseSource) -> bool:
        return noise.uniform() < self.rate

    def errors(self, noise: NoiseSource) -> tuple[float, float]:
        """(range, bearing) errors in units of their scales."""
        if self._dof is None:
            return noise.normal(), noise.normal()
        return noise.student_t(self._dof), noise.student_t(self._dof)


class ClutterDraws:
    """False detections of a camera frame: a Poisson count with mean ``rate`` (by inversion of
    one uniform), then per false detection three uniforms: the bearing (uniform in the field of
    view about the camera axis), the range (uniform in [min_range, max_range]) and the
    signature (a landmark id drawn uniformly with probability ``identified_fraction``, one
    more uniform, else -1)."""

    def __init__(self, model: Clutter, fov: float, max_range: float, ids: np.ndarray) -> None:
        self._rate = model.rate
        self._zero = math.exp(-model.rate)
        self._fov = fov
        self._min_range = model.min_range
        self._span = max_range - model.min_range
        self._identified = model.identified_fraction
        self._ids = ids.tolist()

    def count(self, noise: NoiseSource) -> int:
        """The number of false detections in a frame."""
        draw = noise.uniform()
        count, term = 0, self._zero
        total = term
        while draw >= total and term > 0.0:
            count += 1
            term *= self._rate / count
            total += term
        return count

    def detection(self, noise: NoiseSource) -> tuple[float, float, int]:
        """One false detection: (range [m], bearing from the camera axis [rad], the
        signature reported)."""
        offset = (noise.uniform() - 0.5) * self._fov
        distance = self._min_range + noise.uniform() * self._span
        if noise.uniform() < self._identified:
            index = min(int(noise.uniform() * len(self._ids)), len(self._ids) - 1)
            return distance, offset, self._ids[index]
        return distance, offset, -1
