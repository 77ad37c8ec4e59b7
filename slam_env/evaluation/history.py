"""The run record: :class:`History`, what an estimator believed at every step of one run, and
:class:`HistoryRecorder`, which builds it step by step. Evaluation scores it against ground
truth (:func:`slam_env.evaluation.evaluate`), the viewer draws it, the experiments keep it."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from estimators import SlamEstimate, SmoothedEstimate, UpdateDiagnostics
from slam_env.errors import EvaluationError

StepDiagnostics = UpdateDiagnostics | Mapping[str, object]
"""What an estimator's optional ``diagnostics()`` returns after an update: the built-ins'
:class:`estimators.UpdateDiagnostics`, or any object or mapping with (some of) its fields."""


@dataclass(frozen=True, eq=False)
class History:
    """What an estimator believed at every step of one run, as arrays (T = number of pairs).

    Attributes:
        poses: (T, 3) estimated robot pose (x [m], y [m], theta [rad]), map frame.
        pose_covs: (T, 3, 3) their covariances.
        landmark_ids: (n,) int64, sorted: every landmark id the estimator ever reported (pole
            signatures under ``known``/``gated`` association, its own labels under ``unknown``).
        landmarks: (T, n, 2) estimated landmark positions [m]; NaN at steps where landmark
            ``landmark_ids[j]`` was not (yet) in the map.
        landmark_covs: (T, n, 2, 2) their covariances, NaN likewise.
        runtime: (T,) seconds the estimator spent on each pair.
        particles: (T, k, 3) a fixed, evenly strided subset of at most ``max_particles``
            particles per step, or None (no particles, or ``max_particles=0``). Steps where the
            estimator reported fewer than k particles are NaN-padded.
        weights: (T, k) the normalised weights of those particles (not renormalised over the
            subset), or None.
        diagnostics: (T,) the estimator's ``diagnostics()`` after each pair, or None for an
            estimator without that method.
        smoothed: what the estimator's optional ``smoothed()`` returned at the end of the run
            (its belief about the whole trajectory given all the data), or None.
        smoothed_seconds: the seconds that ``smoothed()`` call took (0 without one).
    """

    poses: np.ndarray
    pose_covs: np.ndarray
    landmark_ids: np.ndarray
    landmarks: np.ndarray
    landmark_covs: np.ndarray
    runtime: np.ndarray
    particles: np.ndarray | None = None
    weights: np.ndarray | None = None
    diagnostics: tuple[StepDiagnostics | None, ...] | None = None
    smoothed: SmoothedEstimate | None = None
    smoothed_seconds: float = 0.0

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    @property
    def total_seconds(self) -> float:
        """The estimator's whole time: every pair plus the final ``smoothed()``."""
        return float(self.runtime.sum()) + self.smoothed_seconds

    def smoothed_history(self) -> History | None:
        """The smoothed trajectory as a history that evaluation scores like any other:
        poses (T, 3), their covariances (NaN where the estimator gave none), the final map at
        every step; None without a smoothed estimate."""
        smoothed = self.smoothed
        if smoothed is None:
            return None
        steps = len(self)
        poses = np.asarray(smoothed.poses, dtype=np.float64)
        if poses.shape != (steps, 3):
            raise EvaluationError(
                f"smoothed(): expected poses of shape ({steps}, 3), one per step, got {poses.shape}"
            )
        if smoothed.pose_covs is None:
            pose_covs = np.full((steps, 3, 3), np.nan)
        else:
            pose_covs = np.asarray(smoothed.pose_covs, dtype=np.float64)
        ids = np.asarray(smoothed.landmark_ids, dtype=np.int64)
        order = np.argsort(ids, kind="stable")
        landmarks = np.asarray(smoothed.landmarks, dtype=np.float64)[order]
        covs = np.asarray(smoothed.landmark_covs, dtype=np.float64)[order]
        return History(
            poses=poses,
            pose_covs=pose_covs,
            landmark_ids=ids[order],
            landmarks=np.broadcast_to(landmarks, (steps, *landmarks.shape)),
            landmark_covs=np.broadcast_to(covs, (steps, *covs.shape)),
            runtime=np.zeros(steps),
        )

    def diagnostic_series(self) -> dict[str, np.ndarray]:
        """Per-step arrays from ``diagnostics`` (``estimators.UpdateDiagnostics`` fields; empty
        dict for an estimator without diagnostics): ``n_eff`` (T,) float (NaN where the
        estimator has no particles), ``resampled`` (T,) bool, ``rejected`` (T,) int64 gate
        rejections, ``new_landmarks`` (T,) int64 landmarks started, ``nis_mean`` (T,) mean NIS
        of the step's measurements (NaN where none updated a landmark)."""
        if self.diagnostics is None:
            return {}
        n_eff = np.full(len(self), np.nan)
        resampled = np.zeros(len(self), dtype=bool)
        rejected = np.zeros(len(self), dtype=np.int64)
        new_landmarks = np.zeros(len(self), dtype=np.int64)
        nis_mean = np.full(len(self), np.nan)
        for step, diagnostics in enumerate(self.diagnostics):
            if diagnostics is None:
                continue
            if getattr(diagnostics, "n_eff", None) is not None:
                n_eff[step] = diagnostics.n_eff
            resampled[step] = bool(getattr(diagnostics, "resampled", False))
            rejected[step] = np.count_nonzero(getattr(diagnostics, "rejected", ()))
            new_landmarks[step] = np.count_nonzero(getattr(diagnostics, "new_landmark", ()))
            nis = np.asarray(getattr(diagnostics, "nis", ()), dtype=np.float64)
            nis = nis[np.isfinite(nis)]
            if nis.size:
                nis_mean[step] = nis.mean()
        return {
            "n_eff": n_eff,
            "resampled": resampled,
            "rejected": rejected,
            "new_landmarks": new_landmarks,
            "nis_mean": nis_mean,
        }


