"""Compiled EKF-SLAM steps (thesis 3.1) on the joint state y = (x, m_1, ..., m_N).

The state lives in preallocated buffers: mu (capacity,) and Sigma (capacity, capacity), of which
the leading ``dim = 3 + 2 N`` entries are in use; landmark i occupies indices 3 + 2 i, 4 + 2 i.
The measurement Jacobians follow a :class:`Jacobians` rule (``docs/estimators.md``, "Jacobians
and the unobservable directions"): at the current estimate (the standard EKF), at the
first-estimates point of Huang, Mourikis and Roumeliotis (2008) (FEJ: every landmark at its
first estimate, the robot position at its last prediction, before the step's updates), or the
current one changed as little as possible (Frobenius norm) so that the map frame's rotation
about that point stays unobservable (observability-constrained).
Every step keeps the O(dim^2) structure of EKF-SLAM: the prediction only touches the robot's
rows and columns, a measurement's Jacobian H has five non-zero columns.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from estimators import validation
from estimators._linalg import Symmetric2x2, inverse_2x2, inverse_2x2_log_det, quadratic_form
from estimators.association import (
    GATED,
    NEW_LANDMARK,
    REJECTED,
    REPLACED,
    UNKNOWN,
    UPDATE,
    count_acceptance,
    count_rejection,
    gaussian_log_likelihood,
    start_tally,
)
from estimators.models import (
    MIN_PREDICTED_RANGE,
    Innovation,
    LandmarkJacobian,
    innovation_kernel,
    inverse_range_bearing_kernel,
    landmark_jacobian_kernel,
    measurement_variances_kernel,
    move_forward_kernel,
    new_landmark_covariance_kernel,
    odometry_motion_kernel,
    odometry_variances_kernel,
    wrap_angle_kernel,
)

CURRENT, FIRST_ESTIMATES, CONSTRAINED = 0, 1, 2
"""The Jacobian rules' codes (``Jacobians.mode``)."""
JACOBIAN_MODES = {
    "current": CURRENT,
    "first_estimates": FIRST_ESTIMATES,
    "constrained": CONSTRAINED,
}


class Jacobians(NamedTuple):
    """Where the measurement Jacobians are taken. mode: ``CURRENT``, ``FIRST_ESTIMATES`` or
    ``CONSTRAINED``; point: (capacity,) laid out as mu, the first-estimates point (every
    landmark's first estimate, the robot position's last prediction), kept up to date by the
    anchored predictions and ``_initialise_landmark``; mu itself under ``CURRENT``."""

    mode: int
    point: np.ndarray


@njit(cache=True, inline="always")
def _jacobians(mu, mode, point):
    """The :class:`Jacobians` of an update's ``mode`` and ``point``: the current estimate's where
    ``point`` is None. (The compiled updates take the two apart: a named tuple costs more to
    pass from Python than an integer and an array.)"""
    if point is None:
        return Jacobians(CURRENT, mu)
    return Jacobians(mode, point)


@njit(cache=True)
def _propagate(Sigma, dim, g02, g12, R00, R01, R11, R22):
    """Sigma <- G Sigma G^T + R (3.16) for G = I + g02 e_0 e_2^T + g12 e_1 e_2^T (robot block
    of the motion Jacobian; identity on the map), R the (3, 3) pose noise, in O(dim)."""
    for j in range(dim):
        Sigma[0, j] += g02 * Sigma[2, j]
        Sigma[1, j] += g12 * Sigma[2, j]
    for i in range(dim):
        Sigma[i, 0] += g02 * Sigma[i, 2]
        Sigma[i, 1] += g12 * Sigma[i, 2]
    Sigma[0, 0] += R00
    Sigma[0, 1] += R01
    Sigma[1, 0] += R01
    Sigma[1, 1] += R11
    Sigma[2, 2] += R22


@njit(cache=True)
def _rotated_variances(c, s, var_x, var_y):
    """The position block of R = V M V^T: the odometry's (var_x, var_y) in the robot frame
    rotated into the map frame by the heading (c, s) = (cos, sin)."""
    return c * c * var_x + s * s * var_y, c * s * (var_x - var_y), s * s * var_x + c * c * var_y


