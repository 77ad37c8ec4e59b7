"""The active task's reward terms, each a plain function of two consecutive beliefs (the
estimator's :class:`estimators.SlamEstimate` after the previous step and after this one) or of
the step's motion, so that tests check them against independent computations.

Gains are reductions over the whole step (the estimator's prediction, which adds motion noise,
and its update), so an episode's sum telescopes to what the episode removed; positive is good.
Costs (``position_error``, ``head_travel``, ``gait_effort``) are non-negative magnitudes that a
negative weight turns into penalties.

* ``position_gain`` [m^2]: tr P_xy(t-1) - tr P_xy(t), the position block of the pose
  covariance (A-optimal).
* ``map_gain`` [m^2]: ``position_gain`` plus tr P_i(t-1) - tr P_i(t) of every landmark mapped
  at t-1 (A-optimal on every position the belief holds).
* ``pose_logdet_gain``: log det(P(t-1) + F) - log det(P(t) + F) of the pose covariance
  (D-optimal; twice the pose entropy reduction in nats).
* ``entropy_gain`` [nats]: H(t-1) - H(t), the Gaussian entropy of pose and landmarks, over
  the landmarks mapped at t-1.
* ``position_error`` [m]: the true position error in the map frame (privileged).
* ``new_landmarks``: landmarks that entered the map this step.
* ``head_travel`` [rad]: the pan change over the step (a commanded head moves one way in a
  step).
* ``gait_effort``: the sum of squares of the gait command over the gait limits.

F = diag(POSE_FLOOR^2) keeps the exactly known start pose at a finite entropy; landmarks get
LANDMARK_FLOOR likewise. The joint entropy is that of the block-diagonal Gaussian of the pose
and landmark marginals, the part of the belief every estimator reports (the EKF's
cross-covariances are not in its ``SlamEstimate``); it is an upper bound on the joint entropy.
"""

from __future__ import annotations

import numpy as np

from estimators import SlamEstimate
from slam_env.active._kernels import information_terms

POSE_FLOOR = (1.0e-3, 1.0e-3, 1.0e-3)
"""Standard deviations (x [m], y [m], theta [rad]) added in quadrature to the pose covariance
in log-determinants and entropies: a millimetre and a milliradian."""

LANDMARK_FLOOR = 1.0e-3
"""[m] the same floor on each landmark coordinate."""

_POSE_FLOOR_VARIANCES = np.square(POSE_FLOOR)


def gait_effort(command: tuple[float, float, float], limits: tuple[float, float, float]) -> float:
    """sum_k (command_k / limit_k)^2 of a gait command (forward, sideways, turn)."""
    return sum((value / limit) ** 2 for value, limit in zip(command, limits, strict=True))


def reward_terms(
    previous: SlamEstimate,
    current: SlamEstimate,
    *,
    position_error: float,
    head_travel: float,
    gait_effort: float,
) -> dict[str, float]:
    """Every term of :data:`slam_env.active.config.REWARD_TERMS` for the step from belief
    ``previous`` to ``current`` (the information terms compiled in
    :func:`slam_env.active._kernels.information_terms`), with ``position_error`` [m],
    ``head_travel`` [rad] and ``gait_effort`` as given."""
    position_gain, map_gain, logdet_gain, entropy_gain, new_landmarks = information_terms(
        previous.pose_cov,
        previous.landmark_ids,
        previous.landmark_covs,
        current.pose_cov,
        current.landmark_ids,
        current.landmark_covs,
        _POSE_FLOOR_VARIANCES,
        LANDMARK_FLOOR**2,
    )
    return {
        "position_gain": float(position_gain),
        "map_gain": float(map_gain),
        "pose_logdet_gain": float(logdet_gain),
        "entropy_gain": float(entropy_gain),
        "position_error": float(position_error),
        "new_landmarks": float(new_landmarks),
        "head_travel": float(head_travel),
        "gait_effort": float(gait_effort),
    }
