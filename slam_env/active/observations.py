"""The active task's observations of the estimator's belief, in fixed slots with a mask.

Slot ``j`` holds the estimator's landmark labelled ``scenario.pole_ids[j]`` (the poles'
signatures under ``known`` and ``gated`` association; under ``unknown`` its own labels, which
count from 0 the same way). ``belief`` is a Dict (keys sorted, as ``gymnasium.spaces.Dict``
keeps them):

* ``landmarks`` (n, 6): mapped (0/1); sin and cos of the bearing relative to the camera axis;
  range / ``sensor.max_range`` (clipped to [0, 4]); log10 of the landmark's position sigma
  [m] (clipped to [-4, 1]); time since last seen / ``seen_horizon`` (clipped to [0, 1]).
* ``robot`` (3,): log10 of the position sigma [m] and of the heading sigma [rad] (clipped to
  [-4, 1]); pan / 89.6 deg.
* ``truth`` (n + 3,), privileged only: the true landmark position error [m] per slot (0 where
  unmapped), then the pose error (dx, dy [m], dtheta [rad]) in the map frame; clipped to
  [-10, 10].

Unmapped slots hold 0 except "time since last seen" (1). Sigmas are sqrt of the covariance's
trace (position block for the robot). ``belief_vector`` is the same Dict flattened, landmarks
row by row then robot (``gymnasium.spaces.flatten``), float32 like the Dict.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from estimators import SlamEstimate
from scenarios import Scenario
from scenarios.schema import PAN_LIMIT_DEG
from slam_env.active._kernels import belief_features, slot_of_labels

LANDMARK_COLUMNS = ("mapped", "sin_bearing", "cos_bearing", "range", "log_sigma", "since_seen")
ROBOT_COLUMNS = ("log_position_sigma", "log_heading_sigma", "pan")
LOG_SIGMA_BOUNDS = (-4.0, 1.0)
RANGE_SCALE_BOUND = 4.0
TRUTH_BOUND = 10.0

_LANDMARK_LOW = np.array([0.0, -1.0, -1.0, 0.0, LOG_SIGMA_BOUNDS[0], 0.0])
_LANDMARK_HIGH = np.array([1.0, 1.0, 1.0, RANGE_SCALE_BOUND, LOG_SIGMA_BOUNDS[1], 1.0])
_ROBOT_LOW = np.array([LOG_SIGMA_BOUNDS[0], LOG_SIGMA_BOUNDS[0], -1.0])
_ROBOT_HIGH = np.array([LOG_SIGMA_BOUNDS[1], LOG_SIGMA_BOUNDS[1], 1.0])


class BeliefObserver:
    """Builds the belief observation of each step from the estimate, the head pan and when
    each slot was last seen; :meth:`space` is its Gymnasium space."""

    def __init__(self, scenario: Scenario, seen_horizon: float, privileged: bool) -> None:
        self.pole_ids = np.array(scenario.pole_ids, dtype=np.int64)
        self._slot_of = {int(pole): slot for slot, pole in enumerate(self.pole_ids.tolist())}
        self._count = self.pole_ids.size
        self._range_scale = 1.0 / scenario.sensor.max_range
        self._seen_horizon = seen_horizon
        self._pan_scale = 1.0 / math.radians(PAN_LIMIT_DEG)
        self._privileged = privileged
        self.last_seen = np.full(self._count, -math.inf)
        self._slots = np.empty(0, dtype=np.int64)

    def space(self) -> spaces.Dict:
        n = self._count
        entries = {
            "landmarks": spaces.Box(
                np.tile(_LANDMARK_LOW, (n, 1)).astype(np.float32),
                np.tile(_LANDMARK_HIGH, (n, 1)).astype(np.float32),
                dtype=np.float32,
            ),
            "robot": spaces.Box(
                _ROBOT_LOW.astype(np.float32), _ROBOT_HIGH.astype(np.float32), dtype=np.float32
            ),
        }
        if self._privileged:
            entries["truth"] = truth_space(n)
        return spaces.Dict(entries)

    def reset(self) -> None:
        self.last_seen[:] = -math.inf

    def slots(self, landmark_ids: np.ndarray) -> np.ndarray:
        """(m,) int64 the slot of each of the estimate's landmarks, -1 for one without."""
        if self._slots.shape != landmark_ids.shape:
            self._slots = np.empty(landmark_ids.shape, dtype=np.int64)
        slot_of_labels(landmark_ids, self.pole_ids, self._slots)
        return self._slots

    def saw(self, signatures: np.ndarray, time: float) -> None:
        """Note the step's reported signatures (k,) as seen at ``time`` [s]."""
        slot_of = self._slot_of
        for signature in signatures.tolist():
            slot = slot_of.get(signature)
            if slot is not None:
                self.last_seen[slot] = time

    def observe(self, estimate: SlamEstimate, pan: float, time: float) -> dict[str, np.ndarray]:
        """The ``landmarks`` and ``robot`` entries (float32) for the belief ``estimate`` with the
        head at ``pan`` [rad], at episode time ``time`` [s] (compiled in
        :func:`slam_env.active._kernels.belief_features`)."""
        landmarks = np.empty((self._count, len(LANDMARK_COLUMNS)), dtype=np.float32)
        robot = np.empty(len(ROBOT_COLUMNS), dtype=np.float32)
        belief_features(
            estimate.pose,
            estimate.pose_cov,
            estimate.landmarks,
            estimate.landmark_covs,
            self.slots(estimate.landmark_ids),
            self.last_seen,
            time,
            pan,
            self._range_scale,
            self._seen_horizon,
            self._pan_scale,
            *LOG_SIGMA_BOUNDS,
            RANGE_SCALE_BOUND,
            landmarks,
            robot,
        )
        return {"landmarks": landmarks, "robot": robot}

    def truth(
        self, estimate: SlamEstimate, pose_error: np.ndarray, true_landmarks: np.ndarray
    ) -> np.ndarray:
        """The privileged entry (float32): per slot the landmark's true position error [m],
        then ``pose_error`` (3,), with ``true_landmarks`` (n, 2) in the map frame in slot
        order."""
        errors = np.zeros(self._count + 3)
        slots = self.slots(estimate.landmark_ids)
        rows = np.flatnonzero(slots >= 0)
        errors[slots[rows]] = np.linalg.norm(
            estimate.landmarks[rows] - true_landmarks[slots[rows]], axis=1
        )
        errors[self._count :] = pose_error
        errors[~np.isfinite(errors)] = TRUTH_BOUND
        return errors.clip(-TRUTH_BOUND, TRUTH_BOUND).astype(np.float32)


def truth_space(count: int) -> spaces.Box:
    """The privileged ``truth`` entry for ``count`` landmark slots."""
    return spaces.Box(-TRUTH_BOUND, TRUTH_BOUND, (count + 3,), np.float32)
