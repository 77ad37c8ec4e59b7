"""The belief observation against an independent computation on a constructed belief."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scenarios
from estimators import SlamEstimate
from slam_env.active.observations import BeliefObserver


def test_belief_features_of_a_constructed_belief():
    scenario = scenarios.load("gutmann")
    observer = BeliefObserver(scenario, seen_horizon=10.0, privileged=True)
    assert observer.space()["landmarks"].shape == (6, 6)
    observer.reset()
    observer.saw(np.array([4, -1, 1]), time=3.0)
    observer.saw(np.array([4]), time=5.0)
    pose = np.array([0.2, -0.1, 0.5])
    landmarks = np.array([[1.5, 1.0], [1.4, -1.1], [0.0, 9.0]])
    covs = np.array([np.diag([1e-4, 3e-4]), np.diag([0.04, 0.05]), np.eye(2)])
    # the estimator's labels 5, 4 and 17 (no slot: ignored)
    estimate = SlamEstimate(
        pose=pose,
        pose_cov=np.diag([1e-4, 2e-4, 1e-6]),
        landmark_ids=np.array([5, 4, 17]),
        landmarks=landmarks,
        landmark_covs=covs,
    )
    pan = -0.4
    observation = observer.observe(estimate, pan, time=8.0)
    table, robot = observation["landmarks"], observation["robot"]
    assert table.dtype == robot.dtype == np.float32
    for slot in (0, 2, 3):  # unmapped: zeros, never seen (or long ago)
        np.testing.assert_array_equal(table[slot], [0, 0, 0, 0, 0, 1])
    np.testing.assert_array_equal(table[1], [0, 0, 0, 0, 0, 0.5])  # unmapped, seen at 3 s
    for slot, row in ((5, 0), (4, 1)):
        dx, dy = landmarks[row] - pose[:2]
        relative = math.atan2(dy, dx) - pose[2] - pan
        expected = [
            1.0,
            math.sin(relative),
            math.cos(relative),
            math.hypot(dx, dy) / 3.6,
            math.log10(math.sqrt(np.trace(covs[row]))),
            1.0 if slot == 5 else 0.3,
        ]
        np.testing.assert_allclose(table[slot], expected, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(
        robot, [math.log10(math.sqrt(3e-4)), math.log10(1e-3), pan / math.radians(89.6)], rtol=1e-6
    )
    true_landmarks = np.array(scenario.field.poles[0].position)[None].repeat(6, axis=0)
    truth = observer.truth(estimate, np.array([0.01, -0.02, 0.03]), true_landmarks)
    expected_truth = np.zeros(9)
    expected_truth[5] = np.linalg.norm(landmarks[0] - true_landmarks[5])
    expected_truth[4] = np.linalg.norm(landmarks[1] - true_landmarks[4])
    expected_truth[6:] = (0.01, -0.02, 0.03)
    np.testing.assert_allclose(truth, expected_truth, rtol=1e-6)


def test_features_stay_in_their_bounds_for_extreme_beliefs():
    scenario = scenarios.load("thesis_synthetic")
    observer = BeliefObserver(scenario, seen_horizon=30.0, privileged=False)
    space = observer.space()
    estimate = SlamEstimate(
        pose=np.array([0.0, 0.0, 0.0]),
        pose_cov=np.zeros((3, 3)),
        landmark_ids=np.array([0, 1, 2]),
        landmarks=np.array([[100.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]),
        landmark_covs=np.array([np.eye(2) * 1e6, np.eye(2), np.zeros((2, 2))]),
    )
    observation = observer.observe(estimate, 1.5, time=0.0)
    assert observation in space
    assert observation["landmarks"][0, 3] == pytest.approx(4.0)
    assert observation["landmarks"][0, 4] == pytest.approx(1.0)
    assert observation["landmarks"][2, 4] == pytest.approx(-4.0)