def strided_particles(
    estimate: SlamEstimate, max_particles: int
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A fixed, evenly strided subset of at most ``max_particles`` of the estimate's particles,
    as copies: (k, 3) poses and (k,) weights (None where the estimate has none); (None, None)
    for an estimate without particles or ``max_particles`` 0."""
    if not max_particles or estimate.particles is None:
        return None, None
    particles = np.asarray(estimate.particles, dtype=np.float64)
    weights = None if estimate.weights is None else np.asarray(estimate.weights, np.float64)
    count = particles.shape[0]
    if count > max_particles:  # indexing copies
        chosen = np.linspace(0, count - 1, max_particles).round().astype(np.intp)
        return particles[chosen], None if weights is None else weights[chosen]
    return particles.copy(), None if weights is None else weights.copy()


class HistoryRecorder:
    """Accumulates estimates step by step (for loops that drive the estimator themselves, such
    as a live env); :meth:`finish` turns them into a :class:`History`."""

    def __init__(self, *, max_particles: int = 0) -> None:
        if max_particles < 0:
            raise EvaluationError(f"max_particles: expected an integer >= 0, got {max_particles}")
        self._max_particles = int(max_particles)
        self._poses: list[np.ndarray] = []
        self._pose_covs: list[np.ndarray] = []
        self._ids: list[np.ndarray] = []
        self._landmarks: list[np.ndarray] = []
        self._landmark_covs: list[np.ndarray] = []
        self._runtime: list[float] = []
        self._particles: list[np.ndarray | None] = []
        self._weights: list[np.ndarray | None] = []
        self._diagnostics: list[StepDiagnostics | None] = []

    def append(
        self,
        estimate: SlamEstimate,
        seconds: float = float("nan"),
        diagnostics: StepDiagnostics | None = None,
    ) -> None:
        """Record one step. Arrays are copied: an estimator may hand out views of its state."""
        self._poses.append(np.array(estimate.pose, dtype=np.float64))
        self._pose_covs.append(np.array(estimate.pose_cov, dtype=np.float64))
        self._ids.append(np.array(estimate.landmark_ids, dtype=np.int64))
        self._landmarks.append(np.array(estimate.landmarks, dtype=np.float64))
        self._landmark_covs.append(np.array(estimate.landmark_covs, dtype=np.float64))
        self._runtime.append(seconds)
        self._diagnostics.append(diagnostics)
        particles, weights = strided_particles(estimate, self._max_particles)
        self._particles.append(particles)
        self._weights.append(weights)

    def finish(
        self, smoothed: SmoothedEstimate | None = None, smoothed_seconds: float = 0.0
    ) -> History:
        """The :class:`History` of the steps appended so far, with the estimator's final
        ``smoothed`` estimate (and the seconds it took) where it has one."""
        steps = len(self._poses)
        ids = (
            np.unique(np.concatenate(self._ids)) if steps else np.empty(0, dtype=np.int64)
        ).astype(np.int64)
        landmarks = np.full((steps, ids.size, 2), np.nan)
        landmark_covs = np.full((steps, ids.size, 2, 2), np.nan)
        for step, (step_ids, means, covs) in enumerate(
            zip(self._ids, self._landmarks, self._landmark_covs, strict=True)
        ):
            if step_ids.size:
                columns = np.searchsorted(ids, step_ids)
                landmarks[step, columns] = means
                landmark_covs[step, columns] = covs
        particles, weights = self._stack_particles(steps)
        diagnostics = (
            None if all(d is None for d in self._diagnostics) else tuple(self._diagnostics)
        )
        return History(
            poses=np.array(self._poses).reshape(steps, 3),
            pose_covs=np.array(self._pose_covs).reshape(steps, 3, 3),
            landmark_ids=ids,
            landmarks=landmarks,
            landmark_covs=landmark_covs,
            runtime=np.array(self._runtime, dtype=np.float64),
            particles=particles,
            weights=weights,
            diagnostics=diagnostics,
            smoothed=smoothed,
            smoothed_seconds=float(smoothed_seconds),
        )

    def _stack_particles(self, steps: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        kept = [p for p in self._particles if p is not None]
        if not kept:
            return None, None
        width = max(p.shape[0] for p in kept)
        particles = np.full((steps, width, 3), np.nan)
        weights = np.full((steps, width), np.nan)
        for step, (step_particles, step_weights) in enumerate(
            zip(self._particles, self._weights, strict=True)
        ):
            if step_particles is not None:
                particles[step, : step_particles.shape[0]] = step_particles
                if step_weights is not None:
                    weights[step, : step_weights.shape[0]] = step_weights
        return particles, weights
