"""The Monte Carlo pose-consistency check, in a cheap version of examples/pose_consistency.py
(fewer seeds and steps, so a wider band): with matched noise EKF-SLAM's and FastSLAM 2.0's
(M = 100) averaged pose NEES stay inside the chi-square band over the first steps."""

import numpy as np
import pytest

from slam_env.evaluation import chi2_band
from slam_env.experiments import run
from slam_env.experiments.consistency import pose_consistency
from slam_env.experiments.runs import RunOptions

SEEDS, STEPS = 12, 120


@pytest.fixture(scope="module")
def checks():
    return pose_consistency(
        "thesis_synthetic", ["ekf", "fastslam2"], SEEDS, STEPS, params={"n_particles": 100},
        workers=1, progress=False,
    )  # fmt: skip


def test_the_check_averages_the_runs_nees_per_motion_step(checks):
    for check in checks:
        assert check.noise == "matched" and check.seeds == SEEDS
        assert check.nees.shape == (STEPS,) and np.isfinite(check.nees).all()
        assert check.band == chi2_band(3, SEEDS)
        assert check.inside == np.mean(
            (check.nees >= check.band[0]) & (check.nees <= check.band[1])
        )


@pytest.mark.parametrize("estimator", ["ekf", "fastslam2"])
def test_matched_noise_keeps_the_pose_nees_inside_its_band(checks, estimator):
    """Each step's average over 12 runs is chi-square(36) / 12 for a consistent filter; the
    99.9% band (wider than the 95% one of the full check) must hold it on 90% of the steps."""
    [check] = [check for check in checks if check.estimator == estimator]
    low, high = chi2_band(3, SEEDS, confidence=0.999)
    inside = np.mean((check.nees >= low) & (check.nees <= high))
    print(
        f"{estimator}: mean NEES {check.mean:.2f}, {inside:.0%} of {STEPS} steps in "
        f"[{low:.2f}, {high:.2f}]"
    )
    assert inside >= 0.9
    assert low <= check.mean <= high


def test_the_check_runs_the_seeds_it_is_given():
    """Seeds as a list (examples/pose_consistency.py --first-seed): the runs of those seeds."""
    [check] = pose_consistency(
        "thesis_synthetic", ["ekf"], [5], 10, workers=1, progress=False
    )  # fmt: skip
    alone = run("ekf", "thesis_synthetic", 5, options=RunOptions(max_steps=10))
    assert check.seeds == 1
    np.testing.assert_array_equal(check.nees, alone.series["nees"][1:])