@njit(cache=True)
def predict_odometry(mu, Sigma, dim, u, coefficients):
    """EKF prediction (3.15, 3.16) with the odometry model; u (3,), coefficients (8,) of M.

    R = V M V^T with V = dg/du the rotation into the map frame."""
    x, y, theta, c, s = odometry_motion_kernel(mu[0], mu[1], mu[2], u[0], u[1], u[2])
    var_x, var_y, var_theta = odometry_variances_kernel(u[0], u[1], u[2], coefficients)
    mu[0], mu[1], mu[2] = x, y, theta
    g02 = -s * u[0] - c * u[1]
    g12 = c * u[0] - s * u[1]
    R00, R01, R11 = _rotated_variances(c, s, var_x, var_y)
    _propagate(Sigma, dim, g02, g12, R00, R01, R11, var_theta)


@njit(cache=True)
def predict_odometry_first_estimates(mu, point, Sigma, dim, u, coefficients):
    """:func:`predict_odometry` with the first-estimates Jacobian: G's heading column from the
    predicted positions, (-(y_{k+1|k} - y_{k|k-1}), x_{k+1|k} - x_{k|k-1}), instead of the
    updated pose's, so that G maps the rotation about the first-estimates ``point`` onto
    itself; point[:2] <- (x_{k+1|k}, y_{k+1|k})."""
    x, y, theta, c, s = odometry_motion_kernel(mu[0], mu[1], mu[2], u[0], u[1], u[2])
    var_x, var_y, var_theta = odometry_variances_kernel(u[0], u[1], u[2], coefficients)
    mu[0], mu[1], mu[2] = x, y, theta
    g02 = point[1] - y
    g12 = x - point[0]
    point[0], point[1] = x, y
    R00, R01, R11 = _rotated_variances(c, s, var_x, var_y)
    _propagate(Sigma, dim, g02, g12, R00, R01, R11, var_theta)


@njit(cache=True)
def predict_move_forward_first_estimates(mu, point, Sigma, dim, d, variances):
    """:func:`predict_move_forward` with the first-estimates Jacobian (as
    :func:`predict_odometry_first_estimates`)."""
    x, y, theta, _, _ = move_forward_kernel(mu[0], mu[1], mu[2], d)
    mu[0], mu[1], mu[2] = x, y, theta
    g02 = point[1] - y
    g12 = x - point[0]
    point[0], point[1] = x, y
    _propagate(Sigma, dim, g02, g12, variances[0], 0.0, variances[1], variances[2])


@njit(cache=True)
def predict_move_forward(mu, Sigma, dim, d, variances):
    """EKF prediction (3.15, 3.16) with the move-forward model (4.2, 4.3 corrected); R (5.2) is
    diag(variances (3,))."""
    x, y, theta, c, s = move_forward_kernel(mu[0], mu[1], mu[2], d)
    mu[0], mu[1], mu[2] = x, y, theta
    _propagate(Sigma, dim, -d * s, d * c, variances[0], 0.0, variances[1], variances[2])


def predict(mu, Sigma, dim, motion, odometry, extra_variance=None, point=None) -> None:
    """EKF prediction (3.15, 3.16) of the leading ``dim`` entries of the state with the motion
    model of ``motion`` (a ``config.MotionConfig``); odometry (3,) = (dx, dy, dtheta) in the
    previous pose frame, validated (and ignored by the move-forward model); extra_variance
    (3,) or None: what the step's odometry carries beyond the model, added to its noise
    (``MotionConfig.for_step``); point (capacity,) or None: the first-estimates point of a
    :class:`Jacobians` rule other than ``CURRENT``, whose robot position becomes the prediction
    (G from consecutive predictions)."""
    u = validation.odometry(odometry)
    coefficients = motion.for_step(validation.extra_variance(extra_variance))
    if point is not None:
        if motion.model == "odometry":
            predict_odometry_first_estimates(mu, point, Sigma, dim, u, coefficients)
        else:
            predict_move_forward_first_estimates(
                mu, point, Sigma, dim, motion.step_length, coefficients
            )
    elif motion.model == "odometry":
        predict_odometry(mu, Sigma, dim, u, coefficients)
    else:
        predict_move_forward(mu, Sigma, dim, motion.step_length, coefficients)


