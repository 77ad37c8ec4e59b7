"""EKF-SLAM (thesis 3.1): one Gaussian N(mu, Sigma) over the joint state
y = (x, y, theta, m_1x, m_1y, ..., m_Nx, m_Ny), landmarks appended on first sight with the
inverse measurement model, Joseph-form updates. The steps run in compiled kernels
(``estimators._ekf_kernels``) that keep EKF-SLAM's O(N^2) cost per measurement and O(N) per
prediction.
"""

from __future__ import annotations

import numpy as np

from estimators import _ekf_kernels, validation
from estimators.association import NEW_LANDMARK, REJECTED, REPLACED
from estimators.base import Measurements, SlamEstimate, UpdateDiagnostics
from estimators.config import AssociationConfig, LandmarkLabels, MeasurementConfig, MotionConfig
from estimators.errors import MeasurementError
from estimators.registry import register

DEFAULTS = dict(
    association="gated",
    motion_model="odometry",
    motion_noise=0.1,
    turn_noise=0.1,
    drift_noise=0.1,
    heading_noise=0.05,
    step_length=0.01,
    range_noise=0.15,
    bearing_noise=0.05,
    min_range_noise=0.01,
    noise_reading="std",
    gate_probability=0.99,
    new_landmark_probability=0.99999,
    replace_after=3,
)


def check_measurements(measurements) -> Measurements:
    if not isinstance(measurements, Measurements):
        raise MeasurementError(
            f"measurements: expected estimators.Measurements, got {type(measurements).__name__}"
        )
    return measurements


