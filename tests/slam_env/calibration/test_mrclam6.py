"""The figures on the shared MRCLAM 6 recording (skipped where it is absent), on robot 4, the
one with the most gaps in its odometry records: EKF-SLAM with the importer's calibrated
defaults is consistent in the map frame and beats the figures of the uncalibrated importer,
and calibrating the file as imported finds its residual lag and scale errors at zero."""

from __future__ import annotations

import numpy as np
import pytest

import estimators
from slam_env.calibration import calibrate
from slam_env.dataset import import_mrclam
from slam_env.evaluation import GroundTruth, evaluate
from slam_env.experiments.loop import collect
from tests.slam_env.dataset.dataset_helpers import SHARED_MRCLAM

needs_mrclam6 = pytest.mark.skipif(
    not SHARED_MRCLAM.is_dir(), reason=f"{SHARED_MRCLAM} is not present"
)
BEFORE_ALIGNED_ERROR = 0.637
"""[m] EKF-SLAM's trajectory-aligned robot error on robot 4 with the importer as it was (the
commands held across gaps, no range correction, the noise of 1 s windows)."""


@pytest.fixture(scope="module")
def robot4():
    return import_mrclam(SHARED_MRCLAM, 4)


@needs_mrclam6
def test_ekf_on_robot4_is_consistent_in_the_map_frame(robot4):
    ekf = estimators.make("ekf", **robot4.estimator_defaults["ekf"])
    history = collect(ekf, robot4.steps(), seed=0)
    truth = GroundTruth.from_dataset(robot4)
    in_map = evaluate(history, truth, alignment="none").summary()
    aligned = evaluate(history, truth, alignment="trajectory").summary()
    assert 1.5 <= in_map["nees_mean"] <= 6.0
    assert aligned["robot_error_mean"] < 0.5 * BEFORE_ALIGNED_ERROR
    assert in_map["landmarks_missing"] == in_map["landmarks_spurious"] == 0


@needs_mrclam6
def test_robot4_gaps_and_residuals(robot4):
    gaps = robot4.source["gaps"]
    assert gaps["count"] == 506 and 180 < gaps["seconds"] < 190
    assert np.abs(robot4.observations["odometry_extra_variance"]).sum() > 0
    result = calibrate([robot4])
    assert abs(result.lag.seconds) < 0.05
    for error in result.scale_errors:
        if error.kind != "stopped":
            assert error.forward == pytest.approx(1.0, abs=0.08), error