class StateInnovation(NamedTuple):
    """A measurement of a landmark of the joint state: its :class:`~estimators.models.Innovation`
    (nu, Q at the predicted range, and H_m of the Jacobian rule), the heading column
    (dh_r/dtheta, dh_phi/dtheta) of H_x, (0, -1) except under ``CONSTRAINED``, and
    S = H Sigma H^T + Q (3.17), a :class:`~estimators._linalg.Symmetric2x2`."""

    measurement: Innovation
    S: Symmetric2x2
    heading: tuple[float, float]


STANDARD_HEADING = (0.0, -1.0)
"""The heading column of H_x (4.8, corrected): the bearing falls as the robot turns."""

# the innovation of a landmark on the robot, which gives no bearing
_NO_INNOVATION = StateInnovation(
    Innovation(0.0, 0.0, LandmarkJacobian(0.0, 0.0, 0.0, 0.0), 1.0, 1.0, False),
    Symmetric2x2(1.0, 0.0, 1.0),
    STANDARD_HEADING,
)


@njit(cache=True)
def _times_H_transpose(A, dim, offset, H, heading, out):
    """out[:dim] = A H^T for the five-column H = [H_x, 0, H_m, 0] of the landmark at indices
    (offset, offset + 1), with H_m = H (a ``LandmarkJacobian``) and H_x = [-H_m | heading]:
    H = [[-h11, -h12, t_r, .., h11, h12, ..], [-h21, -h22, t_phi, .., h21, h22, ..]] (4.7,
    4.8), (t_r, t_phi) = heading, (0, -1) but for observability-constrained Jacobians."""
    h11, h12, h21, h22 = H
    t_r, t_phi = heading
    for i in range(dim):
        a = A[i, offset] - A[i, 0]
        b = A[i, offset + 1] - A[i, 1]
        out[i, 0] = h11 * a + h12 * b + t_r * A[i, 2]
        out[i, 1] = h21 * a + h22 * b + t_phi * A[i, 2]


@njit(cache=True, inline="always")
def _mahalanobis(innovation):
    """(d^2 = nu^T S^-1 nu, log |S|) of a :class:`StateInnovation`, with the closed-form 2x2
    inverse."""
    S_inverse, log_det = inverse_2x2_log_det(innovation.S)
    nu = innovation.measurement
    return quadratic_form(S_inverse, nu.nu_r, nu.nu_phi), log_det


@njit(cache=True, inline="always")
def _first_estimates_jacobian(point, offset, H):
    """H_m (4.7, corrected) of the landmark at indices (offset, offset + 1) at the first-estimates
    ``point``; ``H``, the one at the current estimate, where the point has the landmark on the
    robot."""
    delta_x = point[offset] - point[0]
    delta_y = point[offset + 1] - point[1]
    q = delta_x * delta_x + delta_y * delta_y
    r = math.sqrt(q)
    if r < MIN_PREDICTED_RANGE:
        return H
    return landmark_jacobian_kernel(delta_x, delta_y, r, q)


@njit(cache=True, inline="always")
def _constrained_jacobian(point, offset, H):
    """(H_m, heading) of the observability-constrained H* = [-X | t, X]: the current-estimate
    H = [-H_m | (0, -1), H_m] changed least in the Frobenius norm such that H* n = 0 for the
    rotation of the map frame about the first-estimates ``point``,
    n = (-p_y, p_x, 1, -m_y, m_x) (the translations stay unobservable by H*'s form). Row by
    row, with v = (-d_y, d_x), d = m - p at the point, and e = H_m v + (0, -1) the constraint's
    residual: X = H_m - e v^T / (|v|^2 + 2), t = (0, -1) - 2 e / (|v|^2 + 2)."""
    v_x = point[1] - point[offset + 1]
    v_y = point[offset] - point[0]
    h11, h12, h21, h22 = H
    e_r = h11 * v_x + h12 * v_y
    e_phi = h21 * v_x + h22 * v_y - 1.0
    w = 1.0 / (v_x * v_x + v_y * v_y + 2.0)
    X = LandmarkJacobian(
        h11 - e_r * v_x * w, h12 - e_r * v_y * w, h21 - e_phi * v_x * w, h22 - e_phi * v_y * w
    )
    return X, (-2.0 * e_r * w, -1.0 - 2.0 * e_phi * w)


