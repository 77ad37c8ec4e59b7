"""Landmark SLAM as a factor graph on GTSAM: what ``isam2`` and ``smoother`` share.

The variables are the robot poses x_0 .. x_{T-1}, one per step (x_0 fixed at the origin of the
map frame, thesis 2.1), and one position m_j per landmark. The factors carry the filters' own
models and noise (``estimators.config``), so that the graph's optimum is the optimum of the
problem the filters approximate:

* an **odometry factor** between x_{t-1} and x_t per motion step: the measured motion u_t as a
  ``BetweenFactorPose2``, with the filters' odometry noise M (``models.odometry_variances_kernel``:
  sigma_dx = sigma_dy, independent of sigma_dtheta, in the frame of x_{t-1}; the error is
  GTSAM's Pose2 Logmap of u_t^-1 (x_{t-1}^-1 x_t), whose translation part has the same
  isotropic covariance in either end's frame). The move-forward model's factor is the constant
  step (d, 0, 0) with R (5.2). A step without motion has zero odometry noise, an infinitely
  stiff factor: each sigma is floored at :data:`MOTION_SIGMA_FLOOR`;
* a **measurement factor** between x_t and m_j (``BearingRangeFactor2D``): z = (phi, r) with
  Q (5.4), sigma_phi constant and sigma_r^2 = a r_hat^2 + b r_hat + c at the **predicted** range
  r_hat = |m_j - x_t| (as the filters evaluate it), held constant while the graph is solved and
  re-evaluated at the solution (:func:`range_sigmas`). The n measurements of one landmark at
  one step share x_t, m_j and so Q: their squared whitened errors sum to n times that of their
  mean plus a constant, so they make one factor with the mean measurement and sigma / sqrt(n),
  the same least-squares problem with fewer factors (on a gutmann run 12,137 factors for
  48,517 measurements).

Everything here is vectorised over measurements or built once per factor; the estimators keep
the bookkeeping (:class:`MeasurementLog`) and decide when to solve.
"""

from __future__ import annotations

import math

import gtsam  # the optional extra slam-env[gtsam]: only the factor-graph estimators import it
import numpy as np
import scipy.linalg
import scipy.sparse

from estimators import _ekf_kernels
from estimators._linalg import block_tridiagonal_inverse_diagonal
from estimators.config import GraphParameters, MotionConfig
from estimators.models import (
    inverse_measurement_jacobians,
    measurement_variances_kernel,
    odometry_variances_kernel,
    wrap_angles,
)

MOTION_SIGMA_FLOOR = 1e-4
"""[m, rad] the least standard deviation of each component of an odometry factor: a tenth of a
millimetre, far below the noise of any step the robot actually takes."""
MIN_RANGE = 1e-3
"""[m] detections closer than this are not used: a landmark on the robot has no bearing (the
filters skip such a measurement too)."""
HUBER_THRESHOLD = 1.345
"""The Huber loss of robust measurement factors turns linear beyond this whitened error (95%
efficiency on Gaussian errors)."""
ORIGIN = gtsam.Pose2(0.0, 0.0, 0.0)
ORIGIN_SIGMA = 1e-6
"""[m, rad] the prior on x_0 where it cannot be a hard constraint (:func:`origin_factor`)."""


def pose_key(step: int) -> int:
    """The GTSAM key of x_step."""
    return gtsam.symbol("x", step)


def landmark_key(index: int) -> int:
    """The GTSAM key of landmark variable ``index``."""
    return gtsam.symbol("l", index)


def origin_factor(exact: bool = True) -> gtsam.NonlinearFactor:
    """x_0 at the origin of the map frame: a hard constraint (``exact``), or a prior with
    standard deviations :data:`ORIGIN_SIGMA` (iSAM2 computes marginals in information form,
    which a zero-variance x_0 makes singular wherever re-elimination moves it up the tree)."""
    if exact:
        return gtsam.NonlinearEqualityPose2(pose_key(0), ORIGIN)
    return gtsam.PriorFactorPose2(
        pose_key(0), ORIGIN, gtsam.noiseModel.Isotropic.Sigma(3, ORIGIN_SIGMA)
    )


