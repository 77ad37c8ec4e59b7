"""Compiled FastSLAM steps (thesis 3.2, 3.3; Montemerlo et al. 2002, 2003): one loop over the
particles per step, each particle's small matrices in scalar arithmetic (no temporaries). The
helpers are inlined (``inline="always"``): a call that passes arrays would cost reference
counting (atomic operations, which threads sharing an array contend for) on every particle.

Random draws come from counter-based streams keyed once per step by the filter's own
``numpy.random.Generator`` (``estimators._random``): particle k's draws depend on the key and
on k only. Each step kernel has a ``*_parallel`` twin that runs chunks of particles on numba's
threads (a launcher taking the kernel as an argument would be recompiled in every process:
numba cannot cache it); the particles being independent, the result is bit-identical on any
number of threads.

The kernels take named structures: the particle set (:class:`ParticleSet`), the motion model
(:class:`MotionModel`), the step's measurements and the association rule
(``association.Observations``, ``association.Association``) and the arrays they write
(``association.Outcomes``); inside, a pose travels with its covariance as a
:class:`PoseGaussian`, a measurement's innovation against a landmark as a
:class:`LandmarkInnovation`.

Each step kernel runs its per-particle body (``_*_particles``, on the particles
``first .. stop - 1``) on all particles; its ``*_parallel`` twin takes the same arguments and
the bounds of :func:`chunks`, and runs the body chunk by chunk. The update kernels then
normalise the weights (:func:`normalise_weights`) and return N_eff, so that an update is one
compiled call.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from estimators._linalg import Symmetric2x2, inverse_2x2, inverse_2x2_log_det, quadratic_form
from estimators._random import standard_normal, stream_start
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
    outlier_log_likelihood,
    start_tally,
)
from estimators.models import (
    Innovation,
    LandmarkJacobian,
    innovation_kernel,
    inverse_range_bearing_kernel,
    measurement_variances_kernel,
    move_forward_kernel,
    new_landmark_covariance_kernel,
    odometry_motion_kernel,
    odometry_variances_kernel,
    wrap_angle_kernel,
)

ODOMETRY, MOVE_FORWARD = 0, 1
MOTION_CODES = {"odometry": ODOMETRY, "move_forward": MOVE_FORWARD}


class ParticleSet(NamedTuple):
    """The particles, updated in place by the kernels.

    Attributes:
        poses: (M, 3) x^[k] = (x, y, theta).
        mu, Sigma: (M, C, 2) and (M, C, 2, 2): the landmark EKFs mu_i^[k], Sigma_i^[k] of each
            particle, of which the first ``n_landmarks[k]`` of the capacity C are in use.
        n_landmarks: (M,) int64.
        tally: (M, C, 3) int64: per landmark, measurements accepted, rejected by the gate, and
            rejected since the last acceptance (``gated`` association's replacement rule).
        log_w: (M,) log importance weights, normalised so that sum(exp) = 1.
        proposal_mu, proposal_Sigma: (M, 3) and (M, 6): the Gaussian N(mu_x^[k], Sigma_x^[k])
            each particle's pose was last drawn from (the motion prior of 3.25, or FastSLAM
            2.0's proposal of 3.36-3.39), Sigma_x by its upper triangle (a
            :class:`PoseCovariance`'s order); FastSLAM 2.0's estimate is their mixture
            (:func:`pose_mixture`).
    """

    poses: np.ndarray
    mu: np.ndarray
    Sigma: np.ndarray
    n_landmarks: np.ndarray
    tally: np.ndarray
    log_w: np.ndarray
    proposal_mu: np.ndarray
    proposal_Sigma: np.ndarray


class MotionModel(NamedTuple):
    """The motion model g and its noise (from ``config.MotionConfig``).

    Attributes:
        code: ``ODOMETRY`` or ``MOVE_FORWARD``.
        step_length: d of the move-forward model [m].
        coefficients: (8,) odometry noise coefficients (``models.odometry_variances_kernel``)
            or (3,) variances of R (5.2) for the move-forward model.
    """

    code: int
    step_length: float
    coefficients: np.ndarray


class MotionStep(NamedTuple):
    """One step's motion as the per-particle loops read it: the :class:`MotionModel`'s code and
    step length with the odometry u = (u_x, u_y, u_theta) (scalars only: a structure holding an
    array costs reference counting wherever the loops pass it on)."""

    code: int
    step_length: float
    u_x: float
    u_y: float
    u_theta: float


class PoseCovariance(NamedTuple):
    """A symmetric 3x3 pose covariance by its upper triangle."""

    s00: float
    s01: float
    s02: float
    s11: float
    s12: float
    s22: float


ZERO_COVARIANCE = PoseCovariance(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class PoseGaussian(NamedTuple):
    """N((x, y, theta), S): a particle's pose with covariance S (zero for FastSLAM 1.0, the
    proposal N(mu_x, Sigma_x) for FastSLAM 2.0), or a noisy motion."""

    x: float
    y: float
    theta: float
    S: PoseCovariance


class LandmarkInnovation(NamedTuple):
    """A measurement z against landmark i of particle k, seen from a :class:`PoseGaussian`.

    Attributes:
        measurement: nu, H_m and Q = diag(var_r, var_phi) (``models.Innovation``); not
            ``valid`` for a landmark on the robot.
        Q_j: H_m Sigma_i H_m^T + Q (3.31; the Q of 3.36).
        L_inverse: L^-1 for L = H_x S H_x^T + Q_j (3.40, corrected).
        log_det: log |L|.
        d2: nu^T L^-1 nu.
    """

    measurement: Innovation
    Q_j: Symmetric2x2
    L_inverse: Symmetric2x2
    log_det: float
    d2: float


# ---------------------------------------------------------------------------------------------
# running on numba's threads


# particles per chunk of the ``*_parallel`` kernels: a fixed size, not one chunk per thread, so
# that the chunked sums (``landmark_mixture_parallel``) do not depend on the number of threads
CHUNK = 1024


def chunks(m: int) -> np.ndarray:
    """Bounds (B + 1,) of the B = ceil(m / CHUNK) contiguous chunks of m particles, for the
    ``*_parallel`` kernels, whose threads take contiguous runs of chunks: one call per chunk (a
    compiled call per particle would cost more than the particle, and the full arrays are
    passed with the chunk's bounds, as slices would lose their contiguous type)."""
    return np.append(np.arange(0, m, CHUNK, dtype=np.int64), np.int64(m))


# ---------------------------------------------------------------------------------------------
# motion


@njit(cache=True, inline="always")
def motion_noise(motion, u):
    """R of the motion prior (3.34) for the motion u (3,), the same for every particle: R =
    V M V^T for the odometry model, where M is isotropic in (dx, dy)
    (``odometry_variances_kernel``), so that the rotation V leaves it unchanged and R = M;
    diag(coefficients) (5.2) for the move-forward model."""
    coefficients = motion.coefficients
    if motion.code == ODOMETRY:
        var_xy, _, var_theta = odometry_variances_kernel(u[0], u[1], u[2], coefficients)
        return PoseCovariance(var_xy, 0.0, 0.0, var_xy, 0.0, var_theta)
    return PoseCovariance(coefficients[0], 0.0, 0.0, coefficients[1], 0.0, coefficients[2])


@njit(cache=True, inline="always")
def motion_mean(x, y, theta, step):
    """mu_x = g(x_{t-1}, u) (3.33) of one particle under the :class:`MotionStep` ``step``:
    (x, y, theta)."""
    if step.code == ODOMETRY:
        x, y, theta, _, _ = odometry_motion_kernel(x, y, theta, step.u_x, step.u_y, step.u_theta)
    else:
        x, y, theta, _, _ = move_forward_kernel(x, y, theta, step.step_length)
    return x, y, theta


@njit(cache=True, inline="always")
def _draw(S, n0, n1, n2):
    """A draw from N(0, S), S a :class:`PoseCovariance`, from standard normals
    n = (n0, n1, n2): L D^(1/2) n with S = L D L^T (unit lower triangular L, diagonal D), whose
    square roots run beside the elimination instead of after each step of it as in a Cholesky
    factor. Pivots that rounding drives to <= 0 (a singular S) contribute nothing."""
    s00, s01, s02, s11, s12, s22 = S
    inverse_d0 = 1.0 / s00 if s00 > 0.0 else 0.0
    l10, l20 = s01 * inverse_d0, s02 * inverse_d0
    d1 = s11 - l10 * s01
    inverse_d1 = 1.0 / d1 if d1 > 0.0 else 0.0
    l21 = (s12 - l20 * s01) * inverse_d1
    d2 = s22 - l20 * s02 - l21 * l21 * d1
    a0 = math.sqrt(s00) * n0 if s00 > 0.0 else 0.0
    a1 = math.sqrt(d1) * n1 if d1 > 0.0 else 0.0
    a2 = math.sqrt(d2) * n2 if d2 > 0.0 else 0.0
    return a0, l10 * a0 + a1, l20 * a0 + l21 * a1 + a2


@njit(cache=True, inline="always")
def _sample(gaussian, key, counter):
    """(x, y, theta): a draw from the :class:`PoseGaussian` on the stream ``counter``, heading
    wrapped."""
    n0, counter = standard_normal(key, counter)
    n1, counter = standard_normal(key, counter)
    n2, counter = standard_normal(key, counter)
    e0, e1, e2 = _draw(gaussian.S, n0, n1, n2)
    return gaussian.x + e0, gaussian.y + e1, wrap_angle_kernel(gaussian.theta + e2)


@njit(cache=True, inline="always")
def _record_proposal(proposal_mu, proposal_Sigma, k, gaussian):
    """Keep the :class:`PoseGaussian` particle k's pose is drawn from as its proposal
    N(mu_x^[k], Sigma_x^[k])."""
    proposal_mu[k, 0], proposal_mu[k, 1], proposal_mu[k, 2] = gaussian.x, gaussian.y, gaussian.theta
    S = gaussian.S
    proposal_Sigma[k, 0], proposal_Sigma[k, 1], proposal_Sigma[k, 2] = S.s00, S.s01, S.s02
    proposal_Sigma[k, 3], proposal_Sigma[k, 4], proposal_Sigma[k, 5] = S.s11, S.s12, S.s22


@njit(cache=True)
def _sample_motion_particles(poses, proposal_mu, proposal_Sigma, motion, u, key, first, stop):
    """x^[k] ~ p(x_t | x_{t-1}^[k], u_t) (3.25) for particles first .. stop - 1 of ``poses``
    (M, 3), in place, their proposals written to ``proposal_mu``, ``proposal_Sigma`` (the
    :class:`ParticleSet`'s, passed alone: the whole structure would cost a motion step without
    measurements a third of its time), on the streams of ``key``, with the :class:`MotionModel`
    ``motion`` and the odometry u (3,). The odometry model draws the noisy motion u + N(0, M)
    and composes it (exact); the move-forward model adds N(0, R) (5.2) to the step. Either
    way x_t is Gaussian given x_{t-1}, N(g(x_{t-1}, u), R) with R = M (the rotation leaves the
    isotropic M unchanged, see :func:`motion_noise`): the particles' proposals."""
    noise = motion_noise(motion, u)  # M = R (odometry) or R (move-forward)
    step = MotionStep(motion.code, motion.step_length, u[0], u[1], u[2])
    for k in range(first, stop):
        x0, y0, theta0 = poses[k, 0], poses[k, 1], poses[k, 2]
        if step.code == ODOMETRY:
            u_x, u_y, u_theta = _sample(
                PoseGaussian(step.u_x, step.u_y, step.u_theta, noise), key, stream_start(k)
            )
            x, y, theta, c, s = odometry_motion_kernel(x0, y0, theta0, u_x, u_y, u_theta)
            # the mean g(x_{t-1}, u) with the same (cos, sin)(theta_{t-1})
            prior = PoseGaussian(
                x0 + c * step.u_x - s * step.u_y,
                y0 + s * step.u_x + c * step.u_y,
                wrap_angle_kernel(theta0 + step.u_theta),
                noise,
            )
        else:
            prior = PoseGaussian(*motion_mean(x0, y0, theta0, step), noise)
            x, y, theta = _sample(prior, key, stream_start(k))
        _record_proposal(proposal_mu, proposal_Sigma, k, prior)
        poses[k, 0], poses[k, 1], poses[k, 2] = x, y, theta


@njit(cache=True)
def sample_motion(poses, proposal_mu, proposal_Sigma, motion, u, key):
    """Every particle's pose drawn from the motion model (3.25): poses (M, 3) in place and the
    proposals (M, 3), (M, 6) written, u (3,) under the :class:`MotionModel` ``motion``, on the
    streams of ``key``."""
    _sample_motion_particles(poses, proposal_mu, proposal_Sigma, motion, u, key, 0, poses.shape[0])


@njit(cache=True, parallel=True)
def sample_motion_parallel(poses, proposal_mu, proposal_Sigma, motion, u, key, bounds):
    """:func:`sample_motion` on numba's threads, chunk by chunk (``bounds`` of :func:`chunks`)."""
    for b in prange(bounds.shape[0] - 1):
        _sample_motion_particles(
            poses, proposal_mu, proposal_Sigma, motion, u, key, bounds[b], bounds[b + 1]
        )


# ---------------------------------------------------------------------------------------------
# the landmark EKFs


@njit(cache=True, inline="always")
def _landmark_covariance_in_z(Sigma, k, i, H):
    """H_m Sigma_i^[k] H_m^T (:class:`~estimators._linalg.Symmetric2x2`), H = H_m."""
    h11, h12, h21, h22 = H
    s00 = Sigma[k, i, 0, 0]
    s01 = Sigma[k, i, 0, 1]
    s11 = Sigma[k, i, 1, 1]
    b00 = h11 * s00 + h12 * s01
    b01 = h11 * s01 + h12 * s11
    b10 = h21 * s00 + h22 * s01
    b11 = h21 * s01 + h22 * s11
    return Symmetric2x2(b00 * h11 + b01 * h12, b00 * h21 + b01 * h22, b10 * h21 + b11 * h22)


@njit(cache=True, inline="always")
def _pose_covariance_in_z(S, H):
    """H_x S H_x^T (:class:`~estimators._linalg.Symmetric2x2`) of a :class:`PoseCovariance`
    S, with H_x from H = H_m."""
    h11, h12, h21, h22 = H
    s00, s01, s02, s11, s12, s22 = S
    # columns of S H_x^T
    p00 = -h11 * s00 - h12 * s01
    p10 = -h11 * s01 - h12 * s11
    p01 = -h21 * s00 - h22 * s01 - s02
    p11 = -h21 * s01 - h22 * s11 - s12
    p21 = -h21 * s02 - h22 * s12 - s22
    return Symmetric2x2(
        -h11 * p00 - h12 * p10, -h11 * p01 - h12 * p11, -h21 * p01 - h22 * p11 - p21
    )


@njit(cache=True, inline="always")
def _innovation(mu, Sigma, k, i, pose, r, phi, coefficients):
    """The :class:`LandmarkInnovation` of z = (r, phi) against landmark i of particle k seen
    from the :class:`PoseGaussian` ``pose``; ``coefficients`` (4,) of Q."""
    measurement = innovation_kernel(
        pose.x, pose.y, pose.theta, mu[k, i, 0], mu[k, i, 1], r, phi, coefficients
    )
    A = _landmark_covariance_in_z(Sigma, k, i, measurement.H)
    X = _pose_covariance_in_z(pose.S, measurement.H)
    Q_j = Symmetric2x2(A.s00 + measurement.var_r, A.s01, A.s11 + measurement.var_phi)
    L_inverse, log_det = inverse_2x2_log_det(
        Symmetric2x2(Q_j.s00 + X.s00, Q_j.s01 + X.s01, Q_j.s11 + X.s11)
    )
    d2 = quadratic_form(L_inverse, measurement.nu_r, measurement.nu_phi)
    return LandmarkInnovation(measurement, Q_j, L_inverse, log_det, d2)


@njit(cache=True, inline="always")
def _update_landmark(mu, Sigma, k, i, measurement, L_inverse):
    """The landmark EKF update (3.28-3.30) of mu_i^[k], Sigma_i^[k] given the
    ``models.Innovation`` ``measurement`` (nu, H_m, Q) and L^-1 with L = H_m Sigma H_m^T + Q
    (3.31): K = Sigma H_m^T L^-1, mu <- mu + K nu, and the Joseph form
    (I - K H_m) Sigma (I - K H_m)^T + K Q K^T."""
    h11, h12, h21, h22 = measurement.H
    nu_r, nu_phi = measurement.nu_r, measurement.nu_phi
    var_r, var_phi = measurement.var_r, measurement.var_phi
    i00, i01, i11 = L_inverse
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


@njit(cache=True, inline="always")
def _update_landmark_from(mu, Sigma, k, i, x, y, theta, r, phi, coefficients):
    """The landmark EKF update (3.28-3.31) of mu_i^[k], Sigma_i^[k] with z = (r, phi) seen from
    pose (x, y, theta)."""
    measurement = innovation_kernel(x, y, theta, mu[k, i, 0], mu[k, i, 1], r, phi, coefficients)
    if not measurement.valid:
        return
    A = _landmark_covariance_in_z(Sigma, k, i, measurement.H)
    L_inverse = inverse_2x2(
        Symmetric2x2(A.s00 + measurement.var_r, A.s01, A.s11 + measurement.var_phi)
    )
    _update_landmark(mu, Sigma, k, i, measurement, L_inverse)


@njit(cache=True, inline="always")
def _add_landmark(mu, Sigma, tally, k, i, x, y, theta, r, phi, coefficients):
    """Initialise landmark i of particle k from z = (r, phi) seen at pose (x, y, theta) with the
    inverse measurement model: mu_i = g^-1(x, z), Sigma_i = J_z Q J_z^T (given the particle's
    path the pose is certain), Q at the measured range; its tally starts afresh."""
    m_x, m_y, c, s = inverse_range_bearing_kernel(x, y, theta, r, phi)
    var_r, var_phi = measurement_variances_kernel(r, coefficients)
    S00, S01, S11 = new_landmark_covariance_kernel(r, c, s, var_r, var_phi)
    mu[k, i, 0] = m_x
    mu[k, i, 1] = m_y
    Sigma[k, i, 0, 0] = S00
    Sigma[k, i, 0, 1] = S01
    Sigma[k, i, 1, 0] = S01
    Sigma[k, i, 1, 1] = S11
    start_tally(tally[k, i])


# ---------------------------------------------------------------------------------------------
# data association and weights


@njit(cache=True, inline="always")
def _nearest_landmark(mu, Sigma, k, n, pose, r, phi, coefficients, gate):
    """Maximum-likelihood association of z = (r, phi) among the n landmarks of particle k, with
    the innovation covariance L of :func:`_innovation`. Returns (the most likely index among the
    landmarks inside the gate d^2 <= ``gate`` or -1, the most likely index overall or -1, the
    smallest d^2)."""
    best_in_gate = best = -1
    best_in_gate_log_likelihood = best_log_likelihood = -np.inf
    nearest = np.inf
    for i in range(n):
        innovation = _innovation(mu, Sigma, k, i, pose, r, phi, coefficients)
        if not innovation.measurement.valid:
            continue
        d2 = innovation.d2
        log_likelihood = gaussian_log_likelihood(d2, innovation.log_det)
        nearest = min(nearest, d2)
        if log_likelihood > best_log_likelihood:
            best, best_log_likelihood = i, log_likelihood
        if d2 <= gate and log_likelihood > best_in_gate_log_likelihood:
            best_in_gate, best_in_gate_log_likelihood = i, log_likelihood
    return best_in_gate, best, nearest


@njit(cache=True, inline="always")
def _resolve_target(mu, Sigma, k, n, pending, target, pose, r, phi, coefficients, association):
    """Data association of one measurement z = (r, phi) for particle k seen from ``pose``
    (``estimators.association``).

    ``target`` is the slot from the signature (-1: none, associate by maximum likelihood);
    ``pending`` landmarks already decided new in this step occupy slots n .. n + pending - 1.
    Returns (decision, slot): UPDATE of slot, NEW_LANDMARK at slot, or REJECTED (slot = the
    most likely landmark, -1 if none)."""
    if target >= n:
        return NEW_LANDMARK, target
    if target >= 0:
        return UPDATE, target
    best_in_gate, best, nearest = _nearest_landmark(
        mu, Sigma, k, n, pose, r, phi, coefficients, association.gate
    )
    if best_in_gate >= 0:
        return UPDATE, best_in_gate
    if association.mode == UNKNOWN and nearest > association.new_threshold:
        return NEW_LANDMARK, n + pending
    return REJECTED, best


@njit(cache=True, inline="always")
def _measurement_log_likelihood(decision, from_signature, innovation, association, log_p0):
    """The factor of one measurement in the importance weight, in log space (3.32, 3.40):
    log N(nu; 0, L) = -d^2 / 2 - log(2 pi) - log|L| / 2, with two robust variants that keep the
    weights of all particles comparable: a measurement rejected by the gate counts as if at the
    gate boundary (one outlier wipes out no particle); under ``unknown`` association the factor
    is at least p0, the likelihood of a new landmark (Montemerlo et al. 2003)."""
    d2, log_det = innovation.d2, innovation.log_det
    log_likelihood = gaussian_log_likelihood(d2, log_det)
    if association.mode == UNKNOWN:
        return max(log_likelihood, log_p0)
    if decision != UPDATE or (association.mode == GATED and from_signature):
        return outlier_log_likelihood(d2, association.gate, log_det)
    return log_likelihood


@njit(cache=True, inline="always")
def _validate(decision, from_signature, innovation, log_p0, tally, association):
    """The validation gate and the weight factor of a measurement of a mapped landmark whose
    association gave ``decision`` (UPDATE or REJECTED): a measurement identified by its
    signature that fails the ``gated`` chi-square gate is REJECTED, or REPLACED when the
    landmark is to be re-initialised (``association.count_rejection`` on its ``tally``).
    Returns (decision, log-likelihood factor)."""
    if association.mode == GATED and from_signature and not innovation.d2 <= association.gate:
        decision = REPLACED if count_rejection(tally, association.replace_after) else REJECTED
    elif decision == UPDATE:
        count_acceptance(tally)
    log_likelihood = _measurement_log_likelihood(
        decision, from_signature, innovation, association, log_p0
    )
    return decision, log_likelihood


# the innovation of no landmark: REJECTED measurements that concern none
_NO_INNOVATION = LandmarkInnovation(
    Innovation(0.0, 0.0, LandmarkJacobian(0.0, 0.0, 0.0, 0.0), 1.0, 1.0, False),
    Symmetric2x2(0.0, 0.0, 0.0),
    Symmetric2x2(0.0, 0.0, 0.0),
    0.0,
    0.0,
)


@njit(cache=True, inline="always")
def _weigh(
    mu, Sigma, tally, log_w, k, slot, decision, from_signature, pose, r, phi, coefficients,
    association, log_p0,
):  # fmt: skip
    """Gate and weigh one measurement z = (r, phi) that association gave to landmark ``slot``
    of particle k (``decision`` UPDATE or REJECTED; slot -1: to none), seen from ``pose``: the
    validation gate (:func:`_validate`), then the weight times the measurement's likelihood
    (3.32, 3.40). Returns (the final decision, UPDATE, REJECTED or REPLACED, and the
    :class:`LandmarkInnovation`); a measurement of no landmark, or of one on the robot, is
    REJECTED and leaves the weight as it was."""
    if slot < 0:
        return REJECTED, _NO_INNOVATION
    innovation = _innovation(mu, Sigma, k, slot, pose, r, phi, coefficients)
    if not innovation.measurement.valid:
        return REJECTED, innovation
    decision, log_likelihood = _validate(
        decision, from_signature, innovation, log_p0, tally[k, slot], association
    )
    log_w[k] += log_likelihood
    return decision, innovation


@njit(cache=True, inline="always")
def _new_landmark_log_likelihood(r, coefficients, association):
    """log p0 (``unknown`` association, 0 otherwise): the Gaussian density at the new-landmark
    threshold under the measurement noise Q alone, the same for every particle."""
    if association.mode != UNKNOWN:
        return 0.0
    var_r, var_phi = measurement_variances_kernel(r, coefficients)
    return gaussian_log_likelihood(association.new_threshold, math.log(var_r * var_phi))


# ---------------------------------------------------------------------------------------------
# FastSLAM 1.0


@njit(cache=True)
def _fastslam1_particles(particles, observations, coefficients, association, outcomes, first, stop):
    """:func:`fastslam1_update` of particles first .. stop - 1, without normalising the
    weights."""
    # the arrays one by one: a helper given the whole set would reference-count all six at
    # every call, inside the loop over the particles
    poses, mu, Sigma = particles.poses, particles.mu, particles.Sigma
    n_landmarks, tally, log_w = particles.n_landmarks, particles.tally, particles.log_w
    ranges, bearings, targets = observations.ranges, observations.bearings, observations.targets
    action, nis, slots = outcomes.action, outcomes.nis, outcomes.slots
    for k in range(first, stop):
        x, y, theta = poses[k, 0], poses[k, 1], poses[k, 2]
        pose = PoseGaussian(x, y, theta, ZERO_COVARIANCE)
        for j in range(ranges.shape[0]):
            r, phi = ranges[j], bearings[j]
            n = n_landmarks[k]
            decision, slot = _resolve_target(
                mu, Sigma, k, n, 0, targets[j], pose, r, phi, coefficients, association
            )
            nis[k, j] = np.nan
            slots[k, j] = slot
            log_p0 = _new_landmark_log_likelihood(r, coefficients, association)
            if decision == NEW_LANDMARK:
                action[k, j] = NEW_LANDMARK
                _add_landmark(mu, Sigma, tally, k, n, x, y, theta, r, phi, coefficients)
                n_landmarks[k] = n + 1
                log_w[k] += log_p0
                continue
            decision, innovation = _weigh(
                mu, Sigma, tally, log_w, k, slot, decision, targets[j] >= 0, pose, r, phi,
                coefficients, association, log_p0,
            )  # fmt: skip
            action[k, j] = decision
            if decision == UPDATE:
                nis[k, j] = innovation.d2
                _update_landmark(mu, Sigma, k, slot, innovation.measurement, innovation.L_inverse)
            elif decision == REPLACED:
                _add_landmark(mu, Sigma, tally, k, slot, x, y, theta, r, phi, coefficients)


@njit(cache=True)
def fastslam1_update(particles, observations, coefficients, association, outcomes, w):
    """FastSLAM 1.0 update (3.28-3.32) of every particle with the k measurements z = (r, phi),
    then the weights normalised. Returns N_eff (5.5).

    Args:
        particles: the :class:`ParticleSet`, updated in place; C must hold n_landmarks + k.
        observations: the measurements and their targets (``association.Observations``).
        coefficients: (4,) of Q (``models.measurement_coefficients``).
        association: the rule (``association.Association``).
        outcomes: (M, k) ``association.Outcomes``, written.
        w: (M,) written with the normalised weights (:func:`normalise_weights`).

    Each measurement of a mapped landmark multiplies the weight by N(z; h(mu_i), L_i),
    L_i = H_m Sigma_i H_m^T + Q (3.31, 3.32, robust variants in
    ``_measurement_log_likelihood``), then updates the landmark's EKF (3.28-3.30); a new
    landmark is initialised from the particle's pose.
    """
    _fastslam1_particles(
        particles, observations, coefficients, association, outcomes, 0, w.shape[0]
    )
    return normalise_weights(particles.log_w, w)


@njit(cache=True, parallel=True)
def fastslam1_update_parallel(
    particles, observations, coefficients, association, outcomes, w, bounds
):
    """:func:`fastslam1_update` on numba's threads, chunk by chunk (``bounds`` of
    :func:`chunks`)."""
    for b in prange(bounds.shape[0] - 1):
        _fastslam1_particles(
            particles, observations, coefficients, association, outcomes, bounds[b], bounds[b + 1]
        )
    return normalise_weights(particles.log_w, w)


# ---------------------------------------------------------------------------------------------
# FastSLAM 2.0


@njit(cache=True, inline="always")
def _proposal_update(proposal, innovation):
    """One measurement's update of the proposal N(mu_x, Sigma_x) (3.36-3.38), a
    :class:`PoseGaussian`, with its :class:`LandmarkInnovation`, in the Kalman form, which
    needs no inverse of Sigma_x and equals (3.37, 3.38) by the matrix inversion lemma:
    K = Sigma_x H_x^T L^-1 with L = H_x Sigma_x H_x^T + Q_j, mu_x <- mu_x + K nu and
    Sigma_x <- Sigma_x - K (Sigma_x H_x^T)^T, where Q_j = H_m Sigma_i H_m^T + Q is the thesis'
    Q of (3.36). Only the upper triangle is formed, so Sigma_x stays symmetric; it lives for
    one step, from R, so rounding cannot accumulate in it as in a landmark's covariance (the
    landmark EKFs use the Joseph form), and :func:`_draw` tolerates a pivot rounded below 0.

    Returns the updated proposal."""
    s00, s01, s02, s11, s12, s22 = proposal.S
    h11, h12, h21, h22 = innovation.measurement.H
    nu_r, nu_phi = innovation.measurement.nu_r, innovation.measurement.nu_phi
    Q00, Q01, Q11 = innovation.Q_j
    # P = Sigma_x H_x^T (3x2)
    p00 = -h11 * s00 - h12 * s01
    p10 = -h11 * s01 - h12 * s11
    p20 = -h11 * s02 - h12 * s12
    p01 = -h21 * s00 - h22 * s01 - s02
    p11 = -h21 * s01 - h22 * s11 - s12
    p21 = -h21 * s02 - h22 * s12 - s22
    i00, i01, i11 = inverse_2x2(
        Symmetric2x2(
            -h11 * p00 - h12 * p10 + Q00,
            -h11 * p01 - h12 * p11 + Q01,
            -h21 * p01 - h22 * p11 - p21 + Q11,
        )
    )
    k00, k01 = p00 * i00 + p01 * i01, p00 * i01 + p01 * i11
    k10, k11 = p10 * i00 + p11 * i01, p10 * i01 + p11 * i11
    k20, k21 = p20 * i00 + p21 * i01, p20 * i01 + p21 * i11
    S = PoseCovariance(
        s00 - (k00 * p00 + k01 * p01),
        s01 - (k00 * p10 + k01 * p11),
        s02 - (k00 * p20 + k01 * p21),
        s11 - (k10 * p10 + k11 * p11),
        s12 - (k10 * p20 + k11 * p21),
        s22 - (k20 * p20 + k21 * p21),
    )
    return PoseGaussian(
        proposal.x + (k00 * nu_r + k01 * nu_phi),
        proposal.y + (k10 * nu_r + k11 * nu_phi),
        wrap_angle_kernel(proposal.theta + k20 * nu_r + k21 * nu_phi),
        S,
    )


@njit(cache=True)
def _fastslam2_proposal_particles(
    particles, motion, u, observations, coefficients, association, outcomes, first, stop
):
    """The proposals and weights of :func:`fastslam2_update` for particles first .. stop - 1,
    without normalising the weights."""
    # the arrays one by one: a helper given the whole set would reference-count all six at
    # every call, inside the loop over the particles
    poses, mu, Sigma = particles.poses, particles.mu, particles.Sigma
    n_landmarks, tally, log_w = particles.n_landmarks, particles.tally, particles.log_w
    proposal_mu, proposal_Sigma = particles.proposal_mu, particles.proposal_Sigma
    ranges, bearings, targets = observations.ranges, observations.bearings, observations.targets
    action, nis, slots = outcomes.action, outcomes.nis, outcomes.slots
    R = motion_noise(motion, u)
    step = MotionStep(motion.code, motion.step_length, u[0], u[1], u[2])
    for k in range(first, stop):
        x, y, theta = motion_mean(poses[k, 0], poses[k, 1], poses[k, 2], step)
        proposal = PoseGaussian(x, y, theta, R)
        n = n_landmarks[k]
        pending = 0
        for j in range(ranges.shape[0]):
            r, phi = ranges[j], bearings[j]
            decision, slot = _resolve_target(
                mu, Sigma, k, n, pending, targets[j], proposal, r, phi, coefficients, association
            )
            nis[k, j] = np.nan
            slots[k, j] = slot
            action[k, j] = decision
            log_p0 = _new_landmark_log_likelihood(r, coefficients, association)
            if decision == NEW_LANDMARK:
                if association.mode == UNKNOWN:
                    pending += 1
                    log_w[k] += log_p0
                continue
            decision, innovation = _weigh(
                mu, Sigma, tally, log_w, k, slot, decision, targets[j] >= 0, proposal, r, phi,
                coefficients, association, log_p0,
            )  # fmt: skip
            action[k, j] = decision
            if decision == UPDATE:
                nis[k, j] = innovation.d2
                proposal = _proposal_update(proposal, innovation)
        _record_proposal(proposal_mu, proposal_Sigma, k, proposal)


@njit(cache=True)
def fastslam2_update(
    particles, motion, u, key, observations, coefficients, association, outcomes, w, n_min
):
    """FastSLAM 2.0 step (3.33-3.40) of every particle, then the weights normalised; the poses
    drawn and the landmarks updated too unless N_eff < ``n_min``, where the caller resamples
    first and then calls :func:`fastslam2_draw`. Returns N_eff (5.5).

    Args as :func:`fastslam1_update`, plus the pending motion u (3,) under the
    :class:`MotionModel` ``motion``, the step's random ``key`` (``estimators._random``) and
    N_min; the proposals are written to ``particles.proposal_mu`` and ``proposal_Sigma``.

    Per particle: the motion prior N(g(x_{t-1}, u), R) (3.33, 3.34) is refined by each
    measurement of a mapped landmark in turn (3.36-3.38, relinearised at the current mean),
    which also multiplies the weight by N(z; h(mu_x, mu_i), L) with
    L = H_x Sigma_x H_x^T + H_m Sigma_i H_m^T + Q (3.40, corrected; Sigma_x = R for the first
    measurement, and the sequential product over the measurements is their joint marginal
    likelihood). The weight depends on x_{t-1} and the map only, not on the pose still to be
    drawn, so the particles are resampled before the draw (Pitt & Shephard's fully adapted
    filter): copies of one particle then draw poses of their own instead of sharing one.
    """
    m = w.shape[0]
    _fastslam2_proposal_particles(
        particles, motion, u, observations, coefficients, association, outcomes, 0, m
    )
    n_eff = normalise_weights(particles.log_w, w)
    if not n_eff < n_min:
        _fastslam2_draw_particles(
            particles, key, observations, coefficients, outcomes.action, outcomes.slots, 0, m
        )
    return n_eff


@njit(cache=True, parallel=True)
def fastslam2_update_parallel(
    particles, motion, u, key, observations, coefficients, association, outcomes, w, n_min,
    bounds,
):  # fmt: skip
    """:func:`fastslam2_update` on numba's threads, chunk by chunk (``bounds`` of
    :func:`chunks`)."""
    for b in prange(bounds.shape[0] - 1):
        _fastslam2_proposal_particles(
            particles, motion, u, observations, coefficients, association, outcomes,
            bounds[b], bounds[b + 1],
        )  # fmt: skip
    n_eff = normalise_weights(particles.log_w, w)
    if not n_eff < n_min:
        for b in prange(bounds.shape[0] - 1):
            _fastslam2_draw_particles(
                particles, key, observations, coefficients, outcomes.action, outcomes.slots,
                bounds[b], bounds[b + 1],
            )  # fmt: skip
    return n_eff


@njit(cache=True)
def _fastslam2_draw_particles(
    particles, key, observations, coefficients, action, slots, first, stop
):
    """:func:`fastslam2_draw` of particles first .. stop - 1."""
    poses, mu, Sigma = particles.poses, particles.mu, particles.Sigma
    n_landmarks, tally = particles.n_landmarks, particles.tally
    proposal_mu, proposal_Sigma = particles.proposal_mu, particles.proposal_Sigma
    ranges, bearings = observations.ranges, observations.bearings
    for k in range(first, stop):
        proposal = PoseGaussian(
            proposal_mu[k, 0], proposal_mu[k, 1], proposal_mu[k, 2],
            PoseCovariance(
                proposal_Sigma[k, 0], proposal_Sigma[k, 1], proposal_Sigma[k, 2],
                proposal_Sigma[k, 3], proposal_Sigma[k, 4], proposal_Sigma[k, 5],
            ),
        )  # fmt: skip
        x, y, theta = _sample(proposal, key, stream_start(k))  # (3.39)
        poses[k, 0], poses[k, 1], poses[k, 2] = x, y, theta
        for j in range(ranges.shape[0]):
            slot = slots[k, j]
            decision = action[k, j]
            r, phi = ranges[j], bearings[j]
            # a landmark new in this step and seen twice in it is updated by the second sight
            if decision == UPDATE or (decision == NEW_LANDMARK and slot < n_landmarks[k]):
                _update_landmark_from(mu, Sigma, k, slot, x, y, theta, r, phi, coefficients)
            elif decision == NEW_LANDMARK or decision == REPLACED:
                _add_landmark(mu, Sigma, tally, k, slot, x, y, theta, r, phi, coefficients)
                if decision == NEW_LANDMARK:
                    n_landmarks[k] += 1


@njit(cache=True)
def fastslam2_draw(particles, key, observations, coefficients, action, slots):
    """The rest of a FastSLAM 2.0 step after :func:`fastslam2_update` and the resampling it left
    to the caller: every particle's pose drawn from its proposal (3.39) on the streams of
    ``key``, then its landmark EKFs updated (3.28-3.30), or initialised, from the drawn pose
    as ``action`` and ``slots`` (M, k) (``association.Outcomes``, of each particle's
    ancestor after resampling) say."""
    _fastslam2_draw_particles(
        particles, key, observations, coefficients, action, slots, 0, action.shape[0]
    )


@njit(cache=True, parallel=True)
def fastslam2_draw_parallel(particles, key, observations, coefficients, action, slots, bounds):
    """:func:`fastslam2_draw` on numba's threads, chunk by chunk (``bounds`` of
    :func:`chunks`)."""
    for b in prange(bounds.shape[0] - 1):
        _fastslam2_draw_particles(
            particles, key, observations, coefficients, action, slots, bounds[b], bounds[b + 1]
        )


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
def pose_mixture(proposal_mu, proposal_Sigma, w):
    """Mean (3,) and covariance (3, 3) of the particles' proposal mixture
    sum_k w_k N(mu_x^[k], Sigma_x^[k]) (M, 3) and (M, 6) (upper triangles): mean
    mu = sum_k w_k mu_x^[k] and covariance sum_k w_k (Sigma_x^[k] + (mu_x^[k] - mu)(mu_x^[k] -
    mu)^T), one compiled call. Headings are averaged as deviations from the most likely
    particle's, as in :func:`weighted_pose`."""
    mean, cov = weighted_pose(proposal_mu, w)
    for k in range(w.shape[0]):
        cov[0, 0] += w[k] * proposal_Sigma[k, 0]
        cov[0, 1] += w[k] * proposal_Sigma[k, 1]
        cov[0, 2] += w[k] * proposal_Sigma[k, 2]
        cov[1, 1] += w[k] * proposal_Sigma[k, 3]
        cov[1, 2] += w[k] * proposal_Sigma[k, 4]
        cov[2, 2] += w[k] * proposal_Sigma[k, 5]
    cov[1, 0], cov[2, 0], cov[2, 1] = cov[0, 1], cov[0, 2], cov[1, 2]
    return mean, cov


@njit(cache=True)
def update_summary(action, nis, w):
    """What an update did with each of its k measurements, over the particles with weights
    w (M,) (before any resampling), from its outputs action, nis (M, k): the weight-averaged
    NIS of the particles that updated a landmark with it (NaN if none did), and whether the
    particles holding more than half the weight rejected it, or started (or re-initialised) a
    landmark with it. Returns (nis (k,), rejected (k,) bool, new_landmark (k,) bool)."""
    k = action.shape[1]
    nis_mass = np.zeros(k)
    updated_mass = np.zeros(k)
    rejected_mass = np.zeros(k)
    new_mass = np.zeros(k)
    for p in range(action.shape[0]):
        for j in range(k):
            if np.isfinite(nis[p, j]):
                updated_mass[j] += w[p]
                nis_mass[j] += w[p] * nis[p, j]
            if action[p, j] == REJECTED:
                rejected_mass[j] += w[p]
            elif action[p, j] == NEW_LANDMARK or action[p, j] == REPLACED:
                new_mass[j] += w[p]
    mean_nis = np.full(k, np.nan)
    for j in range(k):
        if updated_mass[j] > 0.0:
            mean_nis[j] = nis_mass[j] / updated_mass[j]
    return mean_nis, rejected_mass > 0.5, new_mass > 0.5


@njit(cache=True, inline="always")
def _add_weighted_means(mu, n, w, first, stop, out):
    """out (n, 2) += sum_k w_k mu_i^[k] over particles first .. stop - 1."""
    for k in range(first, stop):
        for i in range(n):
            out[i, 0] += w[k] * mu[k, i, 0]
            out[i, 1] += w[k] * mu[k, i, 1]


@njit(cache=True, inline="always")
def _add_weighted_spreads(mu, Sigma, n, w, means, first, stop, out):
    """out (n, 3) += sum_k w_k (Sigma_i^[k] + e e^T), e = mu_i^[k] - means_i, as the entries
    (00, 01, 11), over particles first .. stop - 1."""
    for k in range(first, stop):
        for i in range(n):
            e0 = mu[k, i, 0] - means[i, 0]
            e1 = mu[k, i, 1] - means[i, 1]
            out[i, 0] += w[k] * (Sigma[k, i, 0, 0] + e0 * e0)
            out[i, 1] += w[k] * (Sigma[k, i, 0, 1] + e0 * e1)
            out[i, 2] += w[k] * (Sigma[k, i, 1, 1] + e1 * e1)


@njit(cache=True, inline="always")
def _symmetric(entries):
    """(n, 2, 2) from the entries (00, 01, 11) (n, 3)."""
    out = np.empty((entries.shape[0], 2, 2))
    for i in range(entries.shape[0]):
        out[i, 0, 0] = entries[i, 0]
        out[i, 0, 1] = out[i, 1, 0] = entries[i, 1]
        out[i, 1, 1] = entries[i, 2]
    return out


@njit(cache=True)
def landmark_mixture(mu, Sigma, n, w):
    """Moment-matched Gaussian of each landmark's mixture over the particles, for landmarks that
    correspond across particles (``known``/``gated`` association): mean sum_k w_k mu_i^[k] (n, 2)
    and covariance sum_k w_k (Sigma_i^[k] + (mu_i^[k] - mean)(mu_i^[k] - mean)^T) (n, 2, 2)."""
    means = np.zeros((n, 2))
    _add_weighted_means(mu, n, w, 0, mu.shape[0], means)
    spreads = np.zeros((n, 3))
    _add_weighted_spreads(mu, Sigma, n, w, means, 0, mu.shape[0], spreads)
    return means, _symmetric(spreads)


@njit(cache=True, parallel=True)
def landmark_mixture_parallel(mu, Sigma, n, w, bounds):
    """:func:`landmark_mixture` on numba's threads: one partial sum per chunk of particles
    (``bounds`` of :func:`chunks`), added up in chunk order, so the same bits on any number of
    threads. Each thread reads the particles it updates, which stay in its cache (the serial
    sum on one thread cost the next update's other thread about a third of its time)."""
    count = bounds.shape[0] - 1
    partial_means = np.zeros((count, n, 2))
    for b in prange(count):
        _add_weighted_means(mu, n, w, bounds[b], bounds[b + 1], partial_means[b])
    means = np.zeros((n, 2))
    for b in range(count):
        means += partial_means[b]
    partial_spreads = np.zeros((count, n, 3))
    for b in prange(count):
        _add_weighted_spreads(mu, Sigma, n, w, means, bounds[b], bounds[b + 1], partial_spreads[b])
    spreads = np.zeros((n, 3))
    for b in range(count):
        spreads += partial_spreads[b]
    return means, _symmetric(spreads)


# the landmarks from which a map's placement is a rigid displacement (a rotation to fit)
MIN_PLACED_LANDMARKS = 2

# the standard errors of a shown placement covariance's Monte Carlo estimate that the kept
# cover leaves out (``place_map``): the calibration of docs/estimators.md ("The map's placement":
# 0 keeps the largest estimate's noise, 1 leaves too little on gutmann)
COVER_STANDARD_ERRORS = 0.5


@njit(cache=True)
def map_placement(mu, n, w, means):
    """Where each particle's map lies as a whole, for landmarks that correspond across particles
    (``known``/``gated``): the rigid displacement (d_x, d_y, d_theta) that carries the mixture
    map sum_k w_k mu_i^[k] onto particle k's landmarks mu_i^[k] (M, C, 2), i < n (least squares:
    the centroids' offset and the Procrustes rotation about the centroid), and the weighted
    covariance (3, 3) of those displacements over the weights w (M,); ``means`` (n, 2) the
    mixture map (:func:`landmark_mixture`). Returns (the mixture map's centroid (2,), the
    covariance). One pass over the particles, accumulating the displacements' first and second
    moments."""
    c_x, c_y = 0.0, 0.0
    for i in range(n):
        c_x += means[i, 0]
        c_y += means[i, 1]
    c_x, c_y = c_x / n, c_y / n
    first = np.zeros(3)
    second = np.zeros((3, 3))
    d = np.zeros(3)
    for k in range(w.shape[0]):
        k_x, k_y = 0.0, 0.0
        for i in range(n):
            k_x += mu[k, i, 0]
            k_y += mu[k, i, 1]
        k_x, k_y = k_x / n, k_y / n
        cross, dot = 0.0, 0.0
        for i in range(n):
            a_x, a_y = means[i, 0] - c_x, means[i, 1] - c_y
            b_x, b_y = mu[k, i, 0] - k_x, mu[k, i, 1] - k_y
            cross += a_x * b_y - a_y * b_x
            dot += a_x * b_x + a_y * b_y
        d[0], d[1] = k_x - c_x, k_y - c_y
        d[2] = math.atan2(cross, dot) if cross != 0.0 or dot != 0.0 else 0.0
        for a in range(3):
            first[a] += w[k] * d[a]
            for b in range(a, 3):
                second[a, b] += w[k] * d[a] * d[b]
    cov = np.empty((3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[a, b] = cov[b, a] = second[a, b] - first[a] * first[b]
    return np.array([c_x, c_y]), cov


@njit(cache=True, inline="always")
def _is_positive_semidefinite(S):
    """Whether the symmetric S (3, 3) is positive semidefinite: every principal minor >= 0."""
    s00, s01, s02, s11, s12, s22 = S[0, 0], S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 2]
    if s00 < 0.0 or s11 < 0.0 or s22 < 0.0:
        return False
    if s00 * s11 < s01 * s01 or s00 * s22 < s02 * s02 or s11 * s22 < s12 * s12:
        return False
    det = (
        s00 * (s11 * s22 - s12 * s12)
        - s01 * (s01 * s22 - s12 * s02)
        + s02 * (s01 * s12 - s11 * s02)
    )
    return det >= 0.0


@njit(cache=True, inline="always")
def _positive_part(S):
    """The positive semidefinite part (3, 3) of a symmetric S (3, 3): its negative eigenvalues
    dropped (S itself where it has none, without the eigendecomposition)."""
    if _is_positive_semidefinite(S):
        return S
    values, vectors = np.linalg.eigh(S)
    out = np.zeros((3, 3))
    for j in range(3):
        if values[j] > 0.0:
            out += values[j] * np.outer(vectors[:, j], vectors[:, j])
    return out


@njit(cache=True)
def place_map(mu, n, w, means, anchor):
    """One step of ``FastSlam``'s placement tracking, one compiled call: the centroid (2,) and
    covariance P (3, 3) of :func:`map_placement`; the kept covariance A' (``anchor`` A); and
    the part of it the particles no longer show, (A' - P)_+ ((.)_+ the positive semidefinite
    part).

    A' = A + (P_s - A)_+ is the smallest growth of A that covers every placement shown, each
    taken at P_s = (1 - z sqrt(2 / N_eff)) P (N_eff = 1 / sum_k w_k^2, z =
    ``COVER_STANDARD_ERRORS``): P less z standard errors of a covariance estimated from N_eff
    samples, so that the cover does not keep the Monte Carlo noise of its largest estimates.
    A map of one landmark has no rotation to fit (d_theta = 0) and its translation is that
    landmark's, not a map's: the cover starts at ``MIN_PLACED_LANDMARKS`` (A' = A = 0
    before)."""
    centroid, placement = map_placement(mu, n, w, means)
    if n < MIN_PLACED_LANDMARKS:
        return centroid, placement, anchor, np.zeros((3, 3))
    square_sum = 0.0
    for k in range(w.shape[0]):
        square_sum += w[k] * w[k]
    shown = placement * max(0.0, 1.0 - COVER_STANDARD_ERRORS * math.sqrt(2.0 * square_sum))
    if not _is_positive_semidefinite(anchor - shown):
        anchor = anchor + _positive_part(shown - anchor)
    return centroid, placement, anchor, _positive_part(anchor - placement)


@njit(cache=True)
def add_placement(cov, placement, x, y, centroid):
    """cov (3, 3) += J P J^T, in place: a covariance P (3, 3) of the map's rigid displacement
    (d_x, d_y, d_theta) about its ``centroid`` (2,) carried to the pose at (x, y), which the
    displacement moves by J = [[1, 0, -(y - c_y)], [0, 1, x - c_x], [0, 0, 1]]."""
    a, b = -(y - centroid[1]), x - centroid[0]  # J[0, 2], J[1, 2]
    # rows of J P
    r00 = placement[0, 0] + a * placement[2, 0]
    r01 = placement[0, 1] + a * placement[2, 1]
    r02 = placement[0, 2] + a * placement[2, 2]
    r11 = placement[1, 1] + b * placement[2, 1]
    r12 = placement[1, 2] + b * placement[2, 2]
    cov[0, 0] += r00 + r02 * a
    cov[0, 1] += r01 + r02 * b
    cov[1, 1] += r11 + r12 * b
    cov[0, 2] += r02
    cov[1, 2] += r12
    cov[2, 2] += placement[2, 2]
    cov[1, 0], cov[2, 0], cov[2, 1] = cov[0, 1], cov[0, 2], cov[1, 2]
