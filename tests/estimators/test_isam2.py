"""``isam2``: its causal estimate at each incremental solve equals the smoother on the data up
to that step, the truth on noise-free data; between solves it composes the odometry; the gate
keeps misidentified detections out and restarts a landmark started from one."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import estimators
from estimators.isam2 import _Landmark
from slam_env.dataset import import_mrclam
from slam_env.experiments.loop import collect
from slam_env.experiments.parameters import EstimatorSpec, data_defaults
from tests.estimators.estimator_stream import simulate
from tests.estimators.graph_streams import (
    MATCHED,
    MOTION,
    drive,
    short_stream,
    to_map,
    with_first_sighting_swapped,
)
from tests.slam_env.dataset.dataset_helpers import SHARED_MRCLAM

gtsam = pytest.importorskip("gtsam")

EVERY = 10


def test_the_causal_estimate_at_each_solve_is_the_smoother_on_the_data_so_far():
    stream = short_stream(240)
    isam2 = estimators.make("isam2", association="known", update_every=EVERY, **MATCHED)
    causal = drive(isam2, stream)
    for k in (EVERY - 1, 119, 239):  # after the solves of update EVERY, 120, 240
        batch = estimators.make("smoother", association="known", **MATCHED)
        drive(batch, stream, k + 1)
        best = batch.smoothed()
        estimate = causal[k]
        assert np.linalg.norm(estimate.pose[:2] - best.poses[-1, :2]) < 1e-3, k
        assert abs(estimators.models.wrap_angles(estimate.pose[2] - best.poses[-1, 2])) < 1e-3
        assert np.array_equal(estimate.landmark_ids, best.landmark_ids)
        assert np.max(np.linalg.norm(estimate.landmarks - best.landmarks, axis=1)) < 1e-3, k


def test_smoothed_is_the_whole_trajectory_near_the_batch_optimum():
    stream = short_stream(200)
    isam2 = estimators.make("isam2", association="known", **MATCHED)
    drive(isam2, stream)
    result = isam2.smoothed()
    batch = estimators.make("smoother", association="known", **MATCHED)
    drive(batch, stream)
    best = batch.smoothed()
    assert result.poses.shape == (201, 3) and result.pose_covs is None
    assert np.max(np.linalg.norm(result.poses[:, :2] - best.poses[:, :2], axis=1)) < 1e-3
    for cov in result.landmark_covs:
        assert np.array_equal(cov, cov.T) and np.linalg.eigvalsh(cov).min() > 0


def test_noise_free_data_gives_the_truth():
    stream = simulate(
        120,
        seed=3,
        motion_noise=0.0,
        turn_noise=0.0,
        drift_noise=0.0,
        range_noise=0.0,
        bearing_noise=0.0,
    )
    isam2 = estimators.make("isam2", association="gated", update_every=EVERY, **MATCHED)
    causal = drive(isam2, stream)
    truth, poles = to_map(stream)
    for k in range(EVERY - 1, 120, EVERY):
        np.testing.assert_allclose(causal[k].pose, truth[k], atol=1e-8)
    np.testing.assert_allclose(isam2.smoothed().poses, truth, atol=1e-8)
    final = causal[-1]
    np.testing.assert_allclose(final.landmarks, poles[final.landmark_ids], atol=1e-8)


def test_between_solves_the_estimate_composes_the_odometry():
    stream = short_stream(30)
    isam2 = estimators.make("isam2", association="known", update_every=EVERY, **MATCHED)
    causal = drive(isam2, stream, 2 * EVERY + 3)
    solved = causal[2 * EVERY - 1]
    composed = solved.pose
    for t in range(2 * EVERY, 2 * EVERY + 3):
        composed = estimators.models.odometry_motion(composed, stream.odometry[t])
    np.testing.assert_allclose(causal[-1].pose, composed, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(causal[-1].pose_cov - solved.pose_cov) > -1e-15)


def test_a_solve_per_step_is_the_smoother_at_every_step():
    stream = short_stream(60)
    causal = drive(estimators.make("isam2", association="known", update_every=1, **MATCHED), stream)
    for k in (5, 27, 59):
        batch = estimators.make("smoother", association="known", **MATCHED)
        drive(batch, stream, k + 1)
        assert np.linalg.norm(causal[k].pose[:2] - batch.smoothed().poses[-1, :2]) < 1e-3


def test_the_gate_is_the_innovation_test_of_the_filters():
    """d^2 = nu^T S^-1 nu with S = H_x Sigma_x H_x^T + H_m Sigma_m H_m^T + Q (4.7, 4.8)."""
    isam2 = estimators.make("isam2", association="gated", range_noise=0.15, bearing_noise=0.05)
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((3, 3)), rng.standard_normal((2, 2))
    pose, pose_cov = np.array([0.1, 0.2, 0.3]), 0.01 * A @ A.T
    landmark = _Landmark(0, np.array([1.2, -0.4]), 0.01 * B @ B.T)
    isam2._belief.set(pose, pose_cov)
    ranges, bearings = np.array([1.0, 1.3]), np.array([-0.9, 3.0])
    H_x, H_m = estimators.models.measurement_jacobians(pose, landmark.mean)
    z_hat = estimators.models.measurement(pose, landmark.mean)
    Q = np.diag([(0.15 * z_hat[0]) ** 2 + 0.01**2, 0.05**2])
    S = H_x @ pose_cov @ H_x.T + H_m @ landmark.cov @ H_m.T + Q
    nu = np.column_stack((ranges - z_hat[0], estimators.models.wrap_angles(bearings - z_hat[1])))
    expected = np.einsum("ki,ij,kj->k", nu, np.linalg.inv(S), nu)
    np.testing.assert_allclose(isam2._squared_distances(landmark, ranges, bearings), expected)


def test_gated_association_rejects_misidentified_detections():
    noisy = simulate(250, seed=31, misidentification_rate=0.15)
    clean = simulate(250, seed=31)
    _truth, poles = to_map(clean)

    def landmark_error(stream, association):
        isam2 = estimators.make("isam2", association=association, **MATCHED)
        final = drive(isam2, stream)[-1]
        return np.mean(np.linalg.norm(final.landmarks - poles[final.landmark_ids], axis=1))

    assert landmark_error(noisy, "gated") < 2.0 * landmark_error(clean, "gated") + 0.01
    assert landmark_error(noisy, "known") > 3.0 * landmark_error(noisy, "gated")
    isam2 = estimators.make("isam2", association="gated", **MATCHED)
    isam2.reset()
    rejected = 0
    for t, measurements in enumerate(noisy.measurements):
        if t:
            isam2.predict(noisy.odometry[t])
        isam2.update(measurements)
        rejected += int(isam2.diagnostics().rejected.sum())
    swapped = sum(
        int(np.sum(m.signatures != truth))
        for m, truth in zip(noisy.measurements, noisy.true_signatures, strict=True)
    )
    assert rejected >= 0.7 * swapped


def test_a_landmark_started_from_the_mirror_twin_is_restarted():
    stream = with_first_sighting_swapped(simulate(300, seed=7))
    isam2 = estimators.make("isam2", association="gated", replace_after=3, **MATCHED)
    final = drive(isam2, stream)[-1]
    _truth, poles = to_map(stream)
    errors = np.linalg.norm(final.landmarks - poles[final.landmark_ids], axis=1)
    assert errors.max() < 0.1, errors
    np.testing.assert_allclose(isam2.smoothed().landmarks, final.landmarks, atol=0.02)


def test_parameters_are_validated():
    with pytest.raises(
        estimators.ParameterError, match=r"association: expected 'known' or 'gated'"
    ):
        estimators.make("isam2", association="unknown")
    with pytest.raises(estimators.ParameterError, match=r"update_every: expected an integer >= 1"):
        estimators.make("isam2", update_every=0)
    assert estimators.parameters("isam2")["update_every"] == 20
    assert "update_every" not in estimators.parameters("smoother")
    assert set(MOTION) < set(estimators.parameters("isam2"))


@pytest.mark.skipif(not SHARED_MRCLAM.is_dir(), reason=f"{SHARED_MRCLAM} is not present")
def test_robot4_of_mrclam6_standing_still_is_solved():
    # its odometry factors at the sigma floor while it stands: Cholesky found them
    # indeterminate at step 1,499, QR solves them
    robot4 = import_mrclam(SHARED_MRCLAM, 4)
    noise = data_defaults(robot4.estimator_defaults, EstimatorSpec("isam2"))
    isam2 = estimators.make("isam2", **noise)
    history = collect(isam2, itertools.islice(robot4.steps(), 1600), seed=0)
    assert np.isfinite(history.poses).all()
