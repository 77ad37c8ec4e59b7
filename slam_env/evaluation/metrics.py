"""Errors of a run against ground truth: robot position and heading per step, landmark position
per landmark and step, pose NEES and NIS, and the summary numbers of the thesis' tables.

Frame: the estimator works in its own map frame, the robot's true pose at reset (thesis 2.1),
so ground truth is moved into that frame with the inverse of the initial true pose. Nothing is
fitted. Where the initial pose is unknown (a real log whose truth exists only at marked points)
that is impossible; the truth is then aligned by SE(2) Umeyama on the trajectory instead and the
result says so (``alignment``, ``aligned_automatically``). Alignment can also be asked for
explicitly, on the trajectory or on the final map; it removes any global offset the estimator
has, so it flatters and is never the default.

Sparse truth: only steps with a finite true position count for the robot errors (the Gutmann
log's marked points), only landmarks with a finite true position for the map errors.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy.optimize import linear_sum_assignment

from slam_env.errors import EvaluationError
from slam_env.evaluation.alignment import umeyama_se2
from slam_env.evaluation.consistency import chi2_band, pose_nees
from slam_env.se2 import apply_to_poses, apply_to_positions, inverse_of_pose, wrap_angles

ALIGNMENTS = ("none", "trajectory", "landmarks")
"""``none``: truth in the frame of the initial true pose; ``trajectory``: Umeyama on the robot
positions of the evaluated steps; ``landmarks``: Umeyama on the final landmark map."""

SMOOTHED_METRICS = (
    "robot_error_mean",
    "robot_error_rmse",
    "robot_error_final",
    "heading_error_mean",
    "heading_error_rmse",
    "landmark_error_mean",
    "landmark_error_rmse",
    "landmarks_matched",
    "landmarks_missing",
    "landmarks_spurious",
    "nees_mean",
    "nees_lower",
    "nees_upper",
)
"""The numbers of :meth:`Evaluation.summary` a smoothed trajectory is reported with, each as
``smoothed_<name>`` (:func:`smoothed_summary`); its map is the same at every step, so the
landmark error over time adds nothing, and a smoother reports no per-step NIS."""

MATCHINGS = ("identity", "assignment")
"""``identity``: estimated landmark ``id`` is pole ``id`` (``known``/``gated`` association);
``assignment``: labels mean nothing (``unknown`` association), so each step's estimated
landmarks are assigned to the true ones by minimum total distance (Hungarian), pairs farther
apart than the gate left unmatched."""


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """What is known to be true, in the field frame; NaN where unknown.

    Attributes:
        poses: (T, 3) true robot poses (x [m], y [m], theta [rad]).
        landmark_ids: (n,) int64 pole identities (signatures).
        landmark_positions: (n, 2) true pole positions [m].
    """

    poses: np.ndarray
    landmark_ids: np.ndarray
    landmark_positions: np.ndarray

    def __post_init__(self) -> None:
        poses = np.asarray(self.poses, dtype=np.float64)
        ids = np.asarray(self.landmark_ids, dtype=np.int64)
        positions = np.asarray(self.landmark_positions, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise EvaluationError(f"ground truth poses: expected (T, 3), got {poses.shape}")
        if ids.ndim != 1 or positions.shape != (ids.size, 2):
            raise EvaluationError(
                f"ground truth landmarks: expected ids (n,) and positions (n, 2), got "
                f"{ids.shape} and {positions.shape}"
            )
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "landmark_ids", ids)
        object.__setattr__(self, "landmark_positions", positions)

    @classmethod
    def from_dataset(cls, dataset: Any, steps: int | None = None) -> GroundTruth:
        """The ground truth of a ``slam_env.dataset.Dataset``, or of its first ``steps`` pairs
        (the part a shorter run covered)."""
        poses = dataset.infos["pose"] if steps is None else dataset.infos["pose"][:steps]
        return cls(poses, dataset.landmark_ids, dataset.landmark_positions)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The errors of one run (T steps, n true landmarks), truth in the estimator's map frame.

    Attributes:
        position_error: (T,) robot position error [m]; NaN at steps without true position.
        heading_error: (T,) signed heading error, estimate minus truth [rad]; NaN where the
            true heading is unknown.
        landmark_ids: (n,) the true landmarks' ids.
        landmark_error: (T, n) position error of each true landmark [m]; NaN while it has no
            matched estimate or its truth is unknown.
        matched_labels: (T, n) int64 the estimator's label matched to each true landmark at
            each step, -1 where none.
        spurious: (T,) int64 estimated landmarks matched to no true one.
        missing: (T,) int64 true landmarks (with known position) that have no estimate.
        nees: (T,) pose NEES (3 dof) where true pose and a positive-definite covariance exist.
        nis: (N,) the NIS of every measurement the estimator reported through
            ``diagnostics()`` (empty if it reports none).
        alignment: which transform put the truth into the map frame (one of ``ALIGNMENTS``).
        aligned_automatically: True if ``none`` was asked for but the initial true pose is
            unknown, so ``trajectory`` had to be used.
        transform: (3,) the transform applied to the truth (``(tx, ty, phi)``).
        true_poses: (T, 3) the ground truth in the map frame.
        true_landmarks: (n, 2) the true landmarks in the map frame.
    """

    position_error: np.ndarray
    heading_error: np.ndarray
    landmark_ids: np.ndarray
    landmark_error: np.ndarray
    matched_labels: np.ndarray
    spurious: np.ndarray
    missing: np.ndarray
    nees: np.ndarray
    nis: np.ndarray
    alignment: str
    aligned_automatically: bool
    transform: np.ndarray
    true_poses: np.ndarray
    true_landmarks: np.ndarray

    @property
    def evaluated_steps(self) -> np.ndarray:
        """(T,) bool: steps with a true position."""
        return np.isfinite(self.position_error)

    @property
    def landmark_error_per_step(self) -> np.ndarray:
        """(T,) mean landmark error over the landmarks matched at each step (NaN if none)."""
        counts = np.isfinite(self.landmark_error).sum(axis=1)
        with np.errstate(invalid="ignore"):
            return np.nansum(self.landmark_error, axis=1) / counts

    @property
    def robot_error(self) -> float:
        """The thesis' robot number: the mean position error over the evaluated steps [m]."""
        return finite_mean(self.position_error)

    def summary(self) -> dict[str, float | int | str | bool]:
        """Scalar statistics: mean, RMSE and final value of each error, consistency averages
        with their 95% bands, landmark counts. Errors in m and rad."""
        evaluated = self.position_error[self.evaluated_steps]
        headings = np.abs(self.heading_error[np.isfinite(self.heading_error)])
        final_landmarks = self.landmark_error[-1] if len(self.position_error) else np.empty(0)
        final_landmarks = final_landmarks[np.isfinite(final_landmarks)]
        nees_values = self.nees[np.isfinite(self.nees)]
        nis_values = self.nis[np.isfinite(self.nis)]
        nees_band = chi2_band(3, nees_values.size) if nees_values.size else (np.nan, np.nan)
        nis_band = chi2_band(2, nis_values.size) if nis_values.size else (np.nan, np.nan)
        return {
            "evaluated_steps": int(evaluated.size),
            "robot_error_mean": _mean(evaluated),
            "robot_error_rmse": _rmse(evaluated),
            "robot_error_final": float(evaluated[-1]) if evaluated.size else np.nan,
            "heading_error_mean": _mean(headings),
            "heading_error_rmse": _rmse(headings),
            "heading_error_final": float(headings[-1]) if headings.size else np.nan,
            "landmark_error_mean": _mean(final_landmarks),
            "landmark_error_rmse": _rmse(final_landmarks),
            "landmark_error_time_mean": finite_mean(self.landmark_error_per_step),
            "landmarks_matched": int(final_landmarks.size),
            "landmarks_missing": int(self.missing[-1]) if self.missing.size else 0,
            "landmarks_spurious": int(self.spurious[-1]) if self.spurious.size else 0,
            "nees_mean": _mean(nees_values),
            "nees_lower": nees_band[0],
            "nees_upper": nees_band[1],
            "nis_mean": _mean(nis_values),
            "nis_lower": nis_band[0],
            "nis_upper": nis_band[1],
            "alignment": self.alignment,
            "aligned_automatically": self.aligned_automatically,
        }


