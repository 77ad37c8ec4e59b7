"""What a pan plan is expected to teach the estimator: the EKF's covariance after the camera
frames of the next step(s), predicted for many candidate plans at once (numpy over candidates,
frames and landmarks, no Python loop over any of them).

The belief is the joint Gaussian N(mu, Sigma) over the pose and the map (the EKF's own, or for
an estimator without one the block-diagonal Gaussian of its ``SlamEstimate``). A plan gives
the head pan at each future camera frame; a mapped landmark is expected in view in a frame
when its predicted bearing lies within half the field of view of the camera axis and its range
within ``sensor.max_range``, and is then detected with ``sensor.detection_probability`` p.
Expected information is added in information form, every frame's measurement linearised at
the predicted pose (EKF-SLAM's H and Q of (3.17), 4.7-4.8 corrected) and weighted by p:

    Sigma+ = (Sigma-^-1 + sum_i w_i H_i^T Q_i^-1 H_i)^-1 = (I + Sigma- J)^-1 Sigma-,

with w_i = p times the (discounted) number of frames landmark i is in view, and Sigma- the
prediction with the step's expected odometry. For one frame of one landmark with p = 1 this is
exactly the EKF's own update (sequential EKF updates relinearise after each measurement, so
several frames differ from it to second order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators import Estimator, SlamEstimate
from estimators import models as estimator_models
from slam_env.active.config import MeasurementModel
from slam_env.active.rewards import LANDMARK_FLOOR, POSE_FLOOR
from slam_env.se2 import wrap_angles

CRITERIA = ("position", "map", "pose_logdet", "entropy", "information")
"""What a plan is scored by. The expected value of the reward term of the same meaning
(``slam_env.active.rewards``): ``position`` tr P_xy (A-optimal), ``pose_logdet`` log det of the
pose covariance (D-optimal), ``entropy`` the block-diagonal entropy of pose and map. And two
without a reward term: ``map``, tr P_xy plus every landmark's trace (A-optimal on every
position the belief holds); ``information``, the mutual information of the expected
measurements and the joint state, 0.5 log det(I + Sigma- J) (the joint entropy reduction,
cross-covariances included)."""

_POSE_FLOOR_VARIANCES = np.square(POSE_FLOOR)


@dataclass(frozen=True)
class Belief:
    """The joint Gaussian the planners reason with.

    Attributes:
        mean: (3 + 2 n,) mu: pose (x, y, theta), then landmark i at 3 + 2 i, 4 + 2 i [m].
        covariance: (3 + 2 n, 3 + 2 n) Sigma.
        landmark_ids: (n,) the landmarks' labels.
    """

    mean: np.ndarray
    covariance: np.ndarray
    landmark_ids: np.ndarray

    @property
    def landmarks(self) -> np.ndarray:
        """(n, 2) landmark positions [m]."""
        return self.mean[3:].reshape(-1, 2)

    @classmethod
    def of(cls, estimator: Estimator, estimate: SlamEstimate) -> Belief:
        """The estimator's joint Gaussian where it has one (``mean`` and ``covariance``, as
        EKF-SLAM), else the block-diagonal Gaussian of ``estimate``."""
        mean = getattr(estimator, "mean", None)
        covariance = getattr(estimator, "covariance", None)
        n = estimate.landmark_ids.shape[0]
        if isinstance(mean, np.ndarray) and isinstance(covariance, np.ndarray):
            if mean.shape == (3 + 2 * n,):
                return cls(mean, covariance, estimate.landmark_ids)
        dim = 3 + 2 * n
        covariance = np.zeros((dim, dim))
        covariance[:3, :3] = estimate.pose_cov
        index = 3 + 2 * np.arange(n)
        for row in range(2):
            for column in range(2):
                covariance[index + row, index + column] = estimate.landmark_covs[:, row, column]
        mean = np.concatenate((estimate.pose, estimate.landmarks.ravel()))
        return cls(mean, covariance, estimate.landmark_ids)


def predict(
    belief: Belief, odometry: np.ndarray, estimator: Estimator
) -> tuple[np.ndarray, np.ndarray]:
    """(mu-, Sigma-) after the motion ``odometry`` (3,) with the estimator's motion model and
    noise (3.15, 3.16; unchanged for an estimator without a ``motion_config``)."""
    mean, covariance = belief.mean.copy(), belief.covariance.copy()
    motion = getattr(estimator, "motion_config", None)
    if motion is None:
        return mean, covariance
    pose = mean[:3]
    if motion.model == "odometry":
        G, V = estimator_models.odometry_jacobians(pose, odometry)
        R = V @ estimator_models.odometry_noise(odometry, motion.coefficients) @ V.T
        mean[:3] = estimator_models.odometry_motion(pose, odometry)
    else:
        G = estimator_models.move_forward_jacobian(pose, motion.step_length)
        R = np.diag(motion.coefficients)
        mean[:3] = estimator_models.move_forward_motion(pose, motion.step_length)
    covariance[:3, :] = G @ covariance[:3, :]
    covariance[:, :3] = covariance[:, :3] @ G.T
    covariance[:3, :3] += R
    return mean, covariance


def information_matrices(
    mean: np.ndarray, model: MeasurementModel
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A (n, D, D) = H_i^T Q_i^-1 H_i of one measurement of each landmark at the pose of
    ``mean``, ranges (n,) [m], bearings (n,) [rad] in the robot frame)."""
    dim = mean.shape[0]
    n = (dim - 3) // 2
    x, y, theta = mean[:3]
    delta = mean[3:].reshape(n, 2) - (x, y)
    q = np.maximum(np.einsum("ij,ij->i", delta, delta), 1e-12)
    ranges = np.sqrt(q)
    bearings = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - theta)
    # H_m (4.7) and H_x = [-H_m, (0, -1)] (4.8), corrected
    H = np.zeros((n, 2, dim))
    h11, h12 = delta[:, 0] / ranges, delta[:, 1] / ranges
    h21, h22 = -delta[:, 1] / q, delta[:, 0] / q
    rows = np.arange(n)
    H[:, 0, 0], H[:, 0, 1] = -h11, -h12
    H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = -h21, -h22, -1.0
    H[rows, 0, 3 + 2 * rows], H[rows, 0, 4 + 2 * rows] = h11, h12
    H[rows, 1, 3 + 2 * rows], H[rows, 1, 4 + 2 * rows] = h21, h22
    var_r, var_phi = model.variances(ranges)
    inverse_q = np.stack((1.0 / var_r, np.full(n, 1.0 / var_phi)), axis=1)
    A = np.einsum("nkd,nk,nke->nde", H, inverse_q, H)
    return A, ranges, bearings


