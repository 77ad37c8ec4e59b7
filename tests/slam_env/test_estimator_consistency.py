"""EKF-SLAM is consistent on the simulator when its noise parameters are the simulator's: over a
Monte Carlo batch its pose NEES and its NIS sit inside their 95% chi-square bands.

This checks the simulator as much as the filter: the observations must be what the estimators'
models say (measurements relative to the end-of-step pose, odometry = the motion the gait
walked, noise of the configured form and size). Before the simulator compensated the motion
between a camera frame and the step end, and before the odometry included the gait's
one-substep lag, both NEES and NIS on ``gutmann`` were far outside these bands (NEES 6.2, NIS
2.14 over 100 seeds x 400 steps; docs/simulator.md has the account).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import estimators
import scenarios
from slam_env.dataset import record
from slam_env.evaluation import GroundTruth, average_nees, chi2_band, evaluate, nis_from_diagnostics
from slam_env.experiments import Replay, collect

# name: (seeds, motion steps). Runs are independent (one seed each); the steps of one run are
# not, which the NEES criterion below allows for.
BATCHES = {"thesis_synthetic": (32, 400), "gutmann": (12, 250)}


def matched_parameters(scenario: scenarios.Scenario) -> dict:
    """EKF-SLAM's parameters equal to the simulator's noise (docs/estimators.md): standard
    deviations, range noise proportional to the range, the odometry model's slip noise, known
    data association (the labels are clean: misidentification is off)."""
    sensor, odometry = scenario.sensor, scenario.odometry
    return {
        "noise_reading": "std",
        "range_noise": sensor.range_std_fraction,
        "min_range_noise": 1e-6,  # the simulator has no floor; the estimator needs one > 0
        "bearing_noise": sensor.bearing_std,
        "motion_model": "odometry",
        "motion_noise": odometry.translation_std_fraction,
        "turn_noise": odometry.rotation_std_fraction,
        "drift_noise": odometry.rotation_std_per_meter,
        "association": "known",
    }


def monte_carlo(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(NEES (N, T) per run and step, every NIS of every run) of EKF-SLAM on ``name``."""
    seeds, steps = BATCHES[name]
    scenario = scenarios.load(name).with_overrides(
        {"max_episode_steps": steps, "sensor.misidentification_rate": 0.0}
    )
    parameters = matched_parameters(scenario)
    nees, nis = [], []
    for seed in range(seeds):
        dataset = record(scenario, seed)
        history = collect(estimators.make("ekf", **parameters), Replay(dataset.steps()), seed=seed)
        nees.append(evaluate(history, GroundTruth.from_dataset(dataset)).nees)
        nis.append(nis_from_diagnostics(history.diagnostics))
    nis = np.concatenate(nis)
    return np.array(nees), nis[np.isfinite(nis)]


@pytest.fixture(scope="module", params=sorted(BATCHES))
def batch(request):
    return request.param, *monte_carlo(request.param)


def test_pose_nees_is_inside_its_band(batch):
    name, nees, _ = batch
    runs = nees.shape[0]
    mean, lower, upper = average_nees(nees)
    defined = np.isfinite(mean)
    assert defined[1:].all(), "the pose covariance is positive definite after the reset"
    # At each step the average over N consistent runs is chi-square(3N) / N. Averaged over the
    # steps as well it is no wider spread (the steps of a run are correlated, so the time
    # average is not sharper by much): it must lie inside that same band.
    band = chi2_band(3, runs)
    assert (lower[defined] == band[0]).all() and (upper[defined] == band[1]).all()
    overall = float(mean[defined].mean())
    print(f"{name}: pose NEES {overall:.2f}, 95% band [{band[0]:.2f}, {band[1]:.2f}]")
    assert band[0] <= overall <= band[1]
    # No stretch of the run is far out either: each tenth of the run, averaged, is inside
    # the band with the confidence shared among the ten (Bonferroni: 1 - 0.05 / 10).
    part_band = chi2_band(3, runs, confidence=1.0 - 0.05 / 10)
    for part in np.array_split(mean[defined], 10):
        assert part_band[0] <= part.mean() <= part_band[1]


def test_nis_is_inside_its_band(batch):
    name, _, nis = batch
    # Innovations of a consistent filter are white: every NIS is an independent chi-square(2).
    band = chi2_band(2, nis.size)
    print(f"{name}: NIS {nis.mean():.3f} over {nis.size}, 95% band [{band[0]:.3f}, {band[1]:.3f}]")
    assert nis.size > 1000
    assert band[0] <= nis.mean() <= band[1]
    # The distribution, not only the mean: as many beyond the chi-square(2) 95% point as it
    # leaves there (binomial 5 sigma).
    beyond = float(np.mean(nis > -2.0 * math.log(0.05)))
    assert abs(beyond - 0.05) < 5 * math.sqrt(0.05 * 0.95 / nis.size)