class PoseErrors(NamedTuple):
    """The robot's errors at T steps (NaN where the truth or a usable covariance is missing).

    Attributes:
        position: (T,) position error [m].
        heading: (T,) signed heading error, estimate minus truth, wrapped [rad].
        nees: (T,) pose NEES (3 dof), see :func:`~slam_env.evaluation.consistency.pose_nees`.
    """

    position: np.ndarray
    heading: np.ndarray
    nees: np.ndarray


def position_errors(poses: np.ndarray, true_poses: np.ndarray) -> np.ndarray:
    """(T,) the position error [m] of estimated ``poses`` (T, 3) against ``true_poses`` (T, 3)
    in the same frame, as :func:`pose_errors` and :func:`evaluate` report it; on its own for
    a live loop that needs no NEES (the active task's reward)."""
    return np.linalg.norm(poses[:, :2] - true_poses[:, :2], axis=1)


def pose_errors(poses: np.ndarray, pose_covs: np.ndarray, true_poses: np.ndarray) -> PoseErrors:
    """The errors of estimated ``poses`` (T, 3) with covariances ``pose_covs`` (T, 3, 3) against
    ``true_poses`` (T, 3) in the same frame: the per-step errors :func:`evaluate` reports, for a
    whole run or one step of a live one."""
    poses = np.asarray(poses, dtype=np.float64)
    return PoseErrors(
        position=position_errors(poses, true_poses),
        heading=wrap_angles(poses[:, 2] - true_poses[:, 2]),
        nees=pose_nees(poses, pose_covs, true_poses),
    )