@njit(cache=True, inline="always")
def _innovation_covariance(Sigma, offset, H, heading, var_r, var_phi):
    """S = H Sigma H^T + Q (3.17) from the 5x5 block of Sigma of the robot and the landmark at
    (offset, offset + 1), H = [-H_m | heading, 0, H_m, 0], Q = diag(var_r, var_phi)."""
    h11, h12, h21, h22 = H
    t_r, t_phi = heading
    index = (0, 1, 2, offset, offset + 1)
    rows = ((-h11, -h12, t_r, h11, h12), (-h21, -h22, t_phi, h21, h22))
    S00 = S01 = S11 = 0.0
    for i in range(5):
        for j in range(5):
            sigma = Sigma[index[i], index[j]]
            S00 += rows[0][i] * sigma * rows[0][j]
            S01 += rows[0][i] * sigma * rows[1][j]
            S11 += rows[1][i] * sigma * rows[1][j]
    return Symmetric2x2(S00 + var_r, S01, S11 + var_phi)


@njit(cache=True)
def _innovation(mu, Sigma, landmark, r, phi, coefficients):
    """The :class:`StateInnovation` of z = (r, phi) against landmark ``landmark``, S from the 5x5
    block of Sigma; nu, H and Q at the current estimate (Q at the predicted range), as
    association judges a measurement. Not ``valid`` for a landmark on the robot."""
    offset = 3 + 2 * landmark
    innovation = innovation_kernel(
        mu[0], mu[1], mu[2], mu[offset], mu[offset + 1], r, phi, coefficients
    )
    if not innovation.valid:
        return _NO_INNOVATION
    S = _innovation_covariance(
        Sigma, offset, innovation.H, STANDARD_HEADING, innovation.var_r, innovation.var_phi
    )
    return StateInnovation(innovation, S, STANDARD_HEADING)


@njit(cache=True)
def _update_innovation(mu, jacobians, Sigma, landmark, r, phi, coefficients):
    """:func:`_innovation` with H by the rule ``jacobians`` (a :class:`Jacobians`), as the
    update uses it; nu and Q stay the current estimate's."""
    if jacobians.mode == CURRENT:
        return _innovation(mu, Sigma, landmark, r, phi, coefficients)
    offset = 3 + 2 * landmark
    innovation = innovation_kernel(
        mu[0], mu[1], mu[2], mu[offset], mu[offset + 1], r, phi, coefficients
    )
    if not innovation.valid:
        return _NO_INNOVATION
    heading = STANDARD_HEADING
    if jacobians.mode == FIRST_ESTIMATES:
        H = _first_estimates_jacobian(jacobians.point, offset, innovation.H)
    else:
        H, heading = _constrained_jacobian(jacobians.point, offset, innovation.H)
    innovation = Innovation(
        innovation.nu_r, innovation.nu_phi, H, innovation.var_r, innovation.var_phi, True
    )
    S = _innovation_covariance(Sigma, offset, H, heading, innovation.var_r, innovation.var_phi)
    return StateInnovation(innovation, S, heading)