def motion_factor(
    config: MotionConfig,
    step: int,
    odometry: np.ndarray,
    extra_variance: np.ndarray | None = None,
    floor: float = MOTION_SIGMA_FLOOR,
) -> gtsam.NonlinearFactor:
    """The odometry factor between x_{step-1} and x_step for the measured ``odometry`` (3,)
    (dx, dy, dtheta), its noise widened by the step's validated ``extra_variance`` (3,) or
    None (``MotionConfig.for_step``), sigmas floored at ``floor`` [m, rad]."""
    coefficients = config.for_step(extra_variance)
    if config.model == "odometry":
        u_x, u_y, u_theta = odometry.tolist()
        variances = odometry_variances_kernel(u_x, u_y, u_theta, coefficients)
    else:
        u_x, u_y, u_theta = config.step_length, 0.0, 0.0
        variances = coefficients.tolist()
    sigmas = np.array([max(math.sqrt(variance), floor) for variance in variances])
    return gtsam.BetweenFactorPose2(
        pose_key(step - 1),
        pose_key(step),
        gtsam.Pose2(u_x, u_y, u_theta),
        gtsam.noiseModel.Diagonal.Sigmas(sigmas),
    )


def range_sigmas(predicted: np.ndarray | float, coefficients: np.ndarray) -> np.ndarray | float:
    """sigma_r [m] at the predicted ranges ``predicted`` (n,) (or one range) from Q's
    ``coefficients`` (4,)."""
    variances, _ = measurement_variances_kernel(predicted, coefficients)
    return np.sqrt(variances)


def bearing_sigma(coefficients: np.ndarray) -> float:
    """sigma_phi [rad] from Q's ``coefficients`` (4,)."""
    return math.sqrt(coefficients[3])


def measurement_factor(
    step: int,
    landmark: int,
    bearing: float,
    distance: float,
    sigma_phi: float,
    sigma_r: float,
    robust: bool = False,
) -> gtsam.NonlinearFactor:
    """The bearing-range factor of x_step and the landmark with key ``landmark``: measured
    z = (``bearing`` [rad], ``distance`` [m]) with standard deviations (sigma_phi, sigma_r);
    ``robust`` wraps the noise in a Huber loss (for a first solve from a poor start, where a
    misidentified detection must not drag the map)."""
    noise = gtsam.noiseModel.Diagonal.Sigmas(np.array([sigma_phi, sigma_r]))
    if robust:
        huber = gtsam.noiseModel.mEstimator.Huber.Create(HUBER_THRESHOLD)
        noise = gtsam.noiseModel.Robust.Create(huber, noise)
    return gtsam.BearingRangeFactor2D(
        pose_key(step), landmark, gtsam.Rot2(bearing), float(distance), noise
    )


