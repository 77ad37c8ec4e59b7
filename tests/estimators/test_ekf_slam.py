"""EKF-SLAM: the compiled O(n^2) steps against the dense textbook formulas, consistency (NEES)
over Monte Carlo runs of a correctly specified stream, association."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

import estimators
from estimators import _ekf_kernels, models
from estimators.association import (
    KNOWN,
    NEW_LANDMARK,
    REJECTED,
    UNKNOWN,
    UPDATE,
    Association,
    Observations,
    Outcomes,
)
from tests.estimators.estimator_stream import run, simulate, to_map_frame

COEFFICIENTS = models.measurement_coefficients(0.1, 0.05, 0.01, "std")


def random_state(n_landmarks: int, seed: int = 0, capacity_landmarks: int = 6):
    """A random mean and a random symmetric positive definite covariance in EKF buffers."""
    rng = np.random.default_rng(seed)
    dim = 3 + 2 * n_landmarks
    capacity = 3 + 2 * capacity_landmarks
    mu = np.zeros(capacity)
    mu[:3] = [0.2, -0.3, 0.4]
    mu[3:dim] = rng.uniform(-1.5, 1.5, dim - 3)
    A = rng.normal(size=(dim, dim)) * 0.1
    Sigma = np.zeros((capacity, capacity))
    Sigma[:dim, :dim] = A @ A.T + 0.01 * np.eye(dim)
    return mu, Sigma


def full_jacobian(mu: np.ndarray, dim: int, landmark: int) -> np.ndarray:
    H_x, H_m = models.measurement_jacobians(mu[:3], mu[3 + 2 * landmark : 5 + 2 * landmark])
    H = np.zeros((2, dim))
    H[:, :3] = H_x
    H[:, 3 + 2 * landmark : 5 + 2 * landmark] = H_m
    return H


def run_update(mu, Sigma, n, ranges, bearings, targets, mode=KNOWN, gate=9.21, new=13.8):
    outcomes = Outcomes.empty((len(ranges),))
    tally = np.zeros((mu.shape[0], 3), dtype=np.int64)
    n = _ekf_kernels.update(
        mu,
        Sigma,
        n,
        tally,
        Observations(
            np.array(ranges, float), np.array(bearings, float), np.array(targets, dtype=np.int64)
        ),
        COEFFICIENTS,
        Association(mode, gate, new, 3),
        outcomes,
    )
    return n, *outcomes


@pytest.mark.parametrize("landmark", [0, 1, 2])
def test_update_equals_dense_kalman_update(landmark):
    """One measurement: mu + K nu and the Joseph form, against the closed-form Kalman update
    of the linearised model with dense matrices (3.17-3.19); Q at the predicted range."""
    mu, Sigma = random_state(3)
    dim = 9
    z_hat = models.measurement(mu[:3], mu[3 + 2 * landmark : 5 + 2 * landmark])
    z = z_hat + np.array([0.08, -0.03])
    H = full_jacobian(mu, dim, landmark)
    Q = models.measurement_noise(z_hat[0], COEFFICIENTS)
    S0 = Sigma[:dim, :dim].copy()
    S = H @ S0 @ H.T + Q
    K = S0 @ H.T @ np.linalg.inv(S)
    nu = z - models.measurement(mu[:3], mu[3 + 2 * landmark : 5 + 2 * landmark])
    nu[1] = models.wrap_angles(nu[1])
    expected_mu = mu[:dim] + K @ nu
    A = np.eye(dim) - K @ H
    expected_Sigma = A @ S0 @ A.T + K @ Q @ K.T
    assert np.allclose(expected_Sigma, S0 - K @ S @ K.T)  # Joseph = standard form for optimal K
    # and both equal the closed-form Bayes update of the linear-Gaussian model z = H y + c + v:
    # information form Sigma'^-1 = Sigma^-1 + H^T Q^-1 H, mu' = Sigma' (Sigma^-1 mu + H^T Q^-1 z')
    information = np.linalg.inv(S0) + H.T @ np.linalg.solve(Q, H)
    linear_z = nu + H @ mu[:dim]  # the measurement of the linear model (z - c)
    posterior_mu = np.linalg.solve(
        information, np.linalg.solve(S0, mu[:dim]) + H.T @ np.linalg.solve(Q, linear_z)
    )
    assert np.allclose(np.linalg.inv(information), expected_Sigma, atol=1e-10)
    assert np.allclose(posterior_mu, expected_mu, atol=1e-10)
    n, action, nis, _ = run_update(mu, Sigma, 3, [z[0]], [z[1]], [landmark])
    assert n == 3 and action[0] == UPDATE
    assert nis[0] == pytest.approx(nu @ np.linalg.solve(S, nu))
    assert np.allclose(mu[:dim], expected_mu, atol=1e-12)
    assert np.allclose(Sigma[:dim, :dim], expected_Sigma, atol=1e-12)
    assert np.array_equal(Sigma[:dim, :dim], Sigma[:dim, :dim].T)


def test_predict_equals_dense_prediction():
    """G Sigma G^T + V M V^T on the robot block, G Sigma_xm on the cross terms (3.15, 3.16)."""
    mu, Sigma = random_state(2)
    dim = 7
    u = np.array([0.04, -0.01, 0.15])
    coefficients = models.odometry_coefficients(0.1, 0.1, 0.1, "std")
    G_r, V = models.odometry_jacobians(mu[:3], u)
    G = np.eye(dim)
    G[:3, :3] = G_r
    R = np.zeros((dim, dim))
    R[:3, :3] = V @ models.odometry_noise(u, coefficients) @ V.T
    expected_Sigma = G @ Sigma[:dim, :dim] @ G.T + R
    expected_pose = models.odometry_motion(mu[:3], u)
    _ekf_kernels.predict_odometry(mu, Sigma, dim, u, coefficients)
    assert np.allclose(mu[:3], expected_pose)
    assert np.allclose(Sigma[:dim, :dim], expected_Sigma, atol=1e-14)
    mu, Sigma = random_state(2)
    variances = models.move_forward_coefficients(0.01, 0.02, "std")
    G[:3, :3] = models.move_forward_jacobian(mu[:3], 0.03)
    expected_Sigma = G @ Sigma[:dim, :dim] @ G.T
    expected_Sigma[:3, :3] += np.diag(variances)
    _ekf_kernels.predict_move_forward(mu, Sigma, dim, 0.03, variances)
    assert np.allclose(Sigma[:dim, :dim], expected_Sigma, atol=1e-14)


def test_new_landmark_uses_inverse_model_with_full_covariance():
    mu, Sigma = random_state(2)
    dim = 7
    z = np.array([1.2, -0.4])
    J_x, J_z = models.inverse_measurement_jacobians(mu[:3], z)
    Q = models.measurement_noise(z[0], COEFFICIENTS)
    S0 = Sigma[:dim, :dim].copy()
    n, action, _, associated = run_update(mu, Sigma, 2, [z[0]], [z[1]], [2])
    assert n == 3 and action[0] == NEW_LANDMARK and associated[0] == 2
    assert mu[7:9] == pytest.approx(models.inverse_measurement(mu[:3], z))
    assert np.allclose(Sigma[7:9, :dim], J_x @ S0[:3, :dim])
    assert np.allclose(Sigma[:dim, 7:9], (J_x @ S0[:3, :dim]).T)
    assert np.allclose(Sigma[7:9, 7:9], J_x @ S0[:3, :3] @ J_x.T + J_z @ Q @ J_z.T)
    assert np.all(np.linalg.eigvalsh(Sigma[:9, :9]) > 0)


def test_unknown_association_picks_the_likely_landmark_or_starts_one():
    mu, Sigma = random_state(3)
    Sigma[:9, :9] = np.eye(9) * 1e-4
    z1 = models.measurement(mu[:3], mu[5:7])
    far = models.measurement(mu[:3], mu[5:7] + np.array([3.0, 3.0]))
    n, action, _, associated = run_update(
        mu, Sigma, 3, [z1[0], far[0]], [z1[1], far[1]], [-1, -1], mode=UNKNOWN
    )
    assert action.tolist() == [UPDATE, NEW_LANDMARK]
    assert associated.tolist() == [1, 3] and n == 4
    # known association never starts a landmark from an unidentified measurement
    mu, Sigma = random_state(3)
    Sigma[:9, :9] = np.eye(9) * 1e-4
    n, action, _, _ = run_update(mu, Sigma, 3, [far[0]], [far[1]], [-1], mode=KNOWN)
    assert action.tolist() == [REJECTED] and n == 3


def pose_nees(run_, stream) -> np.ndarray:
    truth, _ = to_map_frame(stream.poses, None, stream.poses[0])
    error = run_.poses - truth
    error[:, 2] = models.wrap_angles(error[:, 2])
    return np.einsum("ti,tij,tj->t", error[1:], np.linalg.inv(run_.pose_covs[1:]), error[1:])


@pytest.mark.parametrize("jacobians", ["current", "first_estimates", "constrained"])
def test_pose_nees_inside_chi_square_band(jacobians):
    """Average NEES over N Monte Carlo runs of a correctly specified stream lies in the 95%
    band chi2(3N)/N at (nearly) every step, and its grand mean too, whichever Jacobians."""
    runs, steps = 50, 120
    nees = []
    for seed in range(runs):
        stream = simulate(steps, seed=seed, detection_probability=0.35, steps_per_round=150)
        ekf = estimators.make(
            "ekf",
            association="known",
            range_noise=0.1,
            bearing_noise=0.035,
            min_range_noise=1e-4,
            jacobians=jacobians,
        )
        nees.append(pose_nees(run(ekf, stream), stream))
    average = np.mean(nees, axis=0)
    low, high = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    inside = np.mean((average >= low) & (average <= high))
    assert inside >= 0.85, (inside, average.min(), average.max())
    assert low <= average.mean() <= high, average.mean()


def test_ekf_is_deterministic_and_converges():
    stream = simulate(600, seed=11)
    dead = run(estimators.make("dead_reckoning"), stream)
    ekf = run(estimators.make("ekf", range_noise=0.1, bearing_noise=0.035), stream)
    again = run(estimators.make("ekf", range_noise=0.1, bearing_noise=0.035), stream)
    assert np.array_equal(ekf.poses, again.poses)
    assert ekf.robot_error < 0.25 * dead.robot_error
    assert ekf.landmark_error < 0.1
    assert sorted(ekf.final.landmark_ids.tolist()) == list(range(6))


def test_joint_mean_and_covariance_are_copies_of_the_state():
    """``mean`` (3 + 2N,) and ``covariance`` (3 + 2N, 3 + 2N): the joint state, symmetric and
    positive definite, agreeing with ``estimate()`` and detached from the filter."""
    stream = simulate(200, seed=12)
    ekf = estimators.make("ekf", range_noise=0.1, bearing_noise=0.035)
    run(ekf, stream)
    estimate = ekf.estimate()
    mean, covariance = ekf.mean, ekf.covariance
    n = len(estimate.landmark_ids)
    assert mean.shape == (3 + 2 * n,) and covariance.shape == (3 + 2 * n, 3 + 2 * n)
    assert np.array_equal(covariance, covariance.T)
    assert np.all(np.linalg.eigvalsh(covariance) > 0)
    assert np.allclose(mean[:3], estimate.pose) and np.allclose(
        covariance[:3, :3], estimate.pose_cov
    )
    mean[:] = 0.0
    covariance[:] = 0.0
    assert np.allclose(ekf.mean[:3], estimate.pose) and np.any(ekf.covariance != 0.0)


def rotation_directions(point: np.ndarray, dim: int) -> np.ndarray:
    """N (dim, 3): the map frame's translations and its rotation about ``point`` (the robot at
    point[:2], landmark i at point[3 + 2 i : 5 + 2 i]), the unobservable directions of SLAM."""
    x_rows = np.r_[0, np.arange(3, dim, 2)]
    N = np.zeros((dim, 3))
    N[x_rows, 0] = N[x_rows + 1, 1] = 1.0
    N[x_rows, 2] = -point[x_rows + 1]
    N[x_rows + 1, 2] = point[x_rows]
    N[2, 2] = 1.0
    return N


def dense_jacobian(innovation, landmark: int, dim: int) -> np.ndarray:
    """H (2, dim) of a ``StateInnovation``: [-H_m | heading, 0, H_m, 0]."""
    h11, h12, h21, h22 = innovation.measurement.H
    H = np.zeros((2, dim))
    H[:, :3] = [[-h11, -h12, innovation.heading[0]], [-h21, -h22, innovation.heading[1]]]
    H[:, 3 + 2 * landmark : 5 + 2 * landmark] = [[h11, h12], [h21, h22]]
    return H


@pytest.mark.parametrize("landmark", [0, 1])
def test_constrained_jacobian_is_the_least_change_that_keeps_the_rotation_unobservable(landmark):
    """H* = H (I - U (U^T U)^-1 U^T) on the five columns of the robot and the landmark, U their
    rows of N at the first-estimates point (Hesch et al. 2014's rule), H the current
    estimate's Jacobian; S = H* Sigma H*^T + Q; the first-estimates rule is H at the point."""
    mu, Sigma = random_state(2)
    dim = 7
    point = mu + np.random.default_rng(1).normal(scale=0.2, size=mu.shape)
    z = np.add(models.measurement(mu[:3], mu[3 + 2 * landmark : 5 + 2 * landmark]), (0.05, -0.02))
    current = _ekf_kernels._innovation(mu, Sigma, landmark, *z, COEFFICIENTS)
    constrained = _ekf_kernels._update_innovation(
        mu,
        _ekf_kernels.Jacobians(_ekf_kernels.CONSTRAINED, point),
        Sigma,
        landmark,
        *z,
        COEFFICIENTS,
    )
    columns = [0, 1, 2, 3 + 2 * landmark, 4 + 2 * landmark]
    H = dense_jacobian(current, landmark, dim)[:, columns]
    U = rotation_directions(point, dim)[columns]
    expected = H - H @ U @ np.linalg.solve(U.T @ U, U.T)
    H_star = dense_jacobian(constrained, landmark, dim)
    assert np.allclose(H_star[:, columns], expected, atol=1e-12)
    assert np.allclose(H_star @ rotation_directions(point, dim), 0.0, atol=1e-12)
    Q = np.diag([current.measurement.var_r, current.measurement.var_phi])
    S = H_star @ Sigma[:dim, :dim] @ H_star.T + Q
    assert np.allclose(constrained.S, [S[0, 0], S[0, 1], S[1, 1]], atol=1e-12)
    assert constrained.measurement.nu_r == current.measurement.nu_r
    first = _ekf_kernels._update_innovation(
        mu,
        _ekf_kernels.Jacobians(_ekf_kernels.FIRST_ESTIMATES, point),
        Sigma,
        landmark,
        *z,
        COEFFICIENTS,
    )
    _, H_m = models.measurement_jacobians(point[:3], point[3 + 2 * landmark : 5 + 2 * landmark])
    assert np.allclose(np.reshape(first.measurement.H, (2, 2)), H_m, atol=1e-12)


def test_first_estimates_prediction_is_the_motion_jacobian_between_predictions():
    """Right after a prediction (no update since) G is the motion Jacobian, checked by finite
    differences of g; in general G N_k = N_{k+1}, N at the point before and after."""
    mu, Sigma = random_state(2)
    dim = 7
    u = np.array([0.04, -0.01, 0.15])
    zero = np.zeros(8)
    point = mu.copy()
    step = 1e-6
    G_fd = np.column_stack(
        [
            (
                models.odometry_motion(mu[:3] + step * e, u)
                - models.odometry_motion(mu[:3] - step * e, u)
            )
            / (2 * step)
            for e in np.eye(3)
        ]
    )
    G = np.eye(dim)
    G[:3, :3] = G_fd
    before = Sigma[:dim, :dim].copy()
    _ekf_kernels.predict_odometry_first_estimates(mu, point, Sigma, dim, u, zero)
    assert np.allclose(Sigma[:dim, :dim], G @ before @ G.T, atol=1e-9)
    assert np.array_equal(point[:2], mu[:2])
    mu[:3] += [0.05, -0.03, 0.02]  # an update moves the estimate, not the point
    N_before = rotation_directions(point, dim)
    Sigma[:dim, :dim] = N_before @ N_before.T
    _ekf_kernels.predict_odometry_first_estimates(mu, point, Sigma, dim, u, zero)
    N_after = rotation_directions(point, dim)
    assert np.allclose(Sigma[:dim, :dim], N_after @ N_after.T, atol=1e-12)


@pytest.mark.parametrize("mode", ["current", "first_estimates", "constrained"])
def test_the_map_rotation_gains_no_information(mode):
    """Noise-free predictions and updates of a landmark map: the information N^T Sigma^-1 N
    along the unobservable directions N (at the Jacobians' point) stays what it was under the
    first-estimates and the constrained Jacobians; the standard EKF's grows (the
    inconsistency of EKF-SLAM, Huang et al. 2008)."""
    code = _ekf_kernels.JACOBIAN_MODES[mode]
    rng = np.random.default_rng(3)
    mu, Sigma = random_state(3, seed=3)
    dim = 9
    Sigma[:dim, :dim] = np.eye(dim) * 0.04
    truth = mu[:dim] + rng.normal(scale=0.1, size=dim)
    point = mu if code == _ekf_kernels.CURRENT else mu.copy()
    tally = np.zeros((mu.shape[0], 3), dtype=np.int64)

    def information():
        N = rotation_directions(point, dim)
        return N.T @ np.linalg.solve(Sigma[:dim, :dim], N)

    start = information()
    predict = (
        _ekf_kernels.predict_odometry
        if code == _ekf_kernels.CURRENT
        else lambda *a: _ekf_kernels.predict_odometry_first_estimates(a[0], point, *a[1:])
    )
    u = np.array([0.1, 0.0, 0.2])
    for _ in range(20):
        predict(mu, Sigma, dim, u, np.zeros(8))
        truth[:3] = models.odometry_motion(truth[:3], u)
        z = np.array(
            [models.measurement(truth[:3], truth[3 + 2 * i : 5 + 2 * i]) for i in range(3)]
        )
        _ekf_kernels.update(
            mu,
            Sigma,
            3,
            tally,
            Observations(z[:, 0] + 0.01, z[:, 1], np.arange(3)),
            COEFFICIENTS,
            Association(KNOWN, 9.21, 13.8, 3),
            Outcomes.empty((3,)),
            code,
            point,
        )
    end = information()
    if code == _ekf_kernels.CURRENT:
        assert end[2, 2] > 1.1 * start[2, 2]  # spurious information about the rotation
    else:
        assert np.allclose(end, start, rtol=1e-6, atol=1e-9)
