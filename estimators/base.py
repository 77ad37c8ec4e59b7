"""The estimator contract: what goes in (:class:`Measurements`), what comes out
(:class:`SlamEstimate`) and the :class:`Estimator` protocol between them.

A user's estimator needs no base class: any object with ``reset``, ``predict``, ``update`` and
``estimate`` as below is an estimator. An estimator may also offer ``diagnostics()`` returning
:class:`UpdateDiagnostics` about its last update (the built-ins do); evaluation (NIS) and the
viewer (events) use it where present. A smoother may also offer ``smoothed()`` returning a
:class:`SmoothedEstimate`, its belief about the whole trajectory given all the data so far
(the factor-graph estimators do); evaluation scores it beside the per-step estimates. This
module depends on numpy only, so that estimators can be used without the simulator.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from estimators.errors import MeasurementError


def _as_float_vector(value: Any, name: str) -> np.ndarray:
    # a private, writable copy: the compiled kernels see one array type whatever comes in
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise MeasurementError(f"{name}: expected a 1-D array of numbers: {error}") from None
    if array.ndim != 1:
        raise MeasurementError(f"{name}: expected a 1-D array, got shape {array.shape}")
    return array


@dataclass(frozen=True, slots=True)
class Measurements:
    """The landmark detections of one step, in the robot frame at the end of the step.

    Attributes:
        ranges: (k,) distances to the landmarks [m], finite and >= 0.
        bearings: (k,) angles to the landmarks [rad] in the robot frame, counter-clockwise from
            the robot's heading, finite (not necessarily wrapped).
        signatures: (k,) int64 identities as reported by the sensor; -1 = unidentified.

    ``k`` may be 0. Construction validates shapes and values and raises
    :class:`~estimators.errors.MeasurementError` naming the offending field.
    """

    ranges: np.ndarray
    bearings: np.ndarray
    signatures: np.ndarray

    def __post_init__(self) -> None:
        ranges = _as_float_vector(self.ranges, "ranges")
        bearings = _as_float_vector(self.bearings, "bearings")
        signatures = np.asarray(self.signatures)
        if signatures.ndim != 1:
            raise MeasurementError(
                f"signatures: expected a 1-D array, got shape {signatures.shape}"
            )
        if signatures.dtype.kind not in "iuf":
            raise MeasurementError(
                f"signatures: expected integers (-1 = unidentified), got dtype {signatures.dtype}"
            )
        if signatures.size and not np.issubdtype(signatures.dtype, np.integer):
            if not np.all(np.isfinite(signatures)) or np.any(signatures != np.round(signatures)):
                raise MeasurementError("signatures: expected integers (-1 = unidentified)")
        signatures = signatures.astype(np.int64)
        if not ranges.shape == bearings.shape == signatures.shape:
            raise MeasurementError(
                "ranges, bearings and signatures must have the same length, got "
                f"{ranges.shape[0]}, {bearings.shape[0]} and {signatures.shape[0]}"
            )
        if ranges.size:
            # min/max propagate NaN, which fails every comparison
            if not (ranges.min() >= 0.0 and ranges.max() < np.inf):
                raise MeasurementError(f"ranges: expected finite values >= 0, got {ranges}")
            if not np.abs(bearings).max() < np.inf:
                raise MeasurementError(f"bearings: expected finite values, got {bearings}")
            if signatures.min() < -1:
                raise MeasurementError(f"signatures: expected values >= -1, got {signatures}")
        object.__setattr__(self, "ranges", ranges)
        object.__setattr__(self, "bearings", bearings)
        object.__setattr__(self, "signatures", signatures)

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    @classmethod
    def empty(cls) -> Measurements:
        return cls(np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))

    @classmethod
    def from_observation(cls, observation: Mapping[str, Any]) -> Measurements:
        """The valid detections of one env observation (the Dict of ``slam_env``'s contract:
        keys ``range``, ``bearing``, ``signature``, ``valid``, each of shape (K,))."""
        keys = ("range", "bearing", "signature", "valid")
        missing = [key for key in keys if key not in observation]
        if missing:
            raise MeasurementError(f"observation: missing keys {missing}")
        flags = np.asarray(observation["valid"])
        if flags.ndim != 1:
            raise MeasurementError(f"valid: expected shape (K,), got {flags.shape}")
        valid = flags == 1
        if not np.all(valid | (flags == 0)):
            raise MeasurementError(f"valid: expected 0 or 1 in every slot, got {flags}")
        arrays = {}
        for key in ("range", "bearing", "signature"):
            array = np.asarray(observation[key])
            if array.shape != valid.shape:
                raise MeasurementError(
                    f"{key}: expected shape {valid.shape} like 'valid', got {array.shape}"
                )
            arrays[key] = array[valid]
        return cls(arrays["range"], arrays["bearing"], arrays["signature"])


@dataclass(frozen=True, slots=True)
class SlamEstimate:
    """An estimator's belief after a step, in its own map frame (the robot's first pose).

    Attributes:
        pose: (3,) robot pose (x [m], y [m], theta [rad]).
        pose_cov: (3, 3) covariance of ``pose``.
        landmark_ids: (n,) int64 identities: the poles' signatures under ``known`` and ``gated``
            association, the estimator's own labels under ``unknown``.
        landmarks: (n, 2) landmark positions [m].
        landmark_covs: (n, 2, 2) landmark position covariances.
        particles: (M, 3) particle poses, or None for a non-particle estimator.
        weights: (M,) normalised particle weights, or None.
    """

    pose: np.ndarray
    pose_cov: np.ndarray
    landmark_ids: np.ndarray
    landmarks: np.ndarray
    landmark_covs: np.ndarray
    particles: np.ndarray | None = None
    weights: np.ndarray | None = None


@dataclass(frozen=True, slots=True)
class SmoothedEstimate:
    """A smoother's belief about the whole run so far, every pose given all the data (optional
    protocol part, ``smoothed()``), in the estimator's map frame.

    Attributes:
        poses: (T, 3) the robot pose (x [m], y [m], theta [rad]) after each of the T steps since
            ``reset`` (one per ``update``, the reset step first).
        pose_covs: (T, 3, 3) their marginal covariances, or None where the estimator does not
            compute them.
        landmark_ids: (n,) int64 identities, as in :class:`SlamEstimate`.
        landmarks: (n, 2) landmark positions [m].
        landmark_covs: (n, 2, 2) their marginal covariances.
    """

    poses: np.ndarray
    pose_covs: np.ndarray | None
    landmark_ids: np.ndarray
    landmarks: np.ndarray
    landmark_covs: np.ndarray


@dataclass(frozen=True, slots=True)
class UpdateDiagnostics:
    """What the last ``update`` did with each of its ``k`` measurements (optional protocol part).

    Attributes:
        nis: (k,) normalised innovation squared nu^T S^-1 nu of each measurement that updated an
            existing landmark (chi-square with 2 degrees of freedom for a consistent filter);
            NaN where the measurement started a landmark, was rejected or was not used. Particle
            filters report the weight-averaged NIS over their particles.
        rejected: (k,) bool, True where the validation gate rejected the measurement (in the
            particles holding most of the weight, for particle filters).
        new_landmark: (k,) bool, True where the measurement started a new landmark.
        resampled: whether the particle set was resampled in this update (False for filters
            without particles).
        n_eff: the effective number of particles N_eff (thesis 5.5) before any resampling, or
            None for filters without particles.
    """

    nis: np.ndarray
    rejected: np.ndarray
    new_landmark: np.ndarray
    resampled: bool = False
    n_eff: float | None = None

    @classmethod
    def empty(cls, k: int = 0) -> UpdateDiagnostics:
        """Diagnostics of an update that used none of its ``k`` measurements."""
        return cls(np.full(k, np.nan), np.zeros(k, dtype=bool), np.zeros(k, dtype=bool))


@runtime_checkable
class Estimator(Protocol):
    """What every estimator provides; see the module docstring.

    Optional: ``diagnostics() -> UpdateDiagnostics`` describing the last ``update``, and
    ``smoothed() -> SmoothedEstimate``, the whole trajectory given all the data so far. They are
    not part of this protocol, so that ``isinstance(obj, Estimator)`` does not demand them;
    callers use :func:`diagnostics_of` and :func:`smoothed_of`. All built-in estimators provide
    ``diagnostics``, the factor-graph ones (``isam2``, ``smoother``) ``smoothed``.
    """

    def reset(self, *, seed: int | None = None) -> None:
        """Start over at the origin of the map frame with an empty map."""

    def predict(self, odometry: np.ndarray) -> None:
        """Motion step. ``odometry``: (3,) measured (dx, dy, dtheta) [m, m, rad] in the frame
        of the previous pose."""

    def update(self, measurements: Measurements) -> None:
        """Measurement step with the detections of the current step (possibly none)."""

    def estimate(self) -> SlamEstimate:
        """The current belief."""


def step(
    estimator: Estimator, odometry: np.ndarray | None, measurements: Measurements
) -> SlamEstimate:
    """One step of the protocol, the way every driver of an estimator takes it:
    ``predict(odometry)`` (not for the reset pair, whose ``odometry`` is None), then
    ``update(measurements)``, then ``estimate()``.

    Args:
        estimator: any object with the :class:`Estimator` methods, already ``reset``.
        odometry: (3,) measured (dx, dy, dtheta) [m, m, rad] since the previous step, or None
            for the first observation after ``reset``.
        measurements: the step's detections.

    Returns:
        The estimate after the step.
    """
    if odometry is not None:
        estimator.predict(odometry)
    estimator.update(measurements)
    return estimator.estimate()


def diagnostics_of(estimator: Estimator) -> Callable[[], object] | None:
    """The estimator's optional ``diagnostics`` method (see :class:`UpdateDiagnostics`), or
    None where it has none."""
    diagnose = getattr(estimator, "diagnostics", None)
    return diagnose if callable(diagnose) else None


def smoothed_of(estimator: Estimator) -> Callable[[], SmoothedEstimate] | None:
    """The estimator's optional ``smoothed`` method (see :class:`SmoothedEstimate`), or None
    where it has none."""
    smooth = getattr(estimator, "smoothed", None)
    return smooth if callable(smooth) else None
