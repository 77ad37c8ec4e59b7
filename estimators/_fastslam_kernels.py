"""Compiled FastSLAM steps (thesis 3.2, 3.3; Montemerlo et al. 2002, 2003): one loop over the
particles per step, scalar arithmetic on each particle's small matrices (no temporaries).
Random draws come in as standard normals (M, 3) from the filter's own
``numpy.random.Generator`` (numpy fills a buffer faster than passing the generator into a
compiled function costs at small M).

The particle set is held in arrays:

* ``poses`` (M, 3): x^[k] = (x, y, theta);
* ``mu`` (M, C, 2) and ``Sigma`` (M, C, 2, 2): the landmark EKFs mu_i^[k], Sigma_i^[k] of each
  particle, of which the first ``n_landmarks[k]`` of the capacity C are in use;
* ``tally`` (M, C, 3) int64: per landmark, measurements accepted, rejected by the gate, and
  rejected since the last acceptance (``gated`` association's replacement rule);
* ``log_w`` (M,): log importance weights, normalised so that sum(exp) = 1.

A symmetric 3x3 pose covariance travels as the 6-tuple (s00, s01, s02, s11, s12, s22), the
landmark Jacobian H_m (4.7, corrected) as (h11, h12, h21, h22); the pose Jacobian (4.8,
corrected) is then H_x = [[-h11, -h12, 0], [-h21, -h22, -1]].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from estimators.association import (
    GATED,
    NEW_LANDMARK,
    REJECTED,
    REPLACED,
    UNKNOWN,
    UPDATE,
    gaussian_log_likelihood,
)
from estimators.models import (
    inverse_range_bearing_kernel,
    landmark_jacobian_kernel,
    measurement_variances_kernel,
    move_forward_kernel,
    odometry_motion_kernel,
    odometry_variances_kernel,
    range_bearing_kernel,
    wrap_angle_kernel,
)

ODOMETRY, MOVE_FORWARD = 0, 1
MOTION_CODES = {"odometry": ODOMETRY, "move_forward": MOVE_FORWARD}

# a landmark closer than this to the robot carries no usable bearing
MIN_PREDICTED_RANGE = 1e-6

ZERO_COVARIANCE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------------
# motion


@njit(cache=True)
def motion_prior(x, y, theta, model, u, d, coefficients):
    """The Gaussian motion prior of one particle (3.33, 3.34): mu_x = g(x_{t-1}, u) and
    Sigma_x = R, with R = V M V^T for the odometry model (exact, as g is linear in u) or R of
    (5.2) for the move-forward model. Returns (x, y, theta, R as a 6-tuple)."""
    if model == ODOMETRY:
        x1, y1, theta1, c, s = odometry_motion_kernel(x, y, theta, u[0], u[1], u[2])
        var_x, var_y, var_theta = odometry_variances_kernel(u[0], u[1], u[2], coefficients)
        R = (
            c * c * var_x + s * s * var_y,
            c * s * (var_x - var_y),
            0.0,
            s * s * var_x + c * c * var_y,
            0.0,
            var_theta,
        )
        return x1, y1, theta1, R
    x1, y1, theta1, _, _ = move_forward_kernel(x, y, theta, d)
    return x1, y1, theta1, (coefficients[0], 0.0, 0.0, coefficients[1], 0.0, coefficients[2])


@njit(cache=True)
def _draw(S, n0, n1, n2):
    """A draw L n from N(0, S), S a 6-tuple, L its lower Cholesky factor, n = (n0, n1, n2)
    standard normals. Pivots that rounding drives to <= 0 (a singular S) contribute nothing."""
    s00, s01, s02, s11, s12, s22 = S
    L00 = math.sqrt(s00) if s00 > 0.0 else 0.0
    L10 = s01 / L00 if L00 > 0.0 else 0.0
    L20 = s02 / L00 if L00 > 0.0 else 0.0
    p11 = s11 - L10 * L10
    L11 = math.sqrt(p11) if p11 > 0.0 else 0.0
    L21 = (s12 - L20 * L10) / L11 if L11 > 0.0 else 0.0
    p22 = s22 - L20 * L20 - L21 * L21
    L22 = math.sqrt(p22) if p22 > 0.0 else 0.0
    return L00 * n0, L10 * n0 + L11 * n1, L20 * n0 + L21 * n1 + L22 * n2


@njit(cache=True)
def sample_motion(poses, model, u, d, coefficients, normals):
    """x^[k] ~ p(x_t | x_{t-1}^[k], u_t) (3.25) for every particle (M, 3), in place, from
    standard normals (M, 3). The odometry model draws the noisy motion u + N(0, M) and composes
    it (exact); the move-forward model adds N(0, R) (5.2) to the step."""
    if model == ODOMETRY:
        var_x, var_y, var_theta = odometry_variances_kernel(u[0], u[1], u[2], coefficients)
        sigma_x, sigma_y, sigma_theta = math.sqrt(var_x), math.sqrt(var_y), math.sqrt(var_theta)
        for k in range(poses.shape[0]):
            x, y, theta, _, _ = odometry_motion_kernel(
                poses[k, 0],
                poses[k, 1],
                poses[k, 2],
                u[0] + sigma_x * normals[k, 0],
                u[1] + sigma_y * normals[k, 1],
                u[2] + sigma_theta * normals[k, 2],
            )
            poses[k, 0], poses[k, 1], poses[k, 2] = x, y, theta
        return
    sigma_x, sigma_y = math.sqrt(coefficients[0]), math.sqrt(coefficients[1])
    sigma_theta = math.sqrt(coefficients[2])
    for k in range(poses.shape[0]):
        x, y, theta, _, _ = move_forward_kernel(poses[k, 0], poses[k, 1], poses[k, 2], d)
        poses[k, 0] = x + sigma_x * normals[k, 0]
        poses[k, 1] = y + sigma_y * normals[k, 1]
        poses[k, 2] = wrap_angle_kernel(theta + sigma_theta * normals[k, 2])


# ---------------------------------------------------------------------------------------------
# small linear algebra


@njit(cache=True)
def _inverse_2x2(S00, S01, S11):
    """(i00, i01, i11) of S^-1 for a symmetric positive definite 2x2 S."""
    inverse_det = 1.0 / (S00 * S11 - S01 * S01)
    return S11 * inverse_det, -S01 * inverse_det, S00 * inverse_det


@njit(cache=True)
def _inverse_2x2_log_det(S00, S01, S11):
    """(i00, i01, i11) of S^-1 and log |S| for a symmetric positive definite 2x2 S."""
    det = S00 * S11 - S01 * S01
    inverse_det = 1.0 / det
    return S11 * inverse_det, -S01 * inverse_det, S00 * inverse_det, math.log(det)


@njit(cache=True)
def _quadratic_form(i00, i01, i11, nu_r, nu_phi):
    """nu^T S^-1 nu from the entries of S^-1."""
    return i00 * nu_r * nu_r + 2.0 * i01 * nu_r * nu_phi + i11 * nu_phi * nu_phi


@njit(cache=True)
def _pose_covariance_in_z(S, h11, h12, h21, h22):
    """H_x S H_x^T as (X00, X01, X11), S a 6-tuple."""
    s00, s01, s02, s11, s12, s22 = S
    # columns of S H_x^T
    p00 = -h11 * s00 - h12 * s01
    p10 = -h11 * s01 - h12 * s11
    p01 = -h21 * s00 - h22 * s01 - s02
    p11 = -h21 * s01 - h22 * s11 - s12
    p21 = -h21 * s02 - h22 * s12 - s22
    return -h11 * p00 - h12 * p10, -h11 * p01 - h12 * p11, -h21 * p01 - h22 * p11 - p21


# ---------------------------------------------------------------------------------------------
# the landmark EKFs


@njit(cache=True)
def _predicted_measurement(mu, k, i, x, y, theta, r, phi, coefficients):
    """Innovation nu = z - h(x, mu_i^[k]) and H_m at pose (x, y, theta), and the diagonal of Q
    at the predicted range: (nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, valid);
    ``valid`` is False for a landmark on the robot."""
    r_hat, phi_hat, delta_x, delta_y, q = range_bearing_kernel(
        x, y, theta, mu[k, i, 0], mu[k, i, 1]
    )
    if r_hat < MIN_PREDICTED_RANGE:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, False
    var_r, var_phi = measurement_variances_kernel(r_hat, coefficients)
    h11, h12, h21, h22 = landmark_jacobian_kernel(delta_x, delta_y, r_hat, q)
    return r - r_hat, wrap_angle_kernel(phi - phi_hat), h11, h12, h21, h22, var_r, var_phi, True


@njit(cache=True)
def _landmark_covariance_in_z(Sigma, k, i, h11, h12, h21, h22):
    """H_m Sigma_i^[k] H_m^T as (A00, A01, A11)."""
    s00 = Sigma[k, i, 0, 0]
    s01 = Sigma[k, i, 0, 1]
    s11 = Sigma[k, i, 1, 1]
    b00 = h11 * s00 + h12 * s01
    b01 = h11 * s01 + h12 * s11
    b10 = h21 * s00 + h22 * s01
    b11 = h21 * s01 + h22 * s11
    return b00 * h11 + b01 * h12, b00 * h21 + b01 * h22, b10 * h21 + b11 * h22


@njit(cache=True)
def _update_landmark(
    mu, Sigma, k, i, nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, i00, i01, i11
):
    """The landmark EKF update (3.28-3.30) of mu_i^[k], Sigma_i^[k] given the innovation nu,
    H_m, Q = diag(var_r, var_phi) and L^-1 = [[i00, i01], [i01, i11]] with
    L = H_m Sigma H_m^T + Q (3.31): K = Sigma H_m^T L^-1, mu <- mu + K nu, and the Joseph form
    (I - K H_m) Sigma (I - K H_m)^T + K Q K^T."""
    s00 = Sigma[k, i, 0, 0]
    s01 = Sigma[k, i, 0, 1]
    s11 = Sigma[k, i, 1, 1]
    # P = Sigma H_m^T, K = P L^-1 (3.28)
    p00 = s00 * h11 + s01 * h12
    p01 = s00 * h21 + s01 * h22
    p10 = s01 * h11 + s11 * h12
    p11 = s01 * h21 + s11 * h22
    k00 = p00 * i00 + p01 * i01
    k01 = p00 * i01 + p01 * i11
    k10 = p10 * i00 + p11 * i01
    k11 = p10 * i01 + p11 * i11
    mu[k, i, 0] += k00 * nu_r + k01 * nu_phi  # (3.29)
    mu[k, i, 1] += k10 * nu_r + k11 * nu_phi
    # (3.30) in Joseph form, A = I - K H_m
    a00 = 1.0 - (k00 * h11 + k01 * h21)
    a01 = -(k00 * h12 + k01 * h22)
    a10 = -(k10 * h11 + k11 * h21)
    a11 = 1.0 - (k10 * h12 + k11 * h22)
    c00 = a00 * s00 + a01 * s01
    c01 = a00 * s01 + a01 * s11
    c10 = a10 * s00 + a11 * s01
    c11 = a10 * s01 + a11 * s11
    n01 = c00 * a10 + c01 * a11 + k00 * k10 * var_r + k01 * k11 * var_phi
    Sigma[k, i, 0, 0] = c00 * a00 + c01 * a01 + k00 * k00 * var_r + k01 * k01 * var_phi
    Sigma[k, i, 0, 1] = n01
    Sigma[k, i, 1, 0] = n01
    Sigma[k, i, 1, 1] = c10 * a10 + c11 * a11 + k10 * k10 * var_r + k11 * k11 * var_phi


@njit(cache=True)
def _update_landmark_from(mu, Sigma, k, i, x, y, theta, r, phi, coefficients):
    """The landmark EKF update (3.28-3.31) of mu_i^[k], Sigma_i^[k] with z = (r, phi) seen from
    pose (x, y, theta)."""
    nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, valid = _predicted_measurement(
        mu, k, i, x, y, theta, r, phi, coefficients
    )
    if not valid:
        return
    A00, A01, A11 = _landmark_covariance_in_z(Sigma, k, i, h11, h12, h21, h22)
    i00, i01, i11 = _inverse_2x2(A00 + var_r, A01, A11 + var_phi)
    _update_landmark(
        mu, Sigma, k, i, nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, i00, i01, i11
    )


@njit(cache=True)
def _add_landmark(mu, Sigma, k, i, x, y, theta, r, phi, var_r, var_phi):
    """Initialise landmark i of particle k from z = (r, phi) seen at pose (x, y, theta) with the
    inverse measurement model: mu_i = g^-1(x, z), Sigma_i = J_z Q J_z^T (given the particle's
    path the pose is certain)."""
    m_x, m_y, c, s = inverse_range_bearing_kernel(x, y, theta, r, phi)
    mu[k, i, 0] = m_x
    mu[k, i, 1] = m_y
    rs2 = r * r * var_phi
    Sigma[k, i, 0, 0] = c * c * var_r + s * s * rs2
    Sigma[k, i, 0, 1] = c * s * (var_r - rs2)
    Sigma[k, i, 1, 0] = c * s * (var_r - rs2)
    Sigma[k, i, 1, 1] = s * s * var_r + c * c * rs2


# ---------------------------------------------------------------------------------------------
# data association and weights


@njit(cache=True)
def _nearest_landmark(mu, Sigma, k, n, x, y, theta, r, phi, coefficients, S):
    """Maximum-likelihood association of z among the n landmarks of particle k, with the
    innovation covariance L = H_x S H_x^T + H_m Sigma_i H_m^T + Q (S = 0 for FastSLAM 1.0).
    Returns (most likely index or -1, its d^2, the smallest d^2)."""
    best = -1
    best_log_likelihood = -np.inf
    best_d2 = np.inf
    nearest = np.inf
    for i in range(n):
        nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, valid = _predicted_measurement(
            mu, k, i, x, y, theta, r, phi, coefficients
        )
        if not valid:
            continue
        A00, A01, A11 = _landmark_covariance_in_z(Sigma, k, i, h11, h12, h21, h22)
        X00, X01, X11 = _pose_covariance_in_z(S, h11, h12, h21, h22)
        i00, i01, i11, log_det = _inverse_2x2_log_det(
            A00 + X00 + var_r, A01 + X01, A11 + X11 + var_phi
        )
        d2 = _quadratic_form(i00, i01, i11, nu_r, nu_phi)
        log_likelihood = gaussian_log_likelihood(d2, log_det)
        nearest = min(nearest, d2)
        if log_likelihood > best_log_likelihood:
            best, best_log_likelihood, best_d2 = i, log_likelihood, d2
    return best, best_d2, nearest


@njit(cache=True)
def _resolve_target(
    mu, Sigma, k, n, pending, target, x, y, theta, r, phi, coefficients, S, mode, gate, new_thr
):
    """Data association of one measurement for particle k (``estimators.association``).

    ``target`` is the slot from the signature (-1: none, associate by maximum likelihood);
    ``pending`` landmarks already decided new in this step occupy slots n .. n + pending - 1.
    Returns (decision, slot): UPDATE of slot, NEW_LANDMARK at slot, or REJECTED (slot = the
    most likely landmark, -1 if none)."""
    if target >= n:
        return NEW_LANDMARK, target
    if target >= 0:
        return UPDATE, target
    return _associate(
        mu, Sigma, k, n, pending, x, y, theta, r, phi, coefficients, S, mode, gate, new_thr
    )


@njit(cache=True)
def _associate(mu, Sigma, k, n, pending, x, y, theta, r, phi, coefficients, S, mode, gate, new_thr):
    """Maximum-likelihood association within the gate, or a new landmark (``unknown``), for
    :func:`_resolve_target`."""
    best, best_d2, nearest = _nearest_landmark(
        mu, Sigma, k, n, x, y, theta, r, phi, coefficients, S
    )
    if best >= 0 and best_d2 <= gate:
        return UPDATE, best
    if mode == UNKNOWN and nearest > new_thr:
        return NEW_LANDMARK, n + pending
    return REJECTED, best


@njit(cache=True)
def _measurement_log_likelihood(decision, from_signature, d2, log_det, mode, gate, log_p0):
    """The factor of one measurement in the importance weight, in log space (3.32, 3.40):
    log N(nu; 0, L) = -d^2 / 2 - log(2 pi) - log|L| / 2, with two robust variants that keep the
    weights of all particles comparable: a measurement rejected by the gate counts as if at the
    gate boundary (one outlier wipes out no particle); under ``unknown`` association the factor
    is at least p0, the likelihood of a new landmark (Montemerlo et al. 2003)."""
    log_likelihood = gaussian_log_likelihood(d2, log_det)
    if mode == UNKNOWN:
        return max(log_likelihood, log_p0)
    if decision == REJECTED or (mode == GATED and from_signature):
        return gaussian_log_likelihood(min(d2, gate), log_det)
    return log_likelihood


@njit(cache=True)
def _new_landmark_log_likelihood(r, coefficients, new_thr):
    """log p0: the Gaussian density at the new-landmark threshold under the measurement noise Q
    alone, the same for every particle."""
    var_r, var_phi = measurement_variances_kernel(r, coefficients)
    return gaussian_log_likelihood(new_thr, math.log(var_r * var_phi))


@njit(cache=True)
def _count_acceptance(tally, k, i):
    tally[k, i, 0] += 1
    tally[k, i, 2] = 0


@njit(cache=True)
def _count_rejection(tally, k, i, replace_after):
    """Count a gate failure of landmark i of particle k; True when the landmark is to be
    re-initialised (``estimators.association``: it was started from a misidentified detection)."""
    tally[k, i, 1] += 1
    tally[k, i, 2] += 1
    return 0 < replace_after <= tally[k, i, 2] and tally[k, i, 1] > tally[k, i, 0]


@njit(cache=True)
def _reset_tally(tally, k, i):
    tally[k, i, 0], tally[k, i, 1], tally[k, i, 2] = 1, 0, 0


@njit(cache=True)
def _blocks(m, threads):
    """Bounds (B + 1,) of B = min(m, threads) near-equal contiguous blocks of m particles: one
    call per block (a compiled call per particle would cost more than the particle, and the full
    arrays are passed with the block's bounds, as slices would lose their contiguous type)."""
    blocks = max(1, min(m, threads))
    return np.linspace(0, m, blocks + 1).astype(np.int64)


# ---------------------------------------------------------------------------------------------
# FastSLAM 1.0


@njit(cache=True)
def fastslam1_update(
    poses, mu, Sigma, n_landmarks, tally, log_w, ranges, bearings, targets, coefficients,
    mode, gate, new_thr, replace_after, action, nis, slots, first, stop,
):  # fmt: skip
    """FastSLAM 1.0 update (3.28-3.32) of particles first .. stop - 1 with the k measurements
    z = (r, phi).

    Args:
        poses (M, 3), mu (M, C, 2), Sigma (M, C, 2, 2), n_landmarks (M,), tally (M, C, 3),
            log_w (M,): the particle set, updated in place; C must hold n_landmarks + k.
        ranges, bearings: (k,) the measurements; targets (k,) slots from the signatures.
        coefficients: (4,) of Q (``models.measurement_coefficients``).
        mode, gate, new_thr, replace_after: association code, chi-square thresholds and the
            replacement rule (``estimators.association``).
        action, nis, slots: (M, k) outputs per particle and measurement: the decision, the NIS
            of updates (NaN otherwise), the landmark slot concerned (-1: none).

    Each measurement of a mapped landmark multiplies the weight by N(z; h(mu_i), L_i),
    L_i = H_m Sigma_i H_m^T + Q (3.31, 3.32, robust variants in
    ``_measurement_log_likelihood``), then updates the landmark's EKF (3.28-3.30); a new
    landmark is initialised from the particle's pose.
    """
    for k in range(first, stop):
        x, y, theta = poses[k, 0], poses[k, 1], poses[k, 2]
        for j in range(ranges.shape[0]):
            r, phi = ranges[j], bearings[j]
            n = n_landmarks[k]
            decision, slot = _resolve_target(
                mu, Sigma, k, n, 0, targets[j], x, y, theta, r, phi, coefficients,
                ZERO_COVARIANCE, mode, gate, new_thr,
            )  # fmt: skip
            nis[k, j] = np.nan
            slots[k, j] = slot
            log_p0 = (
                _new_landmark_log_likelihood(r, coefficients, new_thr) if mode == UNKNOWN else 0.0
            )
            if decision == NEW_LANDMARK:
                action[k, j] = NEW_LANDMARK
                var_r, var_phi = measurement_variances_kernel(r, coefficients)
                _add_landmark(mu, Sigma, k, n, x, y, theta, r, phi, var_r, var_phi)
                _reset_tally(tally, k, n)
                n_landmarks[k] = n + 1
                log_w[k] += log_p0
                continue
            action[k, j] = REJECTED
            if slot < 0:
                continue
            nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, valid = _predicted_measurement(
                mu, k, slot, x, y, theta, r, phi, coefficients
            )
            if not valid:
                continue
            A00, A01, A11 = _landmark_covariance_in_z(Sigma, k, slot, h11, h12, h21, h22)
            i00, i01, i11, log_det = _inverse_2x2_log_det(A00 + var_r, A01, A11 + var_phi)  # (3.31)
            d2 = _quadratic_form(i00, i01, i11, nu_r, nu_phi)
            gate_failed = mode == GATED and targets[j] >= 0 and not d2 <= gate
            if gate_failed:
                decision = REJECTED
            log_w[k] += _measurement_log_likelihood(
                decision, targets[j] >= 0, d2, log_det, mode, gate, log_p0
            )
            if decision == UPDATE:
                action[k, j] = UPDATE
                nis[k, j] = d2
                _count_acceptance(tally, k, slot)
                _update_landmark(
                    mu, Sigma, k, slot, nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi,
                    i00, i01, i11,
                )  # fmt: skip
            elif gate_failed and _count_rejection(tally, k, slot, replace_after):
                action[k, j] = REPLACED
                var_r, var_phi = measurement_variances_kernel(r, coefficients)
                _add_landmark(mu, Sigma, k, slot, x, y, theta, r, phi, var_r, var_phi)
                _reset_tally(tally, k, slot)


@njit(cache=True, parallel=True)
def fastslam1_update_parallel(
    poses, mu, Sigma, n_landmarks, tally, log_w, ranges, bearings, targets, coefficients,
    mode, gate, new_thr, replace_after, action, nis, slots, threads,
):  # fmt: skip
    """:func:`fastslam1_update` on all particles in contiguous blocks, one per thread
    (``threads``: numba's thread count); the particles are independent, so the result is the
    same."""
    bounds = _blocks(poses.shape[0], threads)
    for b in prange(bounds.shape[0] - 1):
        fastslam1_update(
            poses, mu, Sigma, n_landmarks, tally, log_w, ranges, bearings, targets,
            coefficients, mode, gate, new_thr, replace_after, action, nis, slots, bounds[b],
            bounds[b + 1],
        )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# FastSLAM 2.0


@njit(cache=True)
def _proposal_update(S, x, y, theta, nu_r, nu_phi, h11, h12, h21, h22, Q00, Q01, Q11):
    """One measurement's update of the proposal N(mu_x, Sigma_x) (3.36-3.38), in the Kalman
    form, which needs no inverse of Sigma_x and equals (3.37, 3.38) by the matrix inversion
    lemma: K = Sigma_x H_x^T L^-1 with L = H_x Sigma_x H_x^T + Q_j, mu_x <- mu_x + K nu and
    Sigma_x <- (I - K H_x) Sigma_x (I - K H_x)^T + K Q_j K^T (Joseph form), where
    Q_j = H_m Sigma_i H_m^T + Q is the thesis' Q of (3.36).

    S is Sigma_x as a 6-tuple; returns (x, y, theta, the new S)."""
    s00, s01, s02, s11, s12, s22 = S
    # P = Sigma_x H_x^T (3x2)
    p00 = -h11 * s00 - h12 * s01
    p10 = -h11 * s01 - h12 * s11
    p20 = -h11 * s02 - h12 * s12
    p01 = -h21 * s00 - h22 * s01 - s02
    p11 = -h21 * s01 - h22 * s11 - s12
    p21 = -h21 * s02 - h22 * s12 - s22
    i00, i01, i11 = _inverse_2x2(
        -h11 * p00 - h12 * p10 + Q00,
        -h11 * p01 - h12 * p11 + Q01,
        -h21 * p01 - h22 * p11 - p21 + Q11,
    )
    k00, k01 = p00 * i00 + p01 * i01, p00 * i01 + p01 * i11
    k10, k11 = p10 * i00 + p11 * i01, p10 * i01 + p11 * i11
    k20, k21 = p20 * i00 + p21 * i01, p20 * i01 + p21 * i11
    x += k00 * nu_r + k01 * nu_phi
    y += k10 * nu_r + k11 * nu_phi
    theta = wrap_angle_kernel(theta + k20 * nu_r + k21 * nu_phi)
    # A = I - K H_x
    a00, a01, a02 = 1.0 + k00 * h11 + k01 * h21, k00 * h12 + k01 * h22, k01
    a10, a11, a12 = k10 * h11 + k11 * h21, 1.0 + k10 * h12 + k11 * h22, k11
    a20, a21, a22 = k20 * h11 + k21 * h21, k20 * h12 + k21 * h22, 1.0 + k21
    # T = A Sigma_x
    t00 = a00 * s00 + a01 * s01 + a02 * s02
    t01 = a00 * s01 + a01 * s11 + a02 * s12
    t02 = a00 * s02 + a01 * s12 + a02 * s22
    t10 = a10 * s00 + a11 * s01 + a12 * s02
    t11 = a10 * s01 + a11 * s11 + a12 * s12
    t12 = a10 * s02 + a11 * s12 + a12 * s22
    t20 = a20 * s00 + a21 * s01 + a22 * s02
    t21 = a20 * s01 + a21 * s11 + a22 * s12
    t22 = a20 * s02 + a21 * s12 + a22 * s22
    # K Q_j (3x2) for K Q_j K^T
    q00, q01 = k00 * Q00 + k01 * Q01, k00 * Q01 + k01 * Q11
    q10, q11 = k10 * Q00 + k11 * Q01, k10 * Q01 + k11 * Q11
    q20, q21 = k20 * Q00 + k21 * Q01, k20 * Q01 + k21 * Q11
    S = (
        t00 * a00 + t01 * a01 + t02 * a02 + q00 * k00 + q01 * k01,
        t00 * a10 + t01 * a11 + t02 * a12 + q00 * k10 + q01 * k11,
        t00 * a20 + t01 * a21 + t02 * a22 + q00 * k20 + q01 * k21,
        t10 * a10 + t11 * a11 + t12 * a12 + q10 * k10 + q11 * k11,
        t10 * a20 + t11 * a21 + t12 * a22 + q10 * k20 + q11 * k21,
        t20 * a20 + t21 * a21 + t22 * a22 + q20 * k20 + q21 * k21,
    )
    return x, y, theta, S


@njit(cache=True)
def fastslam2_update(
    poses, mu, Sigma, n_landmarks, tally, log_w, model, u, d, motion_coefficients, normals,
    ranges, bearings, targets, coefficients, mode, gate, new_thr, replace_after, action, nis,
    slots, first, stop,
):  # fmt: skip
    """FastSLAM 2.0 step (3.33-3.40) of particles first .. stop - 1: motion and measurement
    update at once.

    Args as :func:`fastslam1_update`, plus the pending motion (model code, u (3,), step d,
    motion_coefficients) and standard normals (M, 3) for the draws.

    Per particle: the motion prior N(g(x_{t-1}, u), R) (3.33, 3.34) is refined by each
    measurement of a mapped landmark in turn (3.36-3.38, relinearised at the current mean),
    which also multiplies the weight by N(z; h(mu_x, mu_i), L) with
    L = H_x Sigma_x H_x^T + H_m Sigma_i H_m^T + Q (3.40, corrected; Sigma_x = R for the first
    measurement, and the sequential product over the measurements is their joint marginal
    likelihood); then the pose is drawn from the proposal (3.39) and the landmark EKFs are
    updated (3.28-3.30), or initialised, from the drawn pose.
    """
    for k in range(first, stop):
        x, y, theta, S = motion_prior(
            poses[k, 0], poses[k, 1], poses[k, 2], model, u, d, motion_coefficients
        )
        n = n_landmarks[k]
        pending = 0
        for j in range(ranges.shape[0]):
            r, phi = ranges[j], bearings[j]
            decision, slot = _resolve_target(
                mu, Sigma, k, n, pending, targets[j], x, y, theta, r, phi, coefficients, S,
                mode, gate, new_thr,
            )  # fmt: skip
            nis[k, j] = np.nan
            slots[k, j] = slot
            action[k, j] = decision
            log_p0 = (
                _new_landmark_log_likelihood(r, coefficients, new_thr) if mode == UNKNOWN else 0.0
            )
            if decision == NEW_LANDMARK:
                if mode == UNKNOWN:
                    pending += 1
                    log_w[k] += log_p0
                continue
            action[k, j] = REJECTED
            if slot < 0:
                continue
            nu_r, nu_phi, h11, h12, h21, h22, var_r, var_phi, valid = _predicted_measurement(
                mu, k, slot, x, y, theta, r, phi, coefficients
            )
            if not valid:
                continue
            A00, A01, A11 = _landmark_covariance_in_z(Sigma, k, slot, h11, h12, h21, h22)
            X00, X01, X11 = _pose_covariance_in_z(S, h11, h12, h21, h22)
            Q00, Q01, Q11 = A00 + var_r, A01, A11 + var_phi  # Q_j of (3.36)
            i00, i01, i11, log_det = _inverse_2x2_log_det(Q00 + X00, Q01 + X01, Q11 + X11)  # (3.40)
            d2 = _quadratic_form(i00, i01, i11, nu_r, nu_phi)
            gate_failed = mode == GATED and targets[j] >= 0 and not d2 <= gate
            if gate_failed:
                decision = REJECTED
                if _count_rejection(tally, k, slot, replace_after):
                    action[k, j] = REPLACED
            log_w[k] += _measurement_log_likelihood(
                decision, targets[j] >= 0, d2, log_det, mode, gate, log_p0
            )
            if decision == UPDATE:
                action[k, j] = UPDATE
                nis[k, j] = d2
                _count_acceptance(tally, k, slot)
                x, y, theta, S = _proposal_update(
                    S, x, y, theta, nu_r, nu_phi, h11, h12, h21, h22, Q00, Q01, Q11
                )
        # (3.39): draw the pose from the proposal
        e0, e1, e2 = _draw(S, normals[k, 0], normals[k, 1], normals[k, 2])
        x, y, theta = x + e0, y + e1, wrap_angle_kernel(theta + e2)
        poses[k, 0], poses[k, 1], poses[k, 2] = x, y, theta
        # the landmark EKFs from the drawn pose (3.28-3.30); new landmarks initialised from it
        for j in range(ranges.shape[0]):
            r, phi = ranges[j], bearings[j]
            slot = slots[k, j]
            decision = action[k, j]
            if decision == UPDATE or (decision == NEW_LANDMARK and slot < n_landmarks[k]):
                _update_landmark_from(mu, Sigma, k, slot, x, y, theta, r, phi, coefficients)
            elif decision == NEW_LANDMARK or decision == REPLACED:
                var_r, var_phi = measurement_variances_kernel(r, coefficients)
                _add_landmark(mu, Sigma, k, slot, x, y, theta, r, phi, var_r, var_phi)
                _reset_tally(tally, k, slot)
                if decision == NEW_LANDMARK:
                    n_landmarks[k] += 1


@njit(cache=True, parallel=True)
def fastslam2_update_parallel(
    poses, mu, Sigma, n_landmarks, tally, log_w, model, u, d, motion_coefficients, normals,
    ranges, bearings, targets, coefficients, mode, gate, new_thr, replace_after, action, nis,
    slots, threads,
):  # fmt: skip
    """:func:`fastslam2_update` on all particles in contiguous blocks, one per thread
    (``threads``: numba's thread count); the particles are independent, so the result is the
    same."""
    bounds = _blocks(poses.shape[0], threads)
    for b in prange(bounds.shape[0] - 1):
        fastslam2_update(
            poses, mu, Sigma, n_landmarks, tally, log_w, model, u, d, motion_coefficients,
            normals, ranges, bearings, targets, coefficients, mode, gate, new_thr,
            replace_after, action, nis, slots, bounds[b], bounds[b + 1],
        )  # fmt: skip


# ---------------------------------------------------------------------------------------------
# weights and estimates


@njit(cache=True)
def normalise_weights(log_w, w):
    """Normalise the log weights (M,) in place (log-sum-exp, so that sum exp = 1) and write the
    weights to w (M,). Returns N_eff = 1 / sum w^2 (5.5)."""
    top = -np.inf
    for k in range(log_w.shape[0]):
        top = max(top, log_w[k])
    total = 0.0
    for k in range(log_w.shape[0]):
        w[k] = math.exp(log_w[k] - top)
        total += w[k]
    log_total = math.log(total) + top
    sum_sq = 0.0
    for k in range(log_w.shape[0]):
        w[k] /= total
        log_w[k] -= log_total
        sum_sq += w[k] * w[k]
    return 1.0 / sum_sq


@njit(cache=True)
def weighted_pose(poses, w):
    """Weighted mean (3,) and covariance (3, 3) of the particle poses (M, 3). Headings are
    averaged as deviations from the most likely particle's, wrapped to (-pi, pi], so that a set
    straddling +-pi averages correctly."""
    reference = poses[np.argmax(w), 2]
    mean = np.zeros(3)
    for k in range(poses.shape[0]):
        mean[0] += w[k] * poses[k, 0]
        mean[1] += w[k] * poses[k, 1]
        mean[2] += w[k] * wrap_angle_kernel(poses[k, 2] - reference)
    heading = mean[2]
    mean[2] = wrap_angle_kernel(reference + heading)
    cov = np.zeros((3, 3))
    for k in range(poses.shape[0]):
        e0 = poses[k, 0] - mean[0]
        e1 = poses[k, 1] - mean[1]
        e2 = wrap_angle_kernel(poses[k, 2] - reference) - heading
        cov[0, 0] += w[k] * e0 * e0
        cov[0, 1] += w[k] * e0 * e1
        cov[0, 2] += w[k] * e0 * e2
        cov[1, 1] += w[k] * e1 * e1
        cov[1, 2] += w[k] * e1 * e2
        cov[2, 2] += w[k] * e2 * e2
    cov[1, 0], cov[2, 0], cov[2, 1] = cov[0, 1], cov[0, 2], cov[1, 2]
    return mean, cov


@njit(cache=True)
def landmark_mixture(mu, Sigma, n, w):
    """Moment-matched Gaussian of each landmark's mixture over the particles, for landmarks that
    correspond across particles (``known``/``gated`` association): mean sum_k w_k mu_i^[k] (n, 2)
    and covariance sum_k w_k (Sigma_i^[k] + (mu_i^[k] - mean)(mu_i^[k] - mean)^T) (n, 2, 2)."""
    means = np.zeros((n, 2))
    covs = np.zeros((n, 2, 2))
    for k in range(mu.shape[0]):
        for i in range(n):
            means[i, 0] += w[k] * mu[k, i, 0]
            means[i, 1] += w[k] * mu[k, i, 1]
    for k in range(mu.shape[0]):
        for i in range(n):
            e0 = mu[k, i, 0] - means[i, 0]
            e1 = mu[k, i, 1] - means[i, 1]
            covs[i, 0, 0] += w[k] * (Sigma[k, i, 0, 0] + e0 * e0)
            covs[i, 0, 1] += w[k] * (Sigma[k, i, 0, 1] + e0 * e1)
            covs[i, 1, 1] += w[k] * (Sigma[k, i, 1, 1] + e1 * e1)
    for i in range(n):
        covs[i, 1, 0] = covs[i, 0, 1]
    return means, covs