def frames_in_view(
    poses: np.ndarray,
    pans: np.ndarray,
    landmarks: np.ndarray,
    half_fov: float,
    max_range: float,
) -> np.ndarray:
    """(C, F, n) bool: landmark i in view at frame f of plan c, the robot at ``poses`` (F, 3)
    and the head at ``pans`` (C, F) [rad]."""
    delta = landmarks[None, :, :] - poses[:, None, :2]
    bearings = np.arctan2(delta[..., 1], delta[..., 0]) - poses[:, 2:3]
    in_range = np.einsum("fnk,fnk->fn", delta, delta) <= max_range * max_range
    off_axis = np.abs(wrap_angles(bearings[None, :, :] - pans[:, :, None]))
    return (off_axis <= half_fov) & in_range[None]


def posterior_covariances(
    covariance: np.ndarray, information: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(Sigma+ (C, D, D), mutual information (C,) [nats]) for J_c = sum_i weights[c, i] A_i,
    with ``information`` A (n, D, D) and ``weights`` (C, n): Sigma+ = (I + Sigma- J_c)^-1 Sigma-
    and 0.5 log det(I + Sigma- J_c)."""
    J = np.einsum("cn,nde->cde", weights, information)
    dim = covariance.shape[0]
    system = np.eye(dim) + covariance[None] @ J
    after = np.linalg.solve(system, np.broadcast_to(covariance, system.shape))
    return after, 0.5 * np.linalg.slogdet(system)[1]


def scores(
    criterion: str, before: np.ndarray, after: np.ndarray, landmark_count: int
) -> np.ndarray:
    """(C,) the expected gain of each plan by ``criterion`` from the covariance ``before``
    (D, D) (the belief now, before the step's prediction) to ``after`` (C, D, D), as the
    reward term of that name measures it."""
    if criterion == "position":
        return before[0, 0] + before[1, 1] - after[:, 0, 0] - after[:, 1, 1]
    if criterion == "map":
        positions = np.r_[0, 1, 3 : before.shape[0]]
        return before[positions, positions].sum() - after[:, positions, positions].sum(axis=1)
    pose_now = np.linalg.slogdet(before[:3, :3] + np.diag(_POSE_FLOOR_VARIANCES))[1]
    pose_after = np.linalg.slogdet(after[:, :3, :3] + np.diag(_POSE_FLOOR_VARIANCES))[1]
    if criterion == "pose_logdet":
        return pose_now - pose_after
    gain = 0.5 * (pose_now - pose_after)
    if landmark_count:
        rows = 3 + 2 * np.arange(landmark_count)[:, None] + np.arange(2)  # (n, 2) state rows
        floor = np.eye(2) * LANDMARK_FLOOR**2
        now = before[rows[:, :, None], rows[:, None, :]] + floor
        later = after[:, rows[:, :, None], rows[:, None, :]] + floor
        gain = gain + 0.5 * (
            np.linalg.slogdet(now)[1].sum() - np.linalg.slogdet(later)[1].sum(axis=1)
        )
    return gain