@njit(cache=True)
def _update_landmark(mu, jacobians, Sigma, dim, landmark, r, phi, coefficients, P, K):
    """One EKF measurement update of landmark ``landmark`` with z = (r, phi): K = P S^-1 with
    P = Sigma H^T (3.17), mu <- mu + K nu (3.18) and, in place of (3.19), the Joseph form
    Sigma <- (I - K H) Sigma (I - K H)^T + K Q K^T, computed in O(dim^2) as
    B = Sigma - K P^T, Sigma <- B - (B H^T) K^T + K Q K^T, then symmetrised.
    P, K: (capacity, 2) scratch. Returns the NIS d^2, NaN if the landmark is on the robot."""
    offset = 3 + 2 * landmark
    innovation = _update_innovation(mu, jacobians, Sigma, landmark, r, phi, coefficients)
    nu = innovation.measurement
    if not nu.valid:
        return np.nan
    S_inverse = inverse_2x2(innovation.S)
    i00, i01, i11 = S_inverse
    d2 = quadratic_form(S_inverse, nu.nu_r, nu.nu_phi)
    _times_H_transpose(Sigma, dim, offset, nu.H, innovation.heading, P)
    for i in range(dim):
        K[i, 0] = P[i, 0] * i00 + P[i, 1] * i01
        K[i, 1] = P[i, 0] * i01 + P[i, 1] * i11
        mu[i] += K[i, 0] * nu.nu_r + K[i, 1] * nu.nu_phi
    mu[2] = wrap_angle_kernel(mu[2])
    for i in range(dim):
        for j in range(dim):
            Sigma[i, j] -= K[i, 0] * P[j, 0] + K[i, 1] * P[j, 1]
    _times_H_transpose(Sigma, dim, offset, nu.H, innovation.heading, P)  # P <- B H^T
    var_r, var_phi = nu.var_r, nu.var_phi
    for i in range(dim):
        for j in range(dim):
            Sigma[i, j] += (
                K[i, 0] * var_r * K[j, 0]
                + K[i, 1] * var_phi * K[j, 1]
                - P[i, 0] * K[j, 0]
                - P[i, 1] * K[j, 1]
            )
    for i in range(dim):
        for j in range(i + 1, dim):
            mean = 0.5 * (Sigma[i, j] + Sigma[j, i])
            Sigma[i, j] = mean
            Sigma[j, i] = mean
    return d2


@njit(cache=True)
def _initialise_landmark(mu, jacobians, Sigma, dim, offset, r, phi, var_r, var_phi):
    """(Re)initialise the landmark at indices offset, offset + 1 of a state of length ``dim`` from
    z = (r, phi) with the inverse measurement model: m = g^-1(x, z),
    Sigma_mm = J_x Sigma_xx J_x^T + J_z Q J_z^T, Sigma_my = J_x Sigma_xy for every other state y.
    Whatever the slot held before is discarded (marginalised out). The first-estimates point of
    ``jacobians`` (unless ``CURRENT``) places the landmark where J_x carries the point's
    rotation: its robot position plus m - (x, y), so that the map frame's rotation about the
    point stays a direction of the state (``docs/estimators.md``)."""
    m_x, m_y, c, s = inverse_range_bearing_kernel(mu[0], mu[1], mu[2], r, phi)
    mu[offset] = m_x
    mu[offset + 1] = m_y
    if jacobians.mode != CURRENT:
        point = jacobians.point
        point[offset] = point[0] + (m_x - mu[0])
        point[offset + 1] = point[1] + (m_y - mu[1])
    j02 = -r * s  # J_x = [[1, 0, j02], [0, 1, j12]]
    j12 = r * c
    for j in range(dim):
        if j == offset or j == offset + 1:
            continue
        Sigma[offset, j] = Sigma[0, j] + j02 * Sigma[2, j]
        Sigma[offset + 1, j] = Sigma[1, j] + j12 * Sigma[2, j]
        Sigma[j, offset] = Sigma[offset, j]
        Sigma[j, offset + 1] = Sigma[offset + 1, j]
    # J_x Sigma_xx J_x^T from the rows just written, plus J_z Q J_z^T
    a00 = Sigma[offset, 0] + j02 * Sigma[offset, 2]
    a01 = Sigma[offset, 1] + j12 * Sigma[offset, 2]
    a11 = Sigma[offset + 1, 1] + j12 * Sigma[offset + 1, 2]
    S00, S01, S11 = new_landmark_covariance_kernel(r, c, s, var_r, var_phi)
    Sigma[offset, offset] = a00 + S00
    Sigma[offset, offset + 1] = a01 + S01
    Sigma[offset + 1, offset] = Sigma[offset, offset + 1]
    Sigma[offset + 1, offset + 1] = a11 + S11


