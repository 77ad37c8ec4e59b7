"""The run record's smoothed part: a smoothed estimate becomes a history evaluation scores like
any other, with its map at every step."""

import numpy as np
import pytest

from estimators import SmoothedEstimate
from slam_env.errors import EvaluationError
from slam_env.evaluation import (
    SMOOTHED_METRICS,
    GroundTruth,
    History,
    evaluate,
    smoothed_summary,
)


def history(steps: int, smoothed: SmoothedEstimate | None) -> History:
    return History(
        poses=np.zeros((steps, 3)),
        pose_covs=np.zeros((steps, 3, 3)),
        landmark_ids=np.empty(0, dtype=np.int64),
        landmarks=np.empty((steps, 0, 2)),
        landmark_covs=np.empty((steps, 0, 2, 2)),
        runtime=np.full(steps, 0.5),
        smoothed=smoothed,
        smoothed_seconds=2.0 if smoothed else 0.0,
    )


def smoothed(steps: int, covariances: bool = True) -> SmoothedEstimate:
    poses = np.column_stack((np.linspace(0, 1, steps), np.zeros(steps), np.zeros(steps)))
    return SmoothedEstimate(
        poses=poses,
        pose_covs=np.broadcast_to(0.01 * np.eye(3), (steps, 3, 3)) if covariances else None,
        landmark_ids=np.array([3, 1]),
        landmarks=np.array([[3.0, 0.0], [1.0, 0.0]]),
        landmark_covs=np.array([np.eye(2), 2 * np.eye(2)]),
    )


def test_the_smoothed_trajectory_is_a_history_with_its_map_at_every_step():
    record = history(4, smoothed(4))
    as_history = record.smoothed_history()
    assert np.array_equal(as_history.poses, record.smoothed.poses)
    assert as_history.landmark_ids.tolist() == [1, 3]  # sorted, as histories are
    assert as_history.landmarks.shape == (4, 2, 2)
    assert np.array_equal(as_history.landmarks[2], [[1.0, 0.0], [3.0, 0.0]])
    assert np.array_equal(as_history.landmark_covs[0, 0], 2 * np.eye(2))  # landmark 1's
    assert record.total_seconds == 4 * 0.5 + 2.0
    assert history(4, None).smoothed_history() is None


def test_missing_pose_covariances_become_nan_and_a_wrong_length_is_refused():
    assert np.isnan(history(3, smoothed(3, covariances=False)).smoothed_history().pose_covs).all()
    with pytest.raises(EvaluationError, match=r"expected poses of shape \(5, 3\)"):
        history(5, smoothed(3)).smoothed_history()


def test_smoothed_numbers_are_the_summary_of_the_smoothed_trajectory():
    record = history(4, smoothed(4))
    truth = GroundTruth(np.zeros((4, 3)), np.array([1, 3]), np.array([[1.0, 0.1], [3.0, 0.0]]))
    evaluation = evaluate(record.smoothed_history(), truth)
    numbers = smoothed_summary(evaluation)
    assert set(numbers) == {f"smoothed_{key}" for key in SMOOTHED_METRICS}
    assert numbers["smoothed_robot_error_mean"] == pytest.approx(np.mean([0, 1 / 3, 2 / 3, 1]))
    assert numbers["smoothed_landmark_error_mean"] == pytest.approx(0.05)
