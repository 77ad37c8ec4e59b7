"""What the importers of real logs share: the check of their step-length arguments, their
detections packed into the env's K slots per step, and the episode assembled as a
:class:`~slam_env.dataset.Dataset` under the real-data convention (docs/dataset.md).

A log records the signature its vision system reported and nothing truer, so ``true_signature``
is the measured one (``ground_truth["true_signature"] == "measured"``); what it does not know
is NaN, except in empty slots, which hold the env's values (range, bearing and the detection's
pose and pan 0, signatures -1).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

import scenarios
from estimators import ODOMETRY_EXTRA_VARIANCE
from slam_env import resources
from slam_env.dataset.format import Dataset
from slam_env.dataset.schema import step_bytes
from slam_env.errors import DatasetError
from slam_env.se2 import wrap_angles

GAP_EXTRA = "odometry_gap"
"""``Dataset.extras`` member (T, 3) of an importer that models gaps in a log's odometry records
(MRCLAM): per step, the forward distance [m] and the turn [rad] that the last command held
across the gaps would give (before the importer's model of what the robot really did), and the
seconds of gap in the step; ``slam_env.calibration`` fits the gap model from it."""
IMPORT_COPIES = 3
"""Peak copies of an imported episode's arrays: the slots spread, the dataset's own copy and
one in flight (measured with tracemalloc on MRCLAM 6: 1.34 kB more per step of 0.68 kB)."""
IMPORT_STEP_OVERHEAD = 200
"""[bytes] per step beyond the arrays: the timeline, the integrated commands, the truth."""


def require_import_memory(steps: int, slots: int, what: str) -> None:
    """Refuse an import of ``steps`` pairs with K = ``slots`` (a lower bound where K is not
    known yet) whose estimated peak memory does not fit (:func:`slam_env.resources.require`)."""
    resources.require(
        steps * (IMPORT_COPIES * step_bytes(slots) + IMPORT_STEP_OVERHEAD),
        f"importing {what} as {steps:,} steps with {slots} detection slot(s)",
        advice="choose a longer step (dt) or fewer detection slots",
    )


def check_step_length(dt: object, name: str = "dt") -> float:
    """An importer's ``dt`` argument (or the duration argument ``name``) as a float, or a
    DatasetError naming it unless it is a finite number of seconds > 0."""
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not (np.isfinite(dt) and dt > 0):
        raise DatasetError(f"{name}: expected a positive number of seconds, got {dt!r}")
    return float(dt)


class DetectionSlots:
    """Where each of N detections goes among the (T, K) slots of an episode.

    Args:
        steps: T, the number of pairs.
        width: K, slots per step.
        step: (N,) the step of each detection; slot: (N,) its slot there (distinct pairs).
    """

    def __init__(self, steps: int, width: int, step: np.ndarray, slot: np.ndarray) -> None:
        self.steps, self.width = int(steps), int(width)
        self.step = np.asarray(step, dtype=np.intp)
        self.slot = np.asarray(slot, dtype=np.intp)

    @classmethod
    def in_order(cls, counts: np.ndarray | list[int]) -> DetectionSlots:
        """Detections listed step by step, ``counts[t]`` of them at step t, filling slots
        0, 1, ... of their step; K is the largest count."""
        counts = np.asarray(counts, dtype=np.intp)
        step = np.repeat(np.arange(counts.size), counts)
        first = np.concatenate(([0], np.cumsum(counts)[:-1]))
        slot = np.arange(step.size) - np.repeat(first, counts)
        return cls(counts.size, counts.max(initial=0), step, slot)

    def spread(
        self, values: npt.ArrayLike, empty: float = 0.0, dtype: npt.DTypeLike = np.float64
    ) -> np.ndarray:
        """(T, K, ...) per-detection ``values`` (N, ...) in their slots, ``empty`` elsewhere."""
        values = np.asarray(values, dtype=dtype)
        spread = np.full((self.steps, self.width, *values.shape[1:]), empty, dtype=dtype)
        spread[self.step, self.slot] = values
        return spread


def assemble_dataset(
    *,
    kind: str,
    name: str,
    slots: DetectionSlots,
    ranges: np.ndarray,
    bearings: np.ndarray,
    signatures: np.ndarray,
    detection_poses: np.ndarray,
    detection_pans: np.ndarray,
    odometry: np.ndarray,
    odometry_extra_variance: np.ndarray | None = None,
    head_pan: np.ndarray,
    poses: np.ndarray,
    times: np.ndarray,
    markers: np.ndarray,
    actions: np.ndarray,
    landmark_ids: np.ndarray,
    landmark_positions: np.ndarray,
    dt: float,
    ground_truth: Mapping[str, Any],
    source: Mapping[str, Any],
    estimator_defaults: Mapping[str, Mapping[str, Any]],
    extras: Mapping[str, np.ndarray],
    scenario: scenarios.Scenario | None = None,
    dropped_detections: int = 0,
) -> Dataset:
    """An imported log as a dataset in the env's contract.

    Args:
        slots: where the N detections go.
        ranges, bearings, signatures: (N,) per detection: range [m], bearing [rad] in the robot
            frame (wrapped here), the reported signature (-1 unidentified).
        detection_poses, detection_pans: (N, 3) and (N,) the true pose and head pan at each
            detection, NaN where unknown.
        odometry: (T, 3) per-step motion; odometry_extra_variance: (T, 3) its variance beyond
            the estimators' motion model where the log knows it (the observation key
            ``estimators.ODOMETRY_EXTRA_VARIANCE``), or None; head_pan: (T, 1); poses: (T, 3)
            true poses, NaN where
            unknown; times: (T,) [s]; markers: (T,) marked point index or -1.
        ground_truth: which fields are ground truth (docs/dataset.md), without
            ``true_signature``, which is ``"measured"`` for every log.
        dropped_detections: detections left out for want of a slot (a cap on K).

    The other arguments are those of :meth:`Dataset.from_episode`.
    """
    signature_slots = slots.spread(signatures, -1, np.int64)
    uncertainty = (
        {}
        if odometry_extra_variance is None
        else {ODOMETRY_EXTRA_VARIANCE: odometry_extra_variance}
    )
    return Dataset.from_episode(
        kind=kind,
        name=name,
        observations={
            "odometry": odometry,
            **uncertainty,
            "range": slots.spread(ranges),
            "bearing": slots.spread(wrap_angles(bearings)),
            "signature": signature_slots,
            "valid": slots.spread(np.ones(slots.step.size), 0, np.int8),
            "head_pan": head_pan,
        },
        infos={
            "pose": poses,
            "time": times,
            "marker": markers,
            "true_signature": signature_slots.copy(),
            "detection_pose": slots.spread(detection_poses),
            "detection_pan": slots.spread(detection_pans),
        },
        actions=actions,
        landmark_ids=landmark_ids,
        landmark_positions=landmark_positions,
        dt=dt,
        ground_truth={**ground_truth, "true_signature": "measured"},
        scenario=scenario,
        estimator_defaults=estimator_defaults,
        source=source,
        extras=extras,
        dropped_detections=dropped_detections,
    )