def evaluate(
    history: Any,
    truth: GroundTruth,
    *,
    alignment: str = "none",
    matching: str = "identity",
    gate: float = 1.0,
) -> Evaluation:
    """Compare the estimates of one run with the ground truth.

    Args:
        history: a :class:`slam_env.experiments.History` (anything with ``poses`` (T, 3),
            ``pose_covs`` (T, 3, 3), ``landmark_ids`` (m,), ``landmarks`` (T, m, 2) and
            ``diagnostics``), in the estimator's map frame.
        truth: the run's ground truth in the field frame, with T poses.
        alignment: one of :data:`ALIGNMENTS`.
        matching: one of :data:`MATCHINGS`.
        gate: with ``assignment`` matching, the largest distance [m] at which an estimated
            landmark may stand for a true one.
    """
    if alignment not in ALIGNMENTS:
        raise EvaluationError(f"alignment: expected one of {ALIGNMENTS}, got {alignment!r}")
    if matching not in MATCHINGS:
        raise EvaluationError(f"matching: expected one of {MATCHINGS}, got {matching!r}")
    if not gate > 0:
        raise EvaluationError(f"gate: expected a distance > 0 m, got {gate}")
    poses = np.asarray(history.poses, dtype=np.float64)
    if poses.shape != truth.poses.shape:
        raise EvaluationError(
            f"estimates and ground truth differ in length: {poses.shape[0]} estimated poses, "
            f"{truth.poses.shape[0]} true ones"
        )
    order = np.argsort(np.asarray(history.landmark_ids, dtype=np.int64), kind="stable")
    labels = np.asarray(history.landmark_ids, dtype=np.int64)[order]
    landmarks = np.asarray(history.landmarks, dtype=np.float64)[:, order]

    aligned_automatically = alignment == "none" and not np.isfinite(truth.poses[:1]).all()
    if aligned_automatically:
        alignment = "trajectory"
    transform = _transform(alignment, poses, labels, landmarks, truth, matching, gate)
    true_poses = apply_to_poses(transform, truth.poses)
    true_landmarks = apply_to_positions(transform, truth.landmark_positions)

    errors = pose_errors(poses, history.pose_covs, true_poses)
    if matching == "identity":
        matched = _match_by_identity(labels, landmarks, truth.landmark_ids)
    else:
        matched = _match_by_assignment(labels, landmarks, true_landmarks, gate)
    landmark_error = _landmark_error(matched, labels, landmarks, true_landmarks)
    known_truth = np.isfinite(true_landmarks).all(axis=1)
    estimated = np.isfinite(landmarks).all(axis=2)
    missing = ((matched < 0) & known_truth).sum(axis=1)
    spurious = estimated.sum(axis=1) - (matched >= 0).sum(axis=1)
    return Evaluation(
        position_error=errors.position,
        heading_error=errors.heading,
        landmark_ids=truth.landmark_ids,
        landmark_error=landmark_error,
        matched_labels=matched,
        spurious=spurious.astype(np.int64),
        missing=missing.astype(np.int64),
        nees=errors.nees,
        nis=nis_from_diagnostics(getattr(history, "diagnostics", None)),
        alignment=alignment,
        aligned_automatically=aligned_automatically,
        transform=transform,
        true_poses=true_poses,
        true_landmarks=true_landmarks,
    )


def smoothed_summary(evaluation: Evaluation) -> dict[str, float | int]:
    """The evaluation of a smoothed trajectory (``History.smoothed_history``) as the
    ``smoothed_*`` numbers of :data:`SMOOTHED_METRICS`."""
    summary = evaluation.summary()
    return {f"smoothed_{key}": summary[key] for key in SMOOTHED_METRICS}


