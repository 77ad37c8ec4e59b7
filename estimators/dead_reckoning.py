"""Dead reckoning: the odometry integrated, no map; the baseline every comparison needs."""

from __future__ import annotations

import numpy as np

from estimators import _ekf_kernels, validation
from estimators.base import Measurements, SlamEstimate, UpdateDiagnostics
from estimators.config import MotionParameters
from estimators.registry import register


@register("dead_reckoning")
class DeadReckoning(MotionParameters):
    """Integrates the motion model, ignoring every measurement.

    The pose follows x <- g(u, x) and its covariance grows as Sigma <- G Sigma G^T + R
    (3.15, 3.16 without any update), with the motion models and noise parameters of ``ekf``
    (:class:`~estimators.config.MotionParameters`: same names, same meaning). ``landmarks`` is
    always empty.
    """

    def __post_init__(self) -> None:
        super().__post_init__()
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        """Back to the map origin with zero covariance (deterministic: the seed is unused)."""
        self._mu = np.zeros(3)
        self._Sigma = np.zeros((3, 3))
        self._diagnostics = UpdateDiagnostics.empty()

    def predict(self, odometry: np.ndarray, extra_variance: np.ndarray | None = None) -> None:
        """x <- g(u, x), Sigma <- G Sigma G^T + R. odometry: (3,) (dx, dy, dtheta);
        extra_variance: optional (3,) added to the step's noise, as in ``ekf``."""
        _ekf_kernels.predict(self._mu, self._Sigma, 3, self.motion_config, odometry, extra_variance)

    def update(self, measurements: Measurements) -> None:
        """Validates and ignores the measurements."""
        self._diagnostics = UpdateDiagnostics.empty(len(validation.measurements(measurements)))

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
