"""The measurement fits on detections with known errors: the white noise, the per-landmark
bias split from it, the range's dependence on the bearing, the time scale factors."""

from __future__ import annotations

import numpy as np
import pytest

from slam_env.calibration import measurements as meas
from slam_env.se2 import integrate_odometry
from tests.slam_env.calibration.calibration_helpers import commanded_motion, log, sightings

LANDMARKS = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, 0.0], [0.0, -3.0], [2.0, 2.0], [-2.0, -2.0]])


def _detections(seed: int, **errors) -> meas.Detections:
    odometry = commanded_motion(8000, seed)
    truth = integrate_odometry(np.zeros(3), odometry)
    truth[:, :2] *= 0.2  # keep the robot among the landmarks
    found = sightings(truth, LANDMARKS, np.random.default_rng(seed + 100), **errors)
    return meas.detections([log(odometry, truth, landmarks=LANDMARKS, detections=found)])


def test_white_noise_is_recovered_and_independent():
    data = _detections(0, range_noise=0.03, bearing_noise=0.01)
    noise = meas.fit_measurement_noise(data)
    assert noise.range_noise == pytest.approx(0.03, rel=0.05)
    assert noise.bearing_noise == pytest.approx(0.01, rel=0.05)
    assert noise.range_bias_noise < 0.003
    assert noise.range_outliers == noise.bearing_outliers == 0
    for scale in meas.time_scales(data, noise):
        assert scale.significant(scale.range) == 1.0
        assert scale.significant(scale.bearing) == 1.0


def test_a_bias_per_landmark_is_split_from_the_noise_and_shows_over_many_detections():
    bias = np.array([0.03, -0.02, 0.01, -0.03, 0.02, 0.0])
    data = _detections(1, range_noise=0.01, bearing_noise=0.01, bias=bias)
    noise = meas.fit_measurement_noise(data)
    assert noise.range_noise == pytest.approx(0.01, rel=0.1)
    assert noise.range_bias_noise == pytest.approx(np.std(bias, ddof=1), rel=0.2)
    pooled = {b.landmark: b.pooled for b in meas.landmark_biases(data)}
    np.testing.assert_allclose([pooled[i] for i in range(6)], bias, atol=0.003)
    scales = {s.detections: s for s in meas.time_scales(data, noise)}
    assert scales[100].range > 2.0 * scales[10].range > 2.0  # shared errors add up
    assert scales[100].significant(scales[100].bearing) == 1.0  # the bearings do not


def test_the_range_bias_against_the_bearing():
    data = _detections(2, range_noise=0.01, bearing_noise=0.01, curve=(0.03, -0.45))
    curve = meas.bearing_curve(data)
    assert curve.offset == pytest.approx(0.03, abs=0.002)
    assert curve.curvature == pytest.approx(-0.45, abs=0.02)
    assert curve.residual_spread == pytest.approx(0.01, rel=0.1)
    assert curve.raw_spread > 1.5 * curve.residual_spread


def test_gross_errors_are_outliers():
    odometry = commanded_motion(4000, 3)
    truth = integrate_odometry(np.zeros(3), odometry) * [0.2, 0.2, 1.0]
    found = sightings(
        truth, LANDMARKS, np.random.default_rng(5), range_noise=0.02, bearing_noise=0.01
    )
    seen = np.flatnonzero(found["valid"][:, 0] == 1)
    found["bearing"][seen[:20], 0] += 0.5  # 20 misread bearings
    data = meas.detections([log(odometry, truth, landmarks=LANDMARKS, detections=found)])
    noise = meas.fit_measurement_noise(data)
    assert noise.bearing_outliers == 20
    assert noise.bearing_noise == pytest.approx(0.01, rel=0.1)


def test_mean_earlier_detections():
    data = _detections(4, range_noise=0.02, bearing_noise=0.01)
    counts = np.bincount(data.landmarks)
    counts = counts[counts > 0]
    assert meas.mean_earlier_detections(data) == pytest.approx(
        (counts * (counts - 1) / 2).sum() / counts.sum()
    )
