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

import functools
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from estimators.errors import MeasurementError

OBSERVATION_KEYS = ("range", "bearing", "signature", "valid")
"""The keys of an env observation that :meth:`Measurements.from_observation` reads."""

ODOMETRY_EXTRA_VARIANCE = "odometry_extra_variance"
"""The optional observation key of a step's odometry uncertainty beyond the estimators' motion
model: (3,) variances of (dx, dy, dtheta) [m^2, m^2, rad^2] in the frame of the previous pose,
zero where the odometry is as the model has it. Real logs carry it where they know better (the
MRCLAM importer: across gaps in the odometry records); the simulator's odometry is exactly the
model's and has no such key. :func:`step` hands it to ``predict(odometry, extra_variance=...)``
of the estimators that take it; the built-ins add it to the step's motion noise."""


def _as_float_vector(value: Any, name: str) -> np.ndarray:
    # a private, writable copy: the compiled kernels see one array type whatever comes in
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise MeasurementError(f"{name}: expected a 1-D array of numbers: {error}") from None
    if array.ndim != 1:
        raise MeasurementError(f"{name}: expected a 1-D array, got shape {array.shape}")
    return array


def _as_signatures(value: Any) -> np.ndarray:
    signatures = np.asarray(value)
    if signatures.ndim != 1:
        raise MeasurementError(f"signatures: expected a 1-D array, got shape {signatures.shape}")
    if signatures.dtype.kind not in "iuf":
        raise MeasurementError(
            f"signatures: expected integers (-1 = unidentified), got dtype {signatures.dtype}"
        )
    if signatures.size and not np.issubdtype(signatures.dtype, np.integer):
        if not np.all(np.isfinite(signatures)) or np.any(signatures != np.round(signatures)):
            raise MeasurementError("signatures: expected integers (-1 = unidentified)")
    return signatures.astype(np.int64)


def _check_values(ranges: np.ndarray, bearings: np.ndarray, signatures: np.ndarray) -> None:
    """The value rules of :class:`Measurements` on its (k,) float64, float64 and int64 arrays
    of one length. A step holds a few measurements, for which Python's own loops over lists
    cost a fraction of numpy's reductions."""
    if not ranges.shape[0]:
        return
    values = ranges.tolist()
    if not (all(map(math.isfinite, values)) and min(values) >= 0.0):
        raise MeasurementError(f"ranges: expected finite values >= 0, got {ranges}")
    if not all(map(math.isfinite, bearings.tolist())):
        raise MeasurementError(f"bearings: expected finite values, got {bearings}")
    if min(signatures.tolist()) < -1:
        raise MeasurementError(f"signatures: expected values >= -1, got {signatures}")


@dataclass(frozen=True, slots=True)
class Measurements:
    """The landmark detections of one step, in the robot frame at the end of the step.

    Attributes:
        ranges: (k,) distances to the landmarks [m], finite and >= 0.
        bearings: (k,) angles to the landmarks [rad] in the robot frame, counter-clockwise from
            the robot's heading, finite (not necessarily wrapped).
        signatures: (k,) int64 identities as reported by the sensor; -1 = unidentified.

    ``k`` may be 0. Construction copies the arrays, validates shapes and values and raises
    :class:`~estimators.errors.MeasurementError` naming the offending field; estimators take
    a ``Measurements`` as validated.
    """

    ranges: np.ndarray
    bearings: np.ndarray
    signatures: np.ndarray

    def __post_init__(self) -> None:
        ranges = _as_float_vector(self.ranges, "ranges")
        bearings = _as_float_vector(self.bearings, "bearings")
        signatures = _as_signatures(self.signatures)
        if not ranges.shape == bearings.shape == signatures.shape:
            raise MeasurementError(
                "ranges, bearings and signatures must have the same length, got "
                f"{ranges.shape[0]}, {bearings.shape[0]} and {signatures.shape[0]}"
            )
        _check_values(ranges, bearings, signatures)
        object.__setattr__(self, "ranges", ranges)
        object.__setattr__(self, "bearings", bearings)
        object.__setattr__(self, "signatures", signatures)

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    @classmethod
    def empty(cls) -> Measurements:
        return cls(np.empty(0), np.empty(0), np.empty(0, dtype=np.int64))

    @classmethod
    def _of_arrays(
        cls, ranges: np.ndarray, bearings: np.ndarray, signatures: np.ndarray
    ) -> Measurements:
        """Arrays of this class's dtypes and one length (k,), owned by the new object: only
        their values are checked, nothing is copied."""
        _check_values(ranges, bearings, signatures)
        measurements = object.__new__(cls)
        object.__setattr__(measurements, "ranges", ranges)
        object.__setattr__(measurements, "bearings", bearings)
        object.__setattr__(measurements, "signatures", signatures)
        return measurements

    @classmethod
    def from_observation(cls, observation: Mapping[str, Any]) -> Measurements:
        """The valid detections of one env observation (the Dict of ``slam_env``'s contract:
        keys ``range``, ``bearing``, ``signature``, ``valid``, each of shape (K,)).

        The valid slots are picked out (new arrays) and checked once, as construction would;
        a step without detections gives one shared empty instance (it holds nothing)."""
        ranges, bearings, signatures, flags = _observation_arrays(observation)
        slots = flags.tolist()
        unset = slots.count(0)
        if unset == len(slots):
            return _NO_MEASUREMENTS
        if unset + slots.count(1) != len(slots):
            raise MeasurementError(f"valid: expected 0 or 1 in every slot, got {flags}")
        chosen = flags.nonzero()[0]
        ranges, bearings, signatures = ranges[chosen], bearings[chosen], signatures[chosen]
        if ranges.dtype == bearings.dtype == np.float64 and signatures.dtype == np.int64:
            return cls._of_arrays(ranges, bearings, signatures)
        return cls(ranges, bearings, signatures)  # other dtypes: converted and checked


