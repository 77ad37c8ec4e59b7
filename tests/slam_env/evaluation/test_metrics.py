"""Errors against ground truth: frames, alignment options, landmark matching, NIS."""

from types import SimpleNamespace

import numpy as np
import pytest

from estimators.base import UpdateDiagnostics
from slam_env.errors import EvaluationError
from slam_env.evaluation import (
    GroundTruth,
    evaluate,
)
from slam_env.se2 import apply_to_poses, apply_to_positions, inverse_of_pose, wrap_angles

STEPS = 200
POLE_IDS = np.arange(6)
POLES = np.array([[-1.5, -1.0], [0.0, -1.0], [1.5, -1.0], [-1.5, 1.0], [0.0, 1.0], [1.5, 1.0]])
FIRST_SIGHT = np.array([0, 5, 20, 50, 80, 120])


def true_poses(rng: np.random.Generator) -> np.ndarray:
    """(STEPS, 3) a smooth walk on the field, starting away from the origin."""
    theta = 0.3 + np.cumsum(rng.normal(0.0, 0.05, STEPS))
    xy = np.array([-0.7, 0.2]) + np.cumsum(0.01 * np.c_[np.cos(theta), np.sin(theta)], axis=0)
    return np.c_[xy, wrap_angles(theta)]


def oracle_history(truth: GroundTruth, labels=POLE_IDS, offset=(0.0, 0.0, 0.0)) -> SimpleNamespace:
    """What an estimator that knows the truth reports, in its map frame, shifted by ``offset``
    (dx, dy, dtheta); landmark ``labels[j]`` is pole j, first seen at ``FIRST_SIGHT[j]``."""
    to_map = inverse_of_pose(truth.poses[0])
    poses = apply_to_poses(to_map, truth.poses) + offset
    poses[:, 2] = wrap_angles(poses[:, 2])
    landmarks = np.full((STEPS, len(labels), 2), np.nan)
    for j, first in enumerate(FIRST_SIGHT):
        landmarks[first:, j] = apply_to_positions(to_map, truth.landmark_positions[j]) + offset[:2]
    order = np.argsort(labels)
    return SimpleNamespace(
        poses=poses,
        pose_covs=np.broadcast_to(np.eye(3) * 0.01, (STEPS, 3, 3)),
        landmark_ids=np.asarray(labels)[order],
        landmarks=landmarks[:, order],
        diagnostics=None,
    )


@pytest.fixture
def truth() -> GroundTruth:
    return GroundTruth(true_poses(np.random.default_rng(3)), POLE_IDS, POLES)


