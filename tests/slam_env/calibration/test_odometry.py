"""The odometry fits on logs with known errors: the noise coefficients at every window, their
growth where errors are correlated, the scale per motion kind, the lag and the gaps."""

from __future__ import annotations

import numpy as np
import pytest

from slam_env.calibration import odometry as odo
from slam_env.dataset.importers.common import GAP_EXTRA
from slam_env.se2 import integrate_odometry
from tests.slam_env.calibration.calibration_helpers import (
    DT,
    commanded_motion,
    log,
    model_noise,
    noisy_log,
)


def test_windows_hold_the_error_of_the_composed_odometry():
    odometry = commanded_motion(60)
    truth = integrate_odometry(np.zeros(3), odometry)
    truth[:, 0] += 0.01 * np.arange(61)  # the truth drifts 1 cm per step along x
    data = odo.windows([log(odometry, truth)], 10)
    assert len(data) == 6
    # in each window's first frame the extra 10 cm along field x
    headings = truth[np.arange(6) * 10, 2]
    np.testing.assert_allclose(data.errors[:, 0], 0.1 * np.cos(headings), atol=1e-12)
    np.testing.assert_allclose(data.errors[:, 1], -0.1 * np.sin(headings), atol=1e-12)
    np.testing.assert_allclose(data.errors[:, 2], 0.0, atol=1e-12)


@pytest.mark.parametrize("steps", [1, 10])
def test_white_errors_give_the_model_at_every_window(steps):
    data = odo.windows([noisy_log(20_000, 0.2, 0.3, 0.5, seed=s) for s in (0, 1)], steps)
    fitted = odo.fit_motion_noise(data).values
    assert fitted["motion_noise"] == pytest.approx(0.2, rel=0.1)
    assert fitted["turn_noise"] == pytest.approx(0.3, rel=0.1)
    assert fitted["drift_noise"] == pytest.approx(0.5, rel=0.1)


def test_correlated_errors_make_the_coefficients_grow_with_the_window():
    odometry = commanded_motion(6000, seed=3)
    # each 50-step stretch turns by 10% more or less than the odometry says: a scale error
    rng = np.random.default_rng(4)
    scale = np.repeat(1.0 + 0.1 * rng.standard_normal(6001 // 50 + 1), 50)[:6001]
    actual = odometry.copy()
    actual[:, 2] *= scale
    data = [log(odometry, integrate_odometry(np.zeros(3), actual))]
    short, long = (odo.fit_motion_noise(odo.windows(data, n)).values for n in (1, 30))
    assert long["turn_noise"] > 3.0 * short["turn_noise"]


def test_scale_errors_per_motion_kind():
    odometry = commanded_motion(4000, seed=5)
    actual = odometry.copy()
    turning = odo.step_kinds(odometry, DT) == odo.TURNING
    actual[turning, 0] *= 0.7  # the robot covers 70% of the forward motion while turning
    actual[~turning, 0] *= 1.05
    truth = integrate_odometry(np.zeros(3), actual)
    errors = {e.kind: e for e in odo.scale_errors(odo.windows([log(odometry, truth)], 10))}
    assert errors["turning"].forward == pytest.approx(0.7, abs=0.01)
    assert errors["turning"].turn == pytest.approx(1.0, abs=0.01)
    assert errors["driving"].forward == pytest.approx(1.05, abs=0.01)
    assert errors["stopped"].windows > 0 and errors["stopped"].forward == pytest.approx(0.0)


def test_the_lag_of_the_truth_behind_the_odometry():
    odometry = commanded_motion(8000, seed=6)
    noise = model_noise(odometry, 0.05, 0.05, 0.05, seed=7)
    late = np.roll(odometry, 2, axis=0)  # the robot moves two steps after the odometry says
    late[:2] = 0.0
    lagging = log(odometry, integrate_odometry(np.zeros(3), late + noise))
    on_time = log(odometry, integrate_odometry(np.zeros(3), odometry + noise))
    assert odo.odometry_lag([lagging]).seconds == pytest.approx(2 * DT, abs=0.02)
    assert odo.odometry_lag([on_time]).seconds == 0.0


def test_gap_fit_finds_the_fraction_of_the_held_command():
    odometry = commanded_motion(12_000, seed=8)
    rng = np.random.default_rng(9)
    gap = np.zeros((odometry.shape[0], 3))
    in_gap = rng.random(odometry.shape[0]) < 0.2
    in_gap[0] = False
    gap[in_gap, 0] = np.hypot(odometry[in_gap, 0], odometry[in_gap, 1])
    gap[in_gap, 1] = odometry[in_gap, 2]
    gap[in_gap, 2] = DT
    actual = odometry.copy()
    actual[in_gap] *= 0.8  # across gaps the robot moves 80% of the held command
    truth = integrate_odometry(np.zeros(3), actual + model_noise(odometry, 0.1, 0.1, 0.1, 10))
    data = odo.windows([log(odometry, truth, extras={GAP_EXTRA: gap})], 10)
    result = odo.fit_gaps(data, odo.fit_motion_noise(data), applied_scale=1.0)
    assert result.scale == pytest.approx(0.8, abs=0.03)
    assert result.seconds == pytest.approx(in_gap.sum() * DT, rel=0.05)


def test_no_gap_record_no_gap_fit():
    data = odo.windows([noisy_log(2000, 0.1, 0.1, 0.1)], 10)
    assert odo.fit_gaps(data, odo.fit_motion_noise(data), 1.0) is None


def test_mean_span_without_detection():
    odometry = commanded_motion(100)
    dataset = log(odometry, integrate_odometry(np.zeros(3), odometry))
    # no detection at all: one stretch of 100 steps, half of it on average since the start
    assert odo.mean_span_without_detection([dataset]) == pytest.approx(50.0)