def _observation_arrays(
    observation: Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The observation's (range, bearing, signature, valid) arrays, of one shape (K,). Called
    at every step: plain statements, as generators and unpacking would double its cost."""
    try:
        ranges = observation["range"]
        bearings = observation["bearing"]
        signatures = observation["signature"]
        flags = np.asarray(observation["valid"])
    except KeyError:
        missing = [key for key in OBSERVATION_KEYS if key not in observation]
        raise MeasurementError(f"observation: missing keys {missing}") from None
    shape = flags.shape
    if (
        isinstance(ranges, np.ndarray)
        and isinstance(bearings, np.ndarray)
        and isinstance(signatures, np.ndarray)
        and len(shape) == 1
        and ranges.shape == bearings.shape == signatures.shape == shape
    ):
        return ranges, bearings, signatures, flags
    if flags.ndim != 1:
        raise MeasurementError(f"valid: expected shape (K,), got {flags.shape}")
    values = [np.asarray(value) for value in (ranges, bearings, signatures)]
    for key, array in zip(OBSERVATION_KEYS, values, strict=False):
        if array.shape != shape:
            raise MeasurementError(f"{key}: expected shape {shape} like 'valid', got {array.shape}")
    return values[0], values[1], values[2], flags


_NO_MEASUREMENTS = Measurements.empty()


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
        of the previous pose. An estimator may also take the keyword ``extra_variance``
        ((3,) or None, :data:`ODOMETRY_EXTRA_VARIANCE`); :func:`step` passes it where given."""

    def update(self, measurements: Measurements) -> None:
        """Measurement step with the detections of the current step (possibly none)."""

    def estimate(self) -> SlamEstimate:
        """The current belief."""


def step(
    estimator: Estimator,
    odometry: np.ndarray | None,
    measurements: Measurements,
    extra_variance: np.ndarray | None = None,
) -> SlamEstimate:
    """One step of the protocol, the way every driver of an estimator takes it:
    ``predict(odometry)`` (not for the reset pair, whose ``odometry`` is None), then
    ``update(measurements)``, then ``estimate()``.

    Args:
        estimator: any object with the :class:`Estimator` methods, already ``reset``.
        odometry: (3,) measured (dx, dy, dtheta) [m, m, rad] since the previous step, or None
            for the first observation after ``reset``.
        measurements: the step's detections.
        extra_variance: the step's :data:`ODOMETRY_EXTRA_VARIANCE` (3,) or None; passed as
            ``predict(odometry, extra_variance=...)`` to an estimator whose ``predict`` takes
            that keyword (the built-ins do), left out for one that does not.

    Returns:
        The estimate after the step.
    """
    if odometry is not None:
        if extra_variance is not None and _takes_extra_variance(type(estimator)):
            estimator.predict(odometry, extra_variance=extra_variance)
        else:
            estimator.predict(odometry)
    estimator.update(measurements)
    return estimator.estimate()


def odometry_extra_variance(observation: Mapping[str, Any]) -> np.ndarray | None:
    """The :data:`ODOMETRY_EXTRA_VARIANCE` (3,) of one observation, or None where it has none
    or it is all zero."""
    value = observation.get(ODOMETRY_EXTRA_VARIANCE)
    if value is None:
        return None
    value = np.asarray(value, dtype=np.float64)
    return value if value.any() else None


@functools.cache
def _takes_extra_variance(kind: type) -> bool:
    predict = getattr(kind, "predict", None)
    try:
        parameters = inspect.signature(predict).parameters
    except (TypeError, ValueError):
        return False
    return "extra_variance" in parameters or any(
        p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()
    )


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