def predicted(
    poses: np.ndarray, landmarks: np.ndarray, ranges: np.ndarray, bearings: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """h(x, m) against the measurements, row by row: poses (n, 3), landmarks (n, 2), measured
    ranges and bearings (n,). Returns (r_hat (n,), nu_r = r - r_hat, nu_phi = wrapped
    phi - phi_hat)."""
    delta = landmarks - poses[:, :2]
    r_hat = np.hypot(delta[:, 0], delta[:, 1])
    phi_hat = np.arctan2(delta[:, 1], delta[:, 0]) - poses[:, 2]
    return r_hat, ranges - r_hat, wrap_angles(bearings - phi_hat)


def squared_distances(
    nu_r: np.ndarray, nu_phi: np.ndarray, r_hat: np.ndarray, coefficients: np.ndarray
) -> np.ndarray:
    """(n,) nu^T Q^-1 nu of residuals (nu_r, nu_phi) (n,) with Q at the predicted ranges."""
    return (nu_r / range_sigmas(r_hat, coefficients)) ** 2 + nu_phi**2 / coefficients[3]


def projections(poses: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> np.ndarray:
    """(n, 2) the landmark positions that measurements (r, phi) (n,) put at seen from poses
    (n, 3): the inverse measurement model."""
    angle = poses[:, 2] + bearings
    return poses[:, :2] + ranges[:, None] * np.column_stack((np.cos(angle), np.sin(angle)))


def new_landmark(
    pose: np.ndarray, pose_cov: np.ndarray, distance: float, bearing: float, coefficients
) -> tuple[np.ndarray, np.ndarray]:
    """A landmark started from one measurement z = (``distance``, ``bearing``) seen from
    ``pose`` (3,) with covariance ``pose_cov`` (3, 3): its position (2,) and covariance
    J_x Sigma_x J_x^T + J_z Q J_z^T (2, 2), Q at the measured range."""
    z = np.array([distance, bearing])
    J_x, J_z = inverse_measurement_jacobians(pose, z)
    Q = np.diag([range_sigmas(z[:1], coefficients)[0] ** 2, coefficients[3]])
    position = projections(pose[None], z[:1], z[1:])[0]
    return position, J_x @ pose_cov @ J_x.T + J_z @ Q @ J_z.T


def mean_measurements(
    groups: np.ndarray, ranges: np.ndarray, bearings: np.ndarray, count: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per group of measurements (``groups`` (n,) int64 in [0, count)): the number of members
    (count,), their mean range and their mean bearing (count,), the bearings averaged as
    deviations from the group's first member (so that a group straddling +-pi averages right);
    NaN means for an empty group."""
    members = np.bincount(groups, minlength=count)
    present, first = np.unique(groups, return_index=True)
    reference = np.zeros(count)
    reference[present] = bearings[first]
    deviation = wrap_angles(bearings - reference[groups])
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_range = np.bincount(groups, ranges, minlength=count) / members
        mean_deviation = np.bincount(groups, deviation, minlength=count) / members
    return members, mean_range, wrap_angles(reference + mean_deviation)


class PoseBelief:
    """The current pose and its covariance between solves: the last solve's x_t and its
    marginal, composed with the odometry since by the filters' prediction (3.15, 3.16)."""

    def __init__(self, parameters: GraphParameters) -> None:
        self._motion = parameters.motion_config
        self.pose = np.zeros(3)
        self.cov = np.zeros((3, 3))

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        _ekf_kernels.predict(self.pose, self.cov, 3, self._motion, odometry, extra_variance)

    def set(self, pose: np.ndarray, cov: np.ndarray) -> None:
        self.pose = np.array(pose, dtype=np.float64)
        self.cov = 0.5 * (cov + cov.T)


POSE_DIM, POINT_DIM = 3, 2
BAND = 2 * POSE_DIM - 1
"""The half bandwidth of the poses' information matrix: odometry links x_t to x_{t+1} only."""


def marginal_covariances(
    graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, steps: int, landmarks: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """The marginal covariances of every pose (steps, 3, 3) (x_0, fixed, zero) and of the
    landmarks with keys ``landmarks`` (k, 2, 2), in GTSAM's tangent spaces at ``values``, for
    ``graph`` without its x_0 constraint (x_0 fixed: its columns are left out).

    Exactly what ``gtsam.Marginals`` computes, at a fraction of the cost of asking it pose by
    pose: with the whitened Jacobian J at ``values``, the information matrix
    Lambda = J^T J = [[A, B], [B^T, C]] has a block-tridiagonal A over the poses (odometry links
    neighbours only) and few landmark columns, so Sigma_mm = S^-1 with the Schur complement
    S = C - B^T A^-1 B, and each pose's block Sigma_ii = (A^-1)_ii + W_i S^-1 W_i^T with
    W = A^-1 B (a banded solve) and (A^-1)_ii from the block-tridiagonal recursion."""
    rows, columns, entries = graph.linearize(values).sparseJacobian_()
    # GTSAM numbers the columns by key order (landmarks 'l' before poses 'x'), 1-based
    keys = sorted(landmarks) + [pose_key(step) for step in range(steps)]
    width = {key: POINT_DIM for key in landmarks}
    ends = np.cumsum([width.get(key, POSE_DIM) for key in keys])
    offsets = dict(zip([*keys, None], [0, *ends.tolist()], strict=True))
    columns = columns.astype(np.int64) - 1
    jacobian = columns < offsets[None]  # the last column holds the right-hand side
    J = scipy.sparse.csr_matrix(
        (entries[jacobian], (rows[jacobian].astype(np.int64) - 1, columns[jacobian])),
        shape=(int(rows.max()), offsets[None]),
    )
    information = (J.T @ J).tocsc()
    mapped = offsets[pose_key(0)]
    first_pose = mapped + POSE_DIM  # x_0 left out
    n = POSE_DIM * (steps - 1)
    A = information[first_pose : first_pose + n, first_pose : first_pose + n]
    B = information[first_pose : first_pose + n, :mapped].toarray()
    C = information[:mapped, :mapped].toarray()
    pose_covs = np.zeros((steps, POSE_DIM, POSE_DIM))
    if n == 0:  # x_0 alone
        S_inverse = np.linalg.inv(C)
    else:
        diagonals = [A.diagonal(k) for k in range(BAND + 1)]
        banded = np.zeros((BAND + 1, n))
        for k, diagonal in enumerate(diagonals):
            banded[BAND - k, k:] = diagonal
        W = scipy.linalg.solveh_banded(banded, B)
        S_inverse = np.linalg.inv(C - B.T @ W)
        W_blocks = W.reshape(steps - 1, POSE_DIM, -1)
        pose_covs[1:] = _block_tridiagonal_inverse(diagonals, steps - 1) + (
            W_blocks @ S_inverse
        ) @ np.swapaxes(W_blocks, 1, 2)
    position = [offsets[key] for key in landmarks]
    landmark_covs = np.array(
        [S_inverse[o : o + POINT_DIM, o : o + POINT_DIM] for o in position]
    ).reshape(-1, POINT_DIM, POINT_DIM)
    return pose_covs, landmark_covs


def _block_tridiagonal_inverse(diagonals: list[np.ndarray], blocks: int) -> np.ndarray:
    """(A^-1)_ii (blocks, 3, 3) of the poses' block-tridiagonal A given by its ``diagonals``
    (A.diagonal(k) for k = 0 .. BAND)."""
    first = POSE_DIM * np.arange(blocks)
    D = np.empty((blocks, POSE_DIM, POSE_DIM))  # A[i, i]
    E = np.empty((blocks - 1, POSE_DIM, POSE_DIM))  # A[i, i + 1]
    for a in range(POSE_DIM):
        for b in range(POSE_DIM):
            D[:, a, b] = diagonals[abs(b - a)][first + min(a, b)]
            E[:, a, b] = diagonals[POSE_DIM + b - a][first[:-1] + a]
    return block_tridiagonal_inverse_diagonal(D, E)


def pose_array(pose: gtsam.Pose2) -> np.ndarray:
    return np.array([pose.x(), pose.y(), pose.theta()])


def symmetric(covariance: np.ndarray) -> np.ndarray:
    """A marginal covariance made exactly symmetric (GTSAM's are to rounding)."""
    covariance = np.asarray(covariance, dtype=np.float64)
    return 0.5 * (covariance + np.swapaxes(covariance, -1, -2))


class MeasurementLog:
    """Every measurement a factor graph used, in arrays that grow by doubling: its step, the
    map slot of its landmark, z = (r, phi), and its group (the measurements of one slot at one
    step, which make one factor); per group its step and slot."""

    def __init__(self) -> None:
        self.size = 0
        self.groups = 0
        self._rows = np.empty((64, 5))  # step, slot, range, bearing, group
        self._group_rows = np.empty((64, 2), dtype=np.int64)  # step, slot

    def add(self, step: int, slots: np.ndarray, ranges: np.ndarray, bearings: np.ndarray) -> None:
        """One step's measurements of the landmarks ``slots`` (k,) int64."""
        k = slots.size
        if k == 0:
            return
        unique, group = np.unique(slots, return_inverse=True)
        while self.size + k > self._rows.shape[0]:
            self._rows = np.concatenate((self._rows, np.empty_like(self._rows)))
        while self.groups + unique.size > self._group_rows.shape[0]:
            self._group_rows = np.concatenate((self._group_rows, np.empty_like(self._group_rows)))
        rows = self._rows[self.size : self.size + k]
        rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3] = step, slots, ranges, bearings
        rows[:, 4] = self.groups + group
        self._group_rows[self.groups : self.groups + unique.size, 0] = step
        self._group_rows[self.groups : self.groups + unique.size, 1] = unique
        self.size += k
        self.groups += unique.size

    @property
    def steps(self) -> np.ndarray:
        return self._rows[: self.size, 0].astype(np.int64)

    @property
    def slots(self) -> np.ndarray:
        return self._rows[: self.size, 1].astype(np.int64)

    @property
    def ranges(self) -> np.ndarray:
        return self._rows[: self.size, 2]

    @property
    def bearings(self) -> np.ndarray:
        return self._rows[: self.size, 3]

    @property
    def group(self) -> np.ndarray:
        return self._rows[: self.size, 4].astype(np.int64)

    @property
    def group_steps(self) -> np.ndarray:
        return self._group_rows[: self.groups, 0]

    @property
    def group_slots(self) -> np.ndarray:
        return self._group_rows[: self.groups, 1]