def nis_from_diagnostics(diagnostics: Any) -> np.ndarray:
    """(N,) every per-measurement NIS in a run's diagnostics (objects or mappings with an
    ``nis`` entry of shape (k,)); empty if there are none."""
    if not diagnostics:
        return np.empty(0)
    values = []
    for step in diagnostics:
        nis = step.get("nis") if isinstance(step, Mapping) else getattr(step, "nis", None)
        if nis is not None:
            values.append(np.ravel(np.asarray(nis, dtype=np.float64)))
    return np.concatenate(values) if values else np.empty(0)


def _transform(alignment, poses, labels, landmarks, truth, matching, gate) -> np.ndarray:
    if alignment == "none":
        return inverse_of_pose(truth.poses[0])
    if alignment == "trajectory":
        return umeyama_se2(truth.poses[:, :2], poses[:, :2])
    # Landmarks: pair the final map with the truth in the field frame. Under assignment
    # matching the pairing itself needs a common frame, so the trajectory gives a first guess.
    final = landmarks[-1] if landmarks.shape[0] else np.empty((0, 2))
    if matching == "identity":
        columns = {label: j for j, label in enumerate(labels)}
        estimated = np.array(
            [final[columns[i]] if i in columns else (np.nan, np.nan) for i in truth.landmark_ids]
        ).reshape(-1, 2)
        return umeyama_se2(truth.landmark_positions, estimated)
    guess = umeyama_se2(truth.poses[:, :2], poses[:, :2])
    matched = _match_by_assignment(
        labels, final[None], apply_to_positions(guess, truth.landmark_positions), gate
    )[0]
    estimated = np.array(
        [final[np.searchsorted(labels, m)] if m >= 0 else (np.nan, np.nan) for m in matched]
    ).reshape(-1, 2)
    return umeyama_se2(truth.landmark_positions, estimated)


def _match_by_identity(labels, landmarks, true_ids) -> np.ndarray:
    """(T, n): label ``i`` stands for pole ``i`` at the steps where the estimator has it."""
    matched = np.full((landmarks.shape[0], true_ids.size), -1, dtype=np.int64)
    if not labels.size:
        return matched
    columns = np.searchsorted(labels, true_ids).clip(0, labels.size - 1)
    present = np.isfinite(landmarks).all(axis=2)
    for j in np.flatnonzero(labels[columns] == true_ids):
        matched[present[:, columns[j]], j] = true_ids[j]
    return matched


def _match_by_assignment(labels, landmarks, true_landmarks, gate) -> np.ndarray:
    """(T, n): per step, the minimum-total-distance assignment of estimated to true landmarks,
    pairs farther apart than ``gate`` dropped."""
    steps = landmarks.shape[0]
    matched = np.full((steps, true_landmarks.shape[0]), -1, dtype=np.int64)
    known_truth = np.flatnonzero(np.isfinite(true_landmarks).all(axis=1))
    for step in range(steps):
        present = np.flatnonzero(np.isfinite(landmarks[step]).all(axis=1))
        if not present.size or not known_truth.size:
            continue
        distance = np.linalg.norm(
            true_landmarks[known_truth][:, None] - landmarks[step][present][None], axis=2
        )
        # Pairs beyond the gate get a cost no in-gate assignment can reach, so the optimum
        # never trades an in-gate pair for an out-of-gate one.
        cost = np.where(distance <= gate, distance, gate * (1 + known_truth.size + present.size))
        rows, columns = linear_sum_assignment(cost)
        keep = distance[rows, columns] <= gate
        matched[step, known_truth[rows[keep]]] = labels[present[columns[keep]]]
    return matched


def _landmark_error(matched, labels, landmarks, true_landmarks) -> np.ndarray:
    steps, count = matched.shape
    error = np.full((steps, count), np.nan)
    if not labels.size:
        return error
    columns = np.searchsorted(labels, matched).clip(0, labels.size - 1)
    valid = matched >= 0
    step_index = np.broadcast_to(np.arange(steps)[:, None], matched.shape)
    estimates = landmarks[step_index[valid], columns[valid]]
    truth = np.broadcast_to(true_landmarks, (steps, count, 2))[valid]
    error[valid] = np.linalg.norm(estimates - truth, axis=1)
    return error


def _mean(values: np.ndarray) -> float:
    return float(values.mean()) if values.size else np.nan


def _rmse(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else np.nan


def finite_mean(values: np.ndarray) -> float:
    """The mean of the finite values (NaN if there are none)."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else np.nan