@njit(cache=True)
def update(
    mu,
    Sigma,
    n_landmarks,
    tally,
    observations,
    coefficients,
    association,
    outcomes,
    jacobian_mode=CURRENT,
    point=None,
):
    """Process the k measurements in turn (sequential EKF updates, relinearised each time).

    Args:
        mu, Sigma: the state buffers (capacity,), (capacity, capacity); capacity must hold
            n_landmarks + k landmarks.
        jacobian_mode, point: the updates' measurement Jacobians, a :class:`Jacobians` rule
            and its point (a new landmark's first estimate is written into it; None: mu, with
            ``CURRENT``); association (the gate, the likelihoods) takes the current estimate's,
            which describe the prediction best.
        n_landmarks: landmarks in the state before the update.
        tally: (capacity landmarks, 3) int64 per landmark: measurements accepted, rejected by the
            gate, and rejected since the last acceptance (updated in place).
        observations: the measurements z and their targets (``association.Observations``): a
            target >= the current count starts a landmark in the next free slot, which is that
            index (``LandmarkLabels`` hands out slots in order of first sight).
        coefficients: (4,) of Q (``models.measurement_coefficients``).
        association: the rule (``association.Association``); under ``gated`` a landmark whose
            last ``replace_after`` measurements all failed the gate, and which has failed more
            often than passed, was started from a misidentified detection: it is re-initialised
            from the current measurement.
        outcomes: (k,) ``association.Outcomes``, written: UPDATE / NEW_LANDMARK / REJECTED /
            REPLACED, the NIS of updates (NaN otherwise), the landmark index used (-1 if
            rejected).

    Returns the number of landmarks after the update.
    """
    jacobians = _jacobians(mu, jacobian_mode, point)
    ranges, bearings, targets = observations.ranges, observations.bearings, observations.targets
    action, nis, associated = outcomes.action, outcomes.nis, outcomes.slots
    gate = association.gate
    capacity = mu.shape[0]
    P = np.empty((capacity, 2))
    K = np.empty((capacity, 2))
    n = n_landmarks
    for j in range(ranges.shape[0]):
        r = ranges[j]
        phi = bearings[j]
        var_r, var_phi = measurement_variances_kernel(r, coefficients)
        target = targets[j]
        nis[j] = np.nan
        associated[j] = -1
        action[j] = REJECTED
        if target < 0:
            # maximum likelihood among the landmarks inside the gate
            best = -1
            best_log_likelihood = -np.inf
            nearest = np.inf
            for i in range(n):
                innovation = _innovation(mu, Sigma, i, r, phi, coefficients)
                if not innovation.measurement.valid:
                    continue
                d2, log_det = _mahalanobis(innovation)
                nearest = min(nearest, d2)
                log_likelihood = gaussian_log_likelihood(d2, log_det)
                if d2 <= gate and log_likelihood > best_log_likelihood:
                    best = i
                    best_log_likelihood = log_likelihood
            if best >= 0:
                target = best
            elif association.mode == UNKNOWN and nearest > association.new_threshold:
                target = n
            else:
                continue
        if target >= n:
            _initialise_landmark(mu, jacobians, Sigma, 5 + 2 * n, 3 + 2 * n, r, phi, var_r, var_phi)
            start_tally(tally[n])
            associated[j] = n
            action[j] = NEW_LANDMARK
            n += 1
            continue
        if association.mode == GATED and targets[j] >= 0:
            innovation = _innovation(mu, Sigma, target, r, phi, coefficients)
            d2, _ = _mahalanobis(innovation)
            if not (innovation.measurement.valid and d2 <= gate):
                if count_rejection(tally[target], association.replace_after):
                    _initialise_landmark(
                        mu, jacobians, Sigma, 3 + 2 * n, 3 + 2 * target, r, phi, var_r, var_phi
                    )
                    start_tally(tally[target])
                    associated[j] = target
                    action[j] = REPLACED
                continue
        d2 = _update_landmark(mu, jacobians, Sigma, 3 + 2 * n, target, r, phi, coefficients, P, K)
        if np.isfinite(d2):
            count_acceptance(tally[target])
            nis[j] = d2
            associated[j] = target
            action[j] = UPDATE
    return n