def test_an_estimator_that_returns_the_truth_has_zero_error(truth):
    evaluation = evaluate(oracle_history(truth), truth)
    np.testing.assert_allclose(evaluation.position_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(evaluation.heading_error, 0.0, atol=1e-12)
    for j, first in enumerate(FIRST_SIGHT):
        assert np.isnan(evaluation.landmark_error[:first, j]).all()
        np.testing.assert_allclose(evaluation.landmark_error[first:, j], 0.0, atol=1e-12)
    assert evaluation.missing[0] == 5 and evaluation.missing[-1] == 0
    assert evaluation.spurious.max() == 0
    summary = evaluation.summary()
    assert summary["robot_error_mean"] == pytest.approx(0.0, abs=1e-12)
    assert summary["landmark_error_mean"] == pytest.approx(0.0, abs=1e-12)
    assert summary["landmarks_matched"] == 6 and summary["evaluated_steps"] == STEPS
    assert evaluation.alignment == "none" and not evaluation.aligned_automatically


def test_a_known_offset_gives_exactly_that_error(truth):
    evaluation = evaluate(oracle_history(truth, offset=(0.3, -0.4, 0.1)), truth)
    np.testing.assert_allclose(evaluation.position_error, 0.5)
    np.testing.assert_allclose(evaluation.heading_error, 0.1)
    np.testing.assert_allclose(evaluation.landmark_error[-1], 0.5)
    summary = evaluation.summary()
    assert summary["robot_error_mean"] == pytest.approx(0.5)
    assert summary["robot_error_rmse"] == pytest.approx(0.5)
    assert summary["landmark_error_mean"] == pytest.approx(0.5)
    assert summary["heading_error_final"] == pytest.approx(0.1)


def test_heading_error_is_wrapped(truth):
    history = oracle_history(truth, offset=(0.0, 0.0, 2 * np.pi - 0.05))
    np.testing.assert_allclose(evaluate(history, truth).heading_error, -0.05, atol=1e-9)


def test_trajectory_alignment_removes_a_global_offset_and_is_never_the_default(truth):
    history = oracle_history(truth)
    frame_shift = np.array([0.4, 0.2, 0.3])
    history.poses = apply_to_poses(frame_shift, history.poses)
    history.landmarks = apply_to_positions(frame_shift, history.landmarks)
    assert evaluate(history, truth).summary()["robot_error_mean"] > 0.2
    aligned = evaluate(history, truth, alignment="trajectory")
    np.testing.assert_allclose(aligned.position_error, 0.0, atol=1e-9)
    np.testing.assert_allclose(aligned.landmark_error[-1], 0.0, atol=1e-9)
    by_map = evaluate(history, truth, alignment="landmarks")
    np.testing.assert_allclose(by_map.position_error, 0.0, atol=1e-9)


def test_sparse_truth_counts_only_marked_steps_and_flags_the_automatic_alignment(truth):
    history = oracle_history(truth, offset=(0.1, 0.0, 0.0))
    marked = np.zeros(STEPS, dtype=bool)
    marked[[30, 90, 150, 199]] = True
    sparse = GroundTruth(np.where(marked[:, None], truth.poses, np.nan), POLE_IDS, POLES)
    sparse.poses[marked, 2] = np.nan  # a marked point fixes the position, not the heading
    evaluation = evaluate(history, sparse)
    assert evaluation.aligned_automatically and evaluation.alignment == "trajectory"
    np.testing.assert_array_equal(evaluation.evaluated_steps, marked)
    assert evaluation.summary()["evaluated_steps"] == 4
    assert np.isnan(evaluation.heading_error).all() and np.isnan(evaluation.nees).all()
    # the aligned truth absorbs the constant offset: positions and landmarks agree
    np.testing.assert_allclose(evaluation.position_error[marked], 0.0, atol=1e-9)


def test_unknown_association_is_matched_by_distance_with_spurious_and_missing_counts(truth):
    labels = np.array([7, 3, 11, 0, 5, 9])
    history = oracle_history(truth, labels=labels)
    spurious = np.full((STEPS, 1, 2), 40.0)
    spurious[:100] = np.nan
    history.landmark_ids = np.r_[history.landmark_ids, 99]
    history.landmarks = np.concatenate([history.landmarks, spurious], axis=1)
    evaluation = evaluate(history, truth, matching="assignment", gate=0.5)
    np.testing.assert_allclose(evaluation.landmark_error[-1], 0.0, atol=1e-12)
    np.testing.assert_array_equal(evaluation.matched_labels[-1], labels)
    assert evaluation.spurious[50] == 0 and evaluation.spurious[-1] == 1
    assert evaluation.missing[60] == 2 and evaluation.missing[-1] == 0
    # identity matching of the same labels finds only the labels that happen to be pole ids
    identity = evaluate(history, truth, matching="identity")
    assert identity.summary()["landmarks_matched"] == 3


def test_bad_input_is_rejected_with_a_clear_error(truth):
    history = oracle_history(truth)
    with pytest.raises(EvaluationError, match="alignment"):
        evaluate(history, truth, alignment="umeyama")
    with pytest.raises(EvaluationError, match="differ in length"):
        evaluate(history, GroundTruth(truth.poses[:-1], POLE_IDS, POLES))
    with pytest.raises(EvaluationError, match="poses"):
        GroundTruth(truth.poses[:, :2], POLE_IDS, POLES)


def test_nis_comes_from_the_estimators_diagnostics(truth):
    history = oracle_history(truth)
    history.diagnostics = [UpdateDiagnostics.empty(0)] * (STEPS - 1) + [
        UpdateDiagnostics(np.array([1.0, np.nan, 3.0]), np.zeros(3, bool), np.zeros(3, bool))
    ]
    evaluation = evaluate(history, truth)
    np.testing.assert_array_equal(evaluation.nis[np.isfinite(evaluation.nis)], [1.0, 3.0])
    assert evaluation.summary()["nis_mean"] == pytest.approx(2.0)
