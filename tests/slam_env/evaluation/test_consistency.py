"""Consistency: pose NEES and the chi-square bands."""

import numpy as np
import pytest

from slam_env.evaluation import average_nees, chi2_band, pose_nees


def linear_kalman_filter_nees(runs: int, steps: int, covariance_scale: float) -> np.ndarray:
    """(runs, steps) NEES of a Kalman filter on x_t = x_{t-1} + u + w, z_t = x_t + v in 3-D
    (a pose with small heading), whose reported covariance is multiplied by
    ``covariance_scale`` (1 = correctly specified). All runs are filtered at once."""
    rng = np.random.default_rng(42)
    q, r = np.diag([0.02, 0.02, 0.001]), np.diag([0.05, 0.05, 0.002])
    u = np.array([0.01, 0.0, 0.0])
    x = np.zeros((runs, 3))
    mean = rng.normal(size=(runs, 3)) @ np.sqrt(r)
    cov = r.copy()  # the same for every run: a linear filter's covariance ignores the data
    result = np.empty((runs, steps))
    for t in range(steps):
        x = x + u + rng.normal(size=(runs, 3)) @ np.sqrt(q)
        z = x + rng.normal(size=(runs, 3)) @ np.sqrt(r)
        mean, cov = mean + u, cov + q
        gain = cov @ np.linalg.inv(cov + r)
        mean = mean + (z - mean) @ gain.T
        identity_minus = np.eye(3) - gain
        cov = identity_minus @ cov @ identity_minus.T + gain @ r @ gain.T  # Joseph form
        covs = np.broadcast_to(cov * covariance_scale, (runs, 3, 3))
        result[:, t] = pose_nees(mean, covs, x)
    return result


def test_nees_of_a_correctly_specified_kalman_filter_sits_inside_its_band():
    mean, lower, upper = average_nees(
        linear_kalman_filter_nees(runs=40, steps=60, covariance_scale=1.0)
    )
    inside = (mean >= lower) & (mean <= upper)
    assert inside.mean() >= 0.9
    assert lower[0] == pytest.approx(chi2_band(3, 40)[0])
    overconfident, lower, upper = average_nees(
        linear_kalman_filter_nees(runs=40, steps=60, covariance_scale=0.3)
    )
    assert ((overconfident >= lower) & (overconfident <= upper)).mean() < 0.1


def test_chi2_band_and_nees_edge_cases():
    lower, upper = chi2_band(2, 1)
    assert lower == pytest.approx(0.0506356, rel=1e-5) and upper == pytest.approx(7.37776, rel=1e-5)
    poses = np.zeros((2, 3))
    covs = np.stack([np.zeros((3, 3)), np.eye(3)])  # the exactly known pose at reset
    values = pose_nees(poses, covs, np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    assert np.isnan(values[0]) and values[1] == pytest.approx(1.0)
