"""Dead reckoning: the odometry integrated, no map; the baseline every comparison needs."""

from __future__ import annotations

import numpy as np

from estimators import _ekf_kernels, validation
from estimators.base import Measurements, SlamEstimate, UpdateDiagnostics
from estimators.config import MotionConfig
from estimators.ekf_slam import DEFAULTS, check_measurements
from estimators.registry import register


@register("dead_reckoning")
class DeadReckoning:
    """Integrates the motion model, ignoring every measurement.

    The pose follows x <- g(u, x) and its covariance grows as Sigma <- G Sigma G^T + R
    (3.15, 3.16 without any update), with the motion models and noise parameters of ``ekf``
    (same names, same meaning). ``landmarks`` is always empty.
    """

    def __init__(
        self,
        *,
        motion_model: str = DEFAULTS["motion_model"],
        motion_noise: float = DEFAULTS["motion_noise"],
        turn_noise: float = DEFAULTS["turn_noise"],
        drift_noise: float = DEFAULTS["drift_noise"],
        heading_noise: float = DEFAULTS["heading_noise"],
        step_length: float = DEFAULTS["step_length"],
        noise_reading: str = DEFAULTS["noise_reading"],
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
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Back to the map origin with zero covariance (deterministic: the seed is unused)."""
        self._mu = np.zeros(3)
        self._Sigma = np.zeros((3, 3))
        self._diagnostics = UpdateDiagnostics.empty()

    def predict(self, odometry: np.ndarray) -> None:
        """x <- g(u, x), Sigma <- G Sigma G^T + R. odometry: (3,) (dx, dy, dtheta)."""
        u = validation.odometry(odometry)
        if self.motion.model == "odometry":
            _ekf_kernels.predict_odometry(self._mu, self._Sigma, 3, u, self.motion.coefficients)
        else:
            _ekf_kernels.predict_move_forward(
                self._mu, self._Sigma, 3, self.motion.step_length, self.motion.coefficients
            )

    def update(self, measurements: Measurements) -> None:
        """Validates and ignores the measurements."""
        self._diagnostics = UpdateDiagnostics.empty(len(check_measurements(measurements)))

    def estimate(self) -> SlamEstimate:
        return SlamEstimate(
            pose=self._mu.copy(),
            pose_cov=self._Sigma.copy(),
            landmark_ids=np.empty(0, dtype=np.int64),
            landmarks=np.empty((0, 2)),
            landmark_covs=np.empty((0, 2, 2)),
        )

    def diagnostics(self) -> UpdateDiagnostics:
        """No measurement is ever used: NIS NaN, nothing rejected, no landmark started."""
        return self._diagnostics
