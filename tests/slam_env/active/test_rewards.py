"""Every reward term against an independent computation on constructed beliefs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from estimators import SlamEstimate
from slam_env.active import rewards


def _estimate(pose_cov, ids, landmark_covs) -> SlamEstimate:
    ids = np.array(ids, dtype=np.int64)
    return SlamEstimate(
        pose=np.zeros(3),
        pose_cov=np.array(pose_cov, dtype=float),
        landmark_ids=ids,
        landmarks=np.zeros((ids.size, 2)),
        landmark_covs=np.array(landmark_covs, dtype=float).reshape(ids.size, 2, 2),
    )


def _gaussian_entropy(cov: np.ndarray) -> float:
    """0.5 log((2 pi e)^k det(cov)), the textbook form."""
    k = cov.shape[0]
    return 0.5 * (k * math.log(2 * math.pi * math.e) + math.log(np.linalg.det(cov)))


def test_information_terms_on_a_constructed_step():
    floor_pose = np.diag(np.square(rewards.POSE_FLOOR))
    floor_landmark = np.eye(2) * rewards.LANDMARK_FLOOR**2
    before_pose = np.array([[4e-4, 1e-4, 0.0], [1e-4, 9e-4, 2e-5], [0.0, 2e-5, 1e-3]])
    after_pose = np.diag([1e-4, 2e-4, 5e-4])
    landmark_a = np.array([[0.01, 0.002], [0.002, 0.02]])
    landmark_b = np.diag([0.04, 0.01])
    previous = _estimate(before_pose, [3, 1], [landmark_a, landmark_b])
    # landmark 1 shrank, 3 stayed, 5 is new (its covariance must not count)
    current = _estimate(after_pose, [3, 1, 5], [landmark_a, landmark_b / 4, np.eye(2)])
    terms = rewards.reward_terms(
        previous, current, position_error=0.012, head_travel=0.3, gait_effort=0.5
    )
    assert terms["position_gain"] == pytest.approx((4e-4 + 9e-4) - (1e-4 + 2e-4))
    # landmark 3 unchanged, 1 lost 3/4 of its trace 0.05, the new 5 does not count
    assert terms["map_gain"] == pytest.approx(terms["position_gain"] + 0.75 * 0.05)
    logdet = math.log(np.linalg.det(before_pose + floor_pose)) - math.log(
        np.linalg.det(after_pose + floor_pose)
    )
    assert terms["pose_logdet_gain"] == pytest.approx(logdet)
    entropy_before = _gaussian_entropy(before_pose + floor_pose) + sum(
        _gaussian_entropy(c + floor_landmark) for c in (landmark_a, landmark_b)
    )
    entropy_after = _gaussian_entropy(after_pose + floor_pose) + sum(
        _gaussian_entropy(c + floor_landmark) for c in (landmark_a, landmark_b / 4)
    )
    assert terms["entropy_gain"] == pytest.approx(entropy_before - entropy_after)
    assert terms["new_landmarks"] == 1.0
    assert (terms["position_error"], terms["head_travel"], terms["gait_effort"]) == (
        0.012,
        0.3,
        0.5,
    )


def test_the_exactly_known_start_pose_has_a_finite_entropy():
    start = _estimate(np.zeros((3, 3)), [], [])
    moved = _estimate(np.diag([1e-6, 1e-6, 1e-6]), [0], [np.eye(2) * 0.01])
    terms = rewards.reward_terms(start, moved, position_error=0.0, head_travel=0.0, gait_effort=0.0)
    # log det(F) - log det(F + 1e-6 I) with F = 1e-6 I: -3 log 2
    assert terms["pose_logdet_gain"] == pytest.approx(-3 * math.log(2.0))
    assert terms["entropy_gain"] == pytest.approx(-1.5 * math.log(2.0))
    assert terms["new_landmarks"] == 1.0
    assert terms["position_gain"] == pytest.approx(-2e-6)


def test_reordered_and_lost_landmarks_count_only_what_both_beliefs_have():
    a, b, c = np.eye(2) * 0.01, np.eye(2) * 0.02, np.eye(2) * 0.03
    previous = _estimate(np.eye(3) * 1e-4, [4, 2, 7], [a, b, c])
    current = _estimate(np.eye(3) * 1e-4, [2, 4], [b / 2, a])
    terms = rewards.reward_terms(
        previous, current, position_error=0.0, head_travel=0.0, gait_effort=0.0
    )
    floor = rewards.LANDMARK_FLOOR**2
    expected = 0.5 * (
        math.log(np.linalg.det(b + floor * np.eye(2)))
        - math.log(np.linalg.det(b / 2 + floor * np.eye(2)))
    )
    assert terms["entropy_gain"] == pytest.approx(expected)
    assert terms["new_landmarks"] == 0.0


def test_gait_effort_is_the_normalised_command_squared():
    assert rewards.gait_effort((0.1, -0.05, 0.5), (0.2, 0.1, 1.0)) == pytest.approx(0.75)
