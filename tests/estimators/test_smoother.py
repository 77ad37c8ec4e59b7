"""``smoother``: the batch MAP equals an independent least-squares solution of the same problem,
returns the truth on noise-free data, gates misidentified detections at the solution, and
keeps ``estimate()`` cheap (no solve before ``smoothed()``)."""

from __future__ import annotations

import numpy as np
import pytest

import estimators
from estimators import factor_graph, smoother
from tests.estimators.estimator_stream import simulate
from tests.estimators.graph_streams import (
    MATCHED,
    MOTION,
    drive,
    least_squares_solution,
    problem,
    short_stream,
    to_map,
    with_first_sighting_swapped,
)

gtsam = pytest.importorskip("gtsam")


def test_equals_an_independent_least_squares_solution():
    stream = short_stream(80)
    estimator = estimators.make("smoother", association="known", **MATCHED)
    drive(estimator, stream)
    result = estimator.smoothed()
    steps = len(stream.measurements)
    assert result.poses.shape == (steps, 3) and result.pose_covs.shape == (steps, 3, 3)
    # the reference starts from dead reckoning and the first sightings, as nothing else
    dead = drive(estimators.make("dead_reckoning", **MOTION), stream)
    start_poses = np.array([estimate.pose for estimate in dead])
    reference = problem(stream, MATCHED, factor_graph.MOTION_SIGMA_FLOOR)
    assert np.array_equal(np.sort(result.landmark_ids), reference.ids)
    estimator.reset()
    first = drive(estimator, stream)[-1]  # landmarks where their first sighting put them
    order = np.argsort(first.landmark_ids)
    reference_poses, reference_landmarks = least_squares_solution(
        reference, MATCHED, start_poses, first.landmarks[order]
    )
    np.testing.assert_allclose(result.poses[:, :2], reference_poses[:, :2], atol=1e-6)
    np.testing.assert_allclose(
        estimators.models.wrap_angles(result.poses[:, 2] - reference_poses[:, 2]), 0, atol=1e-6
    )
    np.testing.assert_allclose(
        result.landmarks[np.argsort(result.landmark_ids)], reference_landmarks, atol=1e-6
    )


def test_the_reference_residual_is_gtsams_pose2_logmap():
    from tests.estimators.graph_streams import _logmap

    poses = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, -3.0], [0.01, 0.0, 1e-12]])
    expected = [gtsam.Pose2.Logmap(gtsam.Pose2(*pose)) for pose in poses]
    np.testing.assert_allclose(_logmap(poses), expected, atol=1e-12)


def test_noise_free_data_gives_the_truth():
    stream = simulate(
        200,
        seed=3,
        motion_noise=0.0,
        turn_noise=0.0,
        drift_noise=0.0,
        range_noise=0.0,
        bearing_noise=0.0,
    )
    estimator = estimators.make("smoother", association="gated", **MATCHED)
    drive(estimator, stream)
    result = estimator.smoothed()
    truth, poles = to_map(stream)
    np.testing.assert_allclose(result.poses, truth, atol=1e-8)
    np.testing.assert_allclose(result.landmarks, poles[result.landmark_ids], atol=1e-8)


def test_estimate_composes_the_last_solve_with_the_odometry_since():
    stream = short_stream(80)
    estimator = estimators.make("smoother", association="known", **MATCHED)
    before = drive(estimator, stream, 60)
    dead = drive(estimators.make("dead_reckoning", **MOTION), stream, 60)
    # no solve yet: the pose is dead reckoning
    np.testing.assert_allclose(before[-1].pose, dead[-1].pose, atol=1e-12)
    solved = estimator.smoothed()
    np.testing.assert_allclose(estimator.estimate().pose, solved.poses[-1], atol=1e-12)
    estimator.predict(stream.odometry[60])
    composed = estimators.models.odometry_motion(solved.poses[-1], stream.odometry[60])
    np.testing.assert_allclose(estimator.estimate().pose, composed, atol=1e-12)
    # the map of the solve, and its marginals, until the next one
    np.testing.assert_allclose(estimator.estimate().landmarks, solved.landmarks, atol=1e-12)
    assert estimator.smoothed().poses.shape == (61, 3)


def test_smoothed_is_solved_once_until_new_data(monkeypatch):
    stream = short_stream(40)
    estimator = estimators.make("smoother", association="known", **MATCHED)
    drive(estimator, stream)
    first = estimator.smoothed()
    monkeypatch.setattr(estimator, "_solve", lambda: pytest.fail("solved again"))
    assert estimator.smoothed() is first


def test_marginal_covariances_are_symmetric_positive_definite():
    estimator = estimators.make("smoother", association="known", **MATCHED)
    drive(estimator, short_stream(60))
    result = estimator.smoothed()
    assert np.array_equal(result.pose_covs[0], np.zeros((3, 3)))  # x_0 is fixed
    for cov in [*result.pose_covs[1:], *result.landmark_covs]:
        assert np.array_equal(cov, cov.T)
        assert np.linalg.eigvalsh(cov).min() > 0


def test_gated_association_drops_misidentified_detections_at_the_solution():
    clean = simulate(250, seed=31)
    noisy = simulate(250, seed=31, misidentification_rate=0.15)
    params = {**MATCHED}
    _truth, poles = to_map(clean)

    def landmark_error(stream, association):
        estimator = estimators.make("smoother", association=association, **params)
        drive(estimator, stream)
        result = estimator.smoothed()
        return np.mean(np.linalg.norm(result.landmarks - poles[result.landmark_ids], axis=1))

    assert landmark_error(noisy, "gated") < 2.0 * landmark_error(clean, "gated") + 0.01
    assert landmark_error(noisy, "known") > 3.0 * landmark_error(noisy, "gated")


def test_a_first_sighting_of_the_mirror_twin_does_not_misplace_the_landmark():
    """The very first detection reports the mirror twin of the pole seen: the median start and
    the gate at the solution put the landmark where its true detections say."""
    stream = with_first_sighting_swapped(simulate(300, seed=7))
    estimator = estimators.make("smoother", association="gated", **MATCHED)
    drive(estimator, stream)
    result = estimator.smoothed()
    _truth, poles = to_map(stream)
    errors = np.linalg.norm(result.landmarks - poles[result.landmark_ids], axis=1)
    assert errors.max() < 0.1, errors


def test_unknown_association_is_refused():
    with pytest.raises(
        estimators.ParameterError, match=r"association: expected 'known' or 'gated'"
    ):
        estimators.make("smoother", association="unknown")


def test_the_looser_first_problem_floors_the_odometry():
    estimator = estimators.make("smoother", **MATCHED)
    drive(estimator, short_stream(20))
    estimator._extend_graph()
    graph = estimator._loose_graph()
    sigmas = [graph.at(i).noiseModel().sigmas() for i in range(1, 21)]
    assert min(s.min() for s in sigmas) >= smoother.LOOSE_MOTION_FLOOR