@register("ekf")
class EkfSlam:
    """EKF-SLAM over the joint robot-and-map state (thesis 3.1, eqs. 3.15-3.19).

    Prediction (3.15, 3.16): mu_x <- g(u, mu_x), Sigma <- G Sigma G^T + R with G the motion
    Jacobian on the robot block (identity on the map) and R = V M V^T (odometry model) or R of
    (5.2) (move-forward model). Update, per measurement z = (r, phi) of landmark i:
    K = Sigma H^T (H Sigma H^T + Q)^-1 (3.17), mu <- mu + K (z - h(mu)) (3.18) and the Joseph
    form Sigma <- (I - K H) Sigma (I - K H)^T + K Q K^T instead of (3.19), with
    H = [H_x, 0, H_m, 0] (4.7, 4.8 corrected).

    Args (all keyword; see ``docs/estimators.md`` for the mapping to the thesis' tables):
        association: ``"known"``, ``"gated"`` (default) or ``"unknown"``
            (``estimators.association``).
        motion_model: ``"odometry"`` (default) or ``"move_forward"`` (thesis 4.3.1).
        motion_noise: translational motion noise: for ``odometry`` sigma as a fraction of the
            distance moved, for ``move_forward`` sigma_x = sigma_y per step [m].
        turn_noise: ``odometry``: sigma_theta as a fraction of the angle turned.
        drift_noise: ``odometry``: sigma_theta per metre moved [rad/m].
        heading_noise: ``move_forward``: sigma_theta per step [rad].
        step_length: ``move_forward``: the constant step d [m].
        range_noise: sigma_r as a fraction of the measured range (sigma_r = range_noise * r).
        bearing_noise: sigma_phi [rad].
        min_range_noise: sigma [m] added in quadrature to sigma_r, so that Q stays positive
            definite at range 0.
        noise_reading: ``"std"`` (default) or ``"variance"``: whether the noise values above
            are standard deviations or variances (``estimators.models``).
        gate_probability: probability mass of the chi-square validation gate (2 dof).
        new_landmark_probability: ``unknown`` association: a measurement whose d^2 to every
            landmark exceeds this chi-square quantile starts a new landmark.
        replace_after: ``gated`` association: re-initialise a landmark after this many
            consecutive gate failures if it failed more often than it passed (it was started
            from a misidentified detection); 0 never does.

    The filter is deterministic; ``reset(seed=...)`` accepts a seed for the protocol's sake.
    """

    def __init__(
        self,
        *,
        association: str = DEFAULTS["association"],
        motion_model: str = DEFAULTS["motion_model"],
        motion_noise: float = DEFAULTS["motion_noise"],
        turn_noise: float = DEFAULTS["turn_noise"],
        drift_noise: float = DEFAULTS["drift_noise"],
        heading_noise: float = DEFAULTS["heading_noise"],
        step_length: float = DEFAULTS["step_length"],
        range_noise: float = DEFAULTS["range_noise"],
        bearing_noise: float = DEFAULTS["bearing_noise"],
        min_range_noise: float = DEFAULTS["min_range_noise"],
        noise_reading: str = DEFAULTS["noise_reading"],
        gate_probability: float = DEFAULTS["gate_probability"],
        new_landmark_probability: float = DEFAULTS["new_landmark_probability"],
        replace_after: int = DEFAULTS["replace_after"],
    ) -> None:
        self.motion = MotionConfig.build(
            motion_model=motion_model,
            step_length=step_length,
            motion_noise=motion_noise,
            turn_noise=turn_noise,
            drift_noise=drift_noise,
            heading_noise=heading_noise,
            noise_reading=noise_reading,
        )
        self.measurement = MeasurementConfig.build(
            range_noise=range_noise,
            bearing_noise=bearing_noise,
            min_range_noise=min_range_noise,
            noise_reading=noise_reading,
        )
        self.association = AssociationConfig.build(
            association=association,
            gate_probability=gate_probability,
            new_landmark_probability=new_landmark_probability,
            replace_after=replace_after,
        )
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Pose at the map origin with zero covariance (the map frame is the first pose), no
        landmarks."""
        capacity = 3 + 2 * 8
        self._mu = np.zeros(capacity)
        self._Sigma = np.zeros((capacity, capacity))
        self._n_landmarks = 0
        self._tally = np.zeros((8, 3), dtype=np.int64)
        self._labels = LandmarkLabels(self.association.mode)
        self._diagnostics = UpdateDiagnostics.empty()

    @property
    def dim(self) -> int:
        """Length 3 + 2 N of the state in use."""
        return 3 + 2 * self._n_landmarks

    def _reserve(self, landmarks: int) -> None:
        needed = 3 + 2 * landmarks
        capacity = self._mu.shape[0]
        if needed <= capacity:
            return
        while capacity < needed:
            capacity = 2 * capacity - 3
        mu = np.zeros(capacity)
        Sigma = np.zeros((capacity, capacity))
        dim = self.dim
        mu[:dim] = self._mu[:dim]
        Sigma[:dim, :dim] = self._Sigma[:dim, :dim]
        tally = np.zeros(((capacity - 3) // 2, 3), dtype=np.int64)
        tally[: self._n_landmarks] = self._tally[: self._n_landmarks]
        self._mu, self._Sigma, self._tally = mu, Sigma, tally

    def predict(self, odometry: np.ndarray) -> None:
        """Prediction (3.15, 3.16). odometry: (3,) (dx, dy, dtheta) in the previous pose frame
        (ignored by the move-forward model)."""
        u = validation.odometry(odometry)
        if self.motion.model == "odometry":
            _ekf_kernels.predict_odometry(
                self._mu, self._Sigma, self.dim, u, self.motion.coefficients
            )
        else:
            _ekf_kernels.predict_move_forward(
                self._mu, self._Sigma, self.dim, self.motion.step_length, self.motion.coefficients
            )

    def update(self, measurements: Measurements) -> None:
        """Sequential updates (3.17-3.19, Joseph form) with each measurement, after data
        association; new landmarks are appended."""
        measurements = check_measurements(measurements)
        k = len(measurements)
        if k == 0:
            self._diagnostics = UpdateDiagnostics.empty()
            return
        targets = self._labels.targets(measurements.signatures)
        self._reserve(self._n_landmarks + k)
        action = np.empty(k, dtype=np.int64)
        nis = np.empty(k)
        associated = np.empty(k, dtype=np.int64)
        self._n_landmarks = _ekf_kernels.update(
            self._mu,
            self._Sigma,
            self._n_landmarks,
            self._tally,
            measurements.ranges,
            measurements.bearings,
            targets,
            self.association.code,
            self.association.gate,
            self.association.new_threshold,
            self.association.replace_after,
            self.measurement.coefficients,
            action,
            nis,
            associated,
        )
        self._diagnostics = UpdateDiagnostics(
            nis, action == REJECTED, (action == NEW_LANDMARK) | (action == REPLACED)
        )

    def estimate(self) -> SlamEstimate:
        """mu and Sigma split into pose (3,), pose_cov (3, 3), landmarks (N, 2) and their
        marginal covariances (N, 2, 2)."""
        n = self._n_landmarks
        dim = self.dim
        blocks = self._Sigma[3:dim, 3:dim].reshape(n, 2, n, 2)
        index = np.arange(n)
        if self._labels.by_signature:
            ids = np.array(self._labels.ids, dtype=np.int64)
        else:
            ids = index.astype(np.int64)
        return SlamEstimate(
            pose=self._mu[:3].copy(),
            pose_cov=self._Sigma[:3, :3].copy(),
            landmark_ids=ids,
            landmarks=self._mu[3:dim].reshape(n, 2).copy(),
            landmark_covs=blocks[index, :, index, :],
        )

    def diagnostics(self) -> UpdateDiagnostics:
        """What the last ``update`` did with each measurement (NIS, gate rejections, new
        landmarks)."""
        return self._diagnostics

    @property
    def mean(self) -> np.ndarray:
        """mu (3 + 2 N,), a copy."""
        return self._mu[: self.dim].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Sigma (3 + 2 N, 3 + 2 N), a copy."""
        return self._Sigma[: self.dim, : self.dim].copy()
