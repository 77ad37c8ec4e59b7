"""EKF-SLAM (thesis 3.1): one Gaussian N(mu, Sigma) over the joint state
y = (x, y, theta, m_1x, m_1y, ..., m_Nx, m_Ny), landmarks appended on first sight with the
inverse measurement model, Joseph-form updates. The steps run in compiled kernels
(``estimators._ekf_kernels``) that keep EKF-SLAM's O(N^2) cost per measurement and O(N) per
prediction.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from estimators import _ekf_jcbb, _ekf_kernels, validation
from estimators.association import (
    JCBB,
    NEW_LANDMARK,
    REJECTED,
    REPLACED,
    Observations,
    Outcomes,
    joint_gates,
)
from estimators.base import Measurements, SlamEstimate, UpdateDiagnostics
from estimators.config import (
    INITIAL_LANDMARK_CAPACITY,
    EkfParameters,
    LandmarkLabels,
    expected_capacity,
)
from estimators.registry import register

_NO_MEASUREMENT = UpdateDiagnostics.empty()


def _covariance_index(n: int, capacity: int) -> np.ndarray:
    """Flat indices into Sigma (capacity, capacity) of the pose block (3, 3) followed by the
    N landmark blocks (2, 2), row by row."""
    rows = np.concatenate(
        (np.repeat(np.arange(3), 3), 3 + 2 * np.repeat(np.arange(n), 4) + np.tile([0, 0, 1, 1], n))
    )
    columns = np.concatenate(
        (np.tile(np.arange(3), 3), 3 + 2 * np.repeat(np.arange(n), 4) + np.tile([0, 1, 0, 1], n))
    )
    return rows * capacity + columns


@register("ekf")
class EkfSlam(EkfParameters):
    """EKF-SLAM over the joint robot-and-map state (thesis 3.1, eqs. 3.15-3.19).

    Prediction (3.15, 3.16): mu_x <- g(u, mu_x), Sigma <- G Sigma G^T + R with G the motion
    Jacobian on the robot block (identity on the map) and R = V M V^T (odometry model) or R of
    (5.2) (move-forward model). Update, per measurement z = (r, phi) of landmark i:
    K = Sigma H^T (H Sigma H^T + Q)^-1 (3.17), mu <- mu + K (z - h(mu)) (3.18) and the Joseph
    form Sigma <- (I - K H) Sigma (I - K H)^T + K Q K^T instead of (3.19), with
    H = [H_x, 0, H_m, 0] (4.7, 4.8 corrected).

    Keyword parameters: those of :class:`~estimators.config.EkfParameters` (the motion model,
    the measurement noise, data association, and ``jacobians``: where G and H are taken, at the
    current estimate as above by default); ``docs/estimators.md`` maps them to the thesis'
    tables and describes the linearisations.

    The filter is deterministic; ``reset(seed=...)`` accepts a seed for the protocol's sake.
    """

    def __post_init__(self) -> None:
        super().__post_init__()
        self._association = self.association_config.rule
        self._joint_gates = joint_gates(self.association_config.probability, 0)
        self.reset()

    @classmethod
    def memory_estimate(cls, params: Mapping[str, Any], landmarks: int) -> int:
        """Peak bytes of the state on data with ``landmarks`` landmarks: Sigma (n, n) float64
        with n = 3 + 2 C, three times (the buffers, their grown copy, the kernels'
        scratch)."""
        n = 3 + 2 * expected_capacity(landmarks)
        return 3 * n * n * 8

    def reset(self, *, seed: int | None = None) -> None:
        """Pose at the map origin with zero covariance (the map frame is the first pose), no
        landmarks."""
        capacity = 3 + 2 * INITIAL_LANDMARK_CAPACITY
        self._mu = np.zeros(capacity)
        self._point = self._mu if self.jacobian_mode == _ekf_kernels.CURRENT else self._mu.copy()
        self._Sigma = np.zeros((capacity, capacity))
        self._n_landmarks = 0
        self._tally = np.zeros((INITIAL_LANDMARK_CAPACITY, 3), dtype=np.int64)
        self._labels = LandmarkLabels(self.association_config.mode)
        self._diagnostics: UpdateDiagnostics | None = _NO_MEASUREMENT
        self._outcomes: Outcomes | None = None  # the last update's, until diagnostics() reads them
        self._estimate_index: tuple = (-1, -1, None)  # (N, capacity, _covariance_index)
        self._ids = np.empty(0, dtype=np.int64)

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
        if self.jacobian_mode == _ekf_kernels.CURRENT:
            self._point = mu
        else:
            point = np.zeros(capacity)
            point[:dim] = self._point[:dim]
            self._point = point
        self._mu, self._Sigma, self._tally = mu, Sigma, tally

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        """Prediction (3.15, 3.16). odometry: (3,) (dx, dy, dtheta) in the previous pose frame
        (ignored by the move-forward model); extra_variance: optional (3,) variance of this
        step's odometry beyond the motion model, added to R (``estimators.step``)."""
        _ekf_kernels.predict(
            self._mu,
            self._Sigma,
            self.dim,
            self.motion_config,
            odometry,
            extra_variance,
            None if self.jacobian_mode == _ekf_kernels.CURRENT else self._point,
        )

    def update(self, measurements: Measurements) -> None:
        """Sequential updates (3.17-3.19, Joseph form) with each measurement, after data
        association (measurement by measurement, or jointly under ``jcbb``); new landmarks are
        appended."""
        measurements = validation.measurements(measurements)
        k = len(measurements)
        if k == 0:
            self._diagnostics = _NO_MEASUREMENT
            return
        targets = self._labels.targets(measurements.signatures)
        self._reserve(self._n_landmarks + k)
        outcomes = Outcomes.empty((k,))
        state = (self._mu, self._Sigma, self._n_landmarks, self._tally)
        linearisation = (self.jacobian_mode, self._point)
        observations = Observations(measurements.ranges, measurements.bearings, targets)
        coefficients = self.measurement_config.coefficients
        if self._association.mode == JCBB:
            if self._joint_gates.shape[0] <= k:
                self._joint_gates = joint_gates(self.association_config.probability, k)
            self._n_landmarks = _ekf_jcbb.update(
                *state,
                observations,
                coefficients,
                self.measurement_config.white_coefficients,
                self._association,
                self._joint_gates,
                outcomes,
                *linearisation,
            )
        else:
            self._n_landmarks = _ekf_kernels.update(
                *state, observations, coefficients, self._association, outcomes, *linearisation
            )
        self._outcomes = outcomes
        self._diagnostics = None

    def estimate(self) -> SlamEstimate:
        """mu and Sigma split into pose (3,), pose_cov (3, 3), landmarks (N, 2) and their
        marginal covariances (N, 2, 2).

        Taken at every step: the means are one copy of mu, the covariances one ``take`` of
        Sigma's entries, each split into views, and the ids one copy of an array kept until
        the map grows."""
        n = self._n_landmarks
        capacity = self._mu.shape[0]
        if self._estimate_index[:2] != (n, capacity):
            self._estimate_index = (n, capacity, _covariance_index(n, capacity))
            if self._labels.by_signature:
                self._ids = np.array(self._labels.ids, dtype=np.int64)
            else:
                self._ids = np.arange(n, dtype=np.int64)
        mu = self._mu[: self.dim].copy()
        covariances = self._Sigma.take(self._estimate_index[2])
        return SlamEstimate(
            pose=mu[:3],
            pose_cov=covariances[:9].reshape(3, 3),
            landmark_ids=self._ids.copy(),
            landmarks=mu[3:].reshape(n, 2),
            landmark_covs=covariances[9:].reshape(n, 2, 2),
        )

    def diagnostics(self) -> UpdateDiagnostics:
        """What the last ``update`` did with each measurement (NIS, gate rejections, new
        landmarks), computed on the first call after it."""
        if self._diagnostics is None:
            action = self._outcomes.action
            self._diagnostics = UpdateDiagnostics(
                self._outcomes.nis,
                action == REJECTED,
                (action == NEW_LANDMARK) | (action == REPLACED),
            )
        return self._diagnostics

    @property
    def mean(self) -> np.ndarray:
        """mu (3 + 2 N,), a copy."""
        return self._mu[: self.dim].copy()

    @property
    def covariance(self) -> np.ndarray:
        """Sigma (3 + 2 N, 3 + 2 N), a copy."""
        return self._Sigma[: self.dim, : self.dim].copy()
