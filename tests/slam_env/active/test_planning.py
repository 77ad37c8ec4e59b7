"""The planners' predictions: the vectorised information form against sequential EKF updates,
visibility against the camera's own test, and the greedy controller's expected gain against
the EKF's actual gain on a one-pole case."""

from __future__ import annotations

import math

import numpy as np
import pytest

import estimators
from estimators import models
from slam_env.active import planning
from slam_env.active.config import MeasurementModel
from slam_env.active.controllers import Planner
from slam_env.active.env import AiboActiveEnv

ONE_POLE = {
    "field.poles": [{"id": 2, "position": [0.0, -1.0], "colors": ["green", "magenta"]}],
    "sensor.detection_probability": 1.0,
}


def _random_belief(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    mean = np.concatenate(([0.1, -0.2, 0.3], rng.uniform(-1.5, 1.5, 2 * n)))
    root = rng.normal(size=(3 + 2 * n, 3 + 2 * n)) * 0.05
    return mean, root @ root.T + 1e-6 * np.eye(3 + 2 * n)


def test_posterior_is_the_sequential_ekf_update_of_every_expected_measurement():
    rng = np.random.default_rng(5)
    mean, Sigma = _random_belief(rng, 4)
    model = MeasurementModel.of({"range_noise": 0.1, "bearing_noise": 0.05})
    information, ranges, _ = planning.information_matrices(mean, model)
    weights = np.array([[0, 2, 1, 0], [3, 0, 0, 1], [0, 0, 0, 0]], dtype=float)
    after, mutual_information = planning.posterior_covariances(Sigma, information, weights)
    for candidate in range(weights.shape[0]):
        expected = Sigma.copy()
        for landmark in range(4):
            H_x, H_m = models.measurement_jacobians(mean[:3], mean[3 + 2 * landmark :][:2])
            H = np.zeros((2, Sigma.shape[0]))
            H[:, :3], H[:, 3 + 2 * landmark : 5 + 2 * landmark] = H_x, H_m
            Q = models.measurement_noise(ranges[landmark], model.coefficients)
            for _ in range(int(weights[candidate, landmark])):
                S = H @ expected @ H.T + Q
                K = expected @ H.T @ np.linalg.inv(S)
                I_KH = np.eye(Sigma.shape[0]) - K @ H
                expected = I_KH @ expected @ I_KH.T + K @ Q @ K.T
        np.testing.assert_allclose(after[candidate], expected, rtol=1e-9, atol=1e-15)
        entropy_drop = 0.5 * (np.linalg.slogdet(Sigma)[1] - np.linalg.slogdet(expected)[1])
        assert mutual_information[candidate] == pytest.approx(entropy_drop, rel=1e-9, abs=1e-12)


def test_frames_in_view_is_the_field_of_view_and_range_test():
    rng = np.random.default_rng(1)
    poses = np.column_stack((rng.uniform(-1, 1, (7, 2)), rng.uniform(-math.pi, math.pi, 7)))
    landmarks = rng.uniform(-2, 2, (5, 2))
    pans = rng.uniform(-1.5, 1.5, (3, 7))
    visible = planning.frames_in_view(poses, pans, landmarks, 0.5, 2.0)
    for c in range(3):
        for f in range(7):
            for i in range(5):
                dx, dy = landmarks[i] - poses[f, :2]
                off = math.remainder(math.atan2(dy, dx) - poses[f, 2] - pans[c, f], 2 * math.pi)
                assert visible[c, f, i] == (abs(off) <= 0.5 and math.hypot(dx, dy) <= 2.0)


def _one_pole_env() -> AiboActiveEnv:
    """thesis_synthetic with one pole 0.25 m to the robot's right, always detected, one camera
    frame per step; the head on the pole while the robot walks, then stands still."""
    env = AiboActiveEnv("thesis_synthetic", overrides=ONE_POLE, control="both")
    env.reset(seed=4)
    look = -1.0  # -89.6 deg: the pole is 0.4 deg off the camera axis
    for _ in range(20):  # 2 mm a step: the pole stays in view
        env.step(np.array([0.1, 0.0, 0.0, look], dtype=np.float32))
    for _ in range(2):  # the gait's one-substep lag: the second still step moves nothing
        env.step(np.array([0.0, 0.0, 0.0, look], dtype=np.float32))
    assert np.array_equal(env.last_odometry, np.zeros(3))
    assert env.estimate.landmark_ids.tolist() == [2]
    return env


@pytest.mark.parametrize(
    "criterion, term",
    [
        ("position", "position_gain"),
        ("map", "map_gain"),
        ("pose_logdet", "pose_logdet_gain"),
        ("entropy", "entropy_gain"),
    ],
)
def test_greedy_expected_gain_is_the_ekfs_actual_gain_on_one_pole(criterion, term):
    env = _one_pole_env()
    planner = Planner(criterion, explore_s=0)
    planner.reset(env, seed=0)
    targets, gains = planner.expected_gains()
    assert targets[0] == pytest.approx(-env.pan_limit)
    assert gains[0] > 0
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32))
    assert env.estimator.diagnostics().nis.size == 1  # one detection, used for an update
    assert np.isfinite(env.estimator.diagnostics().nis[0])
    assert gains[0] == pytest.approx(info["reward_terms"][term], rel=1e-8)


def test_the_block_diagonal_belief_of_an_estimator_without_a_joint_covariance():
    estimator = estimators.make("fastslam2", n_particles=20)
    estimator.reset(seed=0)
    estimate = estimators.step(
        estimator,
        None,
        estimators.Measurements(np.array([1.0, 2.0]), np.array([0.1, -0.5]), np.array([3, 4])),
    )
    belief = planning.Belief.of(estimator, estimate)
    assert belief.mean.shape == (7,)
    np.testing.assert_array_equal(belief.covariance[:3, :3], estimate.pose_cov)
    np.testing.assert_array_equal(belief.covariance[5:7, 5:7], estimate.landmark_covs[1])
    assert np.all(belief.covariance[3:5, 5:7] == 0)
    np.testing.assert_array_equal(belief.landmarks, estimate.landmarks)
