"""The range-bearing measurements against ground truth: their noise as the estimators model
it, the range's dependence on the bearing, its bias per landmark, the outliers.

Every detection of a known landmark at a step with a true pose gives the errors
e_r = r - r_true and e_phi = wrap(phi - phi_true), r_true and phi_true seen from the step's true
pose: the pose the observation contract reads measurements at (the end of the step), so the
fit sees everything an estimator has to live with (the sensor, the motion compensation, the
truth's own noise). The estimators' model (``estimators.models.measurement_coefficients``,
``noise_reading = "std"``) is e_r ~ N(0, (range_noise r)^2 + min_range_noise^2) and
e_phi ~ N(0, bearing_noise^2), fitted by the robust likelihood of
:mod:`slam_env.calibration.robust` (r at the true range: the estimators evaluate it at the
predicted one, which is within centimetres).

Range errors that one landmark shares over a run (a bias) are reported per landmark and split
from the rest: ``range_noise`` is the spread of the relative error around each landmark's own
median in each dataset, ``range_bias_noise`` the spread of those medians beyond what their
sampling explains (the estimators add the two in quadrature).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slam_env.calibration.robust import OUTLIER_SIGMAS, Term, fit, robust_std
from slam_env.dataset import Dataset
from slam_env.errors import CalibrationError
from slam_env.se2 import wrap_angles

MIN_LANDMARK_DETECTIONS = 20
"""A landmark's range bias is reported from this many detections in a dataset on."""
SCALES = (1, 10, 30, 100)
"""Time scales [detections of one landmark] the measurement noise is reported at."""


@dataclass(frozen=True)
class Detections:
    """The detections of known landmarks at steps with a true pose, of one or more datasets.

    Attributes:
        ranges, bearings: (N,) measured [m], [rad].
        true_ranges, true_bearings: (N,) from the step's true pose [m], [rad].
        landmarks: (N,) the landmark id (signature); dataset: (N,) the dataset's index;
        steps: (N,) the step's index in its dataset.
    """

    ranges: np.ndarray
    bearings: np.ndarray
    true_ranges: np.ndarray
    true_bearings: np.ndarray
    landmarks: np.ndarray
    dataset: np.ndarray
    steps: np.ndarray

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    @property
    def range_errors(self) -> np.ndarray:
        return self.ranges - self.true_ranges

    @property
    def relative_range_errors(self) -> np.ndarray:
        return self.range_errors / self.true_ranges

    @property
    def bearing_errors(self) -> np.ndarray:
        return wrap_angles(self.bearings - self.true_bearings)


def detections(datasets: Sequence[Dataset]) -> Detections:
    """The detections of ``datasets`` that ground truth can be compared with."""
    parts = []
    for index, dataset in enumerate(datasets):
        valid = np.asarray(dataset.observations["valid"]) == 1
        steps, slots = np.nonzero(valid)
        signatures = np.asarray(dataset.observations["signature"])[steps, slots]
        ids = np.asarray(dataset.landmark_ids, dtype=np.int64)
        if not ids.size:
            continue
        order = np.argsort(ids)
        column = order[np.searchsorted(ids[order], signatures).clip(0, ids.size - 1)]
        known = ids[column] == signatures
        pose = np.asarray(dataset.infos["pose"])[steps]
        delta = np.asarray(dataset.landmark_positions)[column] - pose[:, :2]
        true_range = np.hypot(delta[:, 0], delta[:, 1])
        true_bearing = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - pose[:, 2])
        keep = known & np.isfinite(true_range) & np.isfinite(true_bearing) & (true_range > 0)
        parts.append(
            (
                np.asarray(dataset.observations["range"])[steps, slots][keep],
                np.asarray(dataset.observations["bearing"])[steps, slots][keep],
                true_range[keep],
                true_bearing[keep],
                signatures[keep],
                np.full(int(keep.sum()), index),
                steps[keep],
            )
        )
    found = (
        Detections(*(np.concatenate(column) for column in zip(*parts, strict=True)))
        if parts
        else None
    )
    if found is None or not len(found):
        raise CalibrationError(
            "no detection of a landmark with a known position at a step with a true pose"
        )
    return found


@dataclass(frozen=True)
class MeasurementNoise:
    """The fitted measurement noise.

    Attributes:
        detections: how many detections were fitted.
        range_noise: sigma_r as a fraction of the range (around each landmark's own bias).
        range_bias_noise: the spread of the per-landmark range biases (a fraction).
        min_range_noise: [m] the floor added in quadrature.
        bearing_noise: [rad].
        range_outlier_rate, bearing_outlier_rate: fractions beyond 5 robust sigma.
        range_outliers, bearing_outliers: their counts.
        pooled_range_noise: sigma_r of all range errors pooled, biases included.
    """

    detections: int
    range_noise: float
    range_bias_noise: float
    min_range_noise: float
    bearing_noise: float
    range_outlier_rate: float
    bearing_outlier_rate: float
    range_outliers: int
    bearing_outliers: int
    pooled_range_noise: float


@dataclass(frozen=True)
class LandmarkBias:
    """One landmark's relative range error: the median (r - r_true) / r_true over its
    detections, pooled over the datasets and in each."""

    landmark: int
    detections: int
    pooled: float
    per_dataset: dict[int, float]


@dataclass(frozen=True)
class BearingCurve:
    """The relative range error against the bearing: offset + curvature phi^2, fitted by
    least squares with the outliers trimmed (``mrclam_models.RangeBias`` takes it out).

    Attributes:
        offset, curvature: the fit.
        residual_spread: the relative error's robust standard deviation with the curve
            taken out; raw_spread: without.
        bearing_limit: [rad] the largest |phi| of the detections (the curve holds up to it).
    """

    offset: float
    curvature: float
    residual_spread: float
    raw_spread: float
    bearing_limit: float


def fit_measurement_noise(data: Detections) -> MeasurementNoise:
    """The measurement noise of ``data`` (module docstring)."""
    if len(data) < 10:
        raise CalibrationError(f"{len(data)} detections with ground truth: too few to fit")
    relative = data.relative_range_errors
    centred = relative - _group_medians(relative, data)
    range_fit = fit(
        centred * data.true_ranges,
        (Term(0, 0, (data.true_ranges**2)[:, None, None]), Term(1, 1, np.ones((len(data), 1, 1)))),
        np.array([max(robust_std(centred), 1e-3), 1e-2]),
    )
    pooled = fit(
        data.range_errors,
        (Term(0, 0, (data.true_ranges**2)[:, None, None]), Term(1, 1, np.ones((len(data), 1, 1)))),
        np.array([max(robust_std(relative), 1e-3), 1e-2]),
    )
    bearing_fit = fit(
        data.bearing_errors,
        (Term(0, 0, np.ones((len(data), 1, 1))),),
        np.array([max(robust_std(data.bearing_errors), 1e-4)]),
    )
    return MeasurementNoise(
        detections=len(data),
        range_noise=float(range_fit.theta[0]),
        range_bias_noise=_bias_spread(data, range_fit.inlier, float(range_fit.theta[0])),
        min_range_noise=float(range_fit.theta[1]),
        bearing_noise=float(bearing_fit.theta[0]),
        range_outlier_rate=pooled.outlier_rate,
        bearing_outlier_rate=bearing_fit.outlier_rate,
        range_outliers=int((~pooled.inlier).sum()),
        bearing_outliers=int((~bearing_fit.inlier).sum()),
        pooled_range_noise=float(pooled.theta[0]),
    )


@dataclass(frozen=True)
class TimeScale:
    """How much the measurement errors of one landmark share over ``detections`` consecutive
    detections in a dataset: ``range`` and ``bearing`` are sqrt(m var(mean of m normalised
    errors)) over blocks of m detections (1 for independent errors; above 1, a white-noise
    filter that averages m detections needs its sigmas multiplied by this to be honest).

    Attributes:
        detections: m.
        blocks: how many blocks of m detections there were.
        range, bearing: the factors.
    """

    detections: int
    blocks: int
    range: float
    bearing: float

    @property
    def resolution(self) -> float:
        """Two standard errors of a factor from ``blocks`` blocks (m var is a mean of
        ``blocks`` chi-square(1) values): a factor within 1 + this of 1 is no evidence of
        correlation."""
        return 2.0 / math.sqrt(2.0 * self.blocks)

    def significant(self, factor: float) -> float:
        """``factor`` where the data show it above 1, else 1."""
        return factor if factor > 1.0 + self.resolution else 1.0


def time_scales(data: Detections, noise: MeasurementNoise) -> list[TimeScale]:
    """The :class:`TimeScale` factors at ``SCALES``, the errors normalised by the white fit
    ``noise`` (range: around each landmark's bias removed only by that normalisation, i.e. the
    biases count) and the outliers of the white fit left out."""
    sigma_r = np.sqrt(
        (noise.range_noise**2 + noise.range_bias_noise**2) * data.true_ranges**2
        + noise.min_range_noise**2
    )
    range_z = data.range_errors / sigma_r
    bearing_z = data.bearing_errors / noise.bearing_noise
    limit = OUTLIER_SIGMAS
    inlier = (np.abs(range_z) <= limit) & (np.abs(bearing_z) <= limit)
    groups = _groups(data)
    result = []
    for m in SCALES:
        range_means, bearing_means = [], []
        for g in range(groups.max() + 1):
            chosen = np.flatnonzero((groups == g) & inlier)
            blocks = chosen.size // m
            if blocks:
                index = chosen[: blocks * m].reshape(blocks, m)
                range_means.append(range_z[index].mean(axis=1))
                bearing_means.append(bearing_z[index].mean(axis=1))
        if not range_means:
            continue
        range_means = np.concatenate(range_means)
        bearing_means = np.concatenate(bearing_means)
        result.append(
            TimeScale(
                detections=m,
                blocks=int(range_means.size),
                range=float(math.sqrt(m * np.mean(range_means**2))),
                bearing=float(math.sqrt(m * np.mean(bearing_means**2))),
            )
        )
    return result


def mean_earlier_detections(data: Detections) -> float:
    """How many earlier detections of the same landmark in the same dataset a detection has,
    on average: sum N (N - 1) / 2 / sum N over the (dataset, landmark) pairs with N detections.
    The number of detections of one landmark an estimator has combined when it meets the next:
    the span of the measurement noise's time scale."""
    counts = np.bincount(_groups(data)).astype(np.float64)
    return float((counts * (counts - 1) / 2).sum() / counts.sum())


def _groups(data: Detections) -> np.ndarray:
    """(N,) an index per (dataset, landmark) pair."""
    pairs = (
        data.dataset.astype(np.int64) * (int(data.landmarks.max(initial=0)) + 1) + data.landmarks
    )
    return np.unique(pairs, return_inverse=True)[1]


def _group_medians(values: np.ndarray, data: Detections) -> np.ndarray:
    """(N,) the median of ``values`` over each detection's (dataset, landmark) pair."""
    groups = _groups(data)
    medians = np.array([np.median(values[groups == g]) for g in range(groups.max() + 1)])
    return medians[groups]


def _bias_spread(data: Detections, inlier: np.ndarray, range_noise: float) -> float:
    """The standard deviation of the (dataset, landmark) median relative range errors beyond
    their sampling noise (the median of n Gaussian values has variance pi/2 sigma^2 / n)."""
    groups = _groups(data)
    relative = data.relative_range_errors
    medians, sampling = [], []
    for g in range(groups.max() + 1):
        chosen = (groups == g) & inlier
        count = int(chosen.sum())
        if count >= MIN_LANDMARK_DETECTIONS:
            medians.append(np.median(relative[chosen]))
            sampling.append(0.5 * math.pi * range_noise**2 / count)
    if len(medians) < 2:
        return 0.0
    excess = float(np.var(medians, ddof=1)) - float(np.mean(sampling))
    return math.sqrt(max(excess, 0.0))


def landmark_biases(data: Detections) -> list[LandmarkBias]:
    """Per landmark, the median relative range error pooled and per dataset (each from
    ``MIN_LANDMARK_DETECTIONS`` detections on)."""
    relative = data.relative_range_errors
    result = []
    for landmark in np.unique(data.landmarks).tolist():
        chosen = data.landmarks == landmark
        per_dataset = {}
        for index in np.unique(data.dataset[chosen]).tolist():
            own = chosen & (data.dataset == index)
            if own.sum() >= MIN_LANDMARK_DETECTIONS:
                per_dataset[int(index)] = float(np.median(relative[own]))
        result.append(
            LandmarkBias(
                int(landmark), int(chosen.sum()), float(np.median(relative[chosen])), per_dataset
            )
        )
    return result


def bearing_curve(data: Detections) -> BearingCurve:
    """The relative range error against the bearing (:class:`BearingCurve`)."""
    relative = data.relative_range_errors
    design = np.stack((np.ones(len(data)), data.bearings**2), axis=1)
    keep = np.ones(len(data), dtype=bool)
    for _ in range(10):
        coefficients = np.linalg.lstsq(design[keep], relative[keep], rcond=None)[0]
        residual = relative - design @ coefficients
        updated = np.abs(residual - np.median(residual)) <= OUTLIER_SIGMAS * robust_std(residual)
        if np.array_equal(updated, keep):
            break
        keep = updated
    return BearingCurve(
        offset=float(coefficients[0]),
        curvature=float(coefficients[1]),
        residual_spread=robust_std(residual),
        raw_spread=robust_std(relative),
        bearing_limit=float(np.abs(data.bearings).max()),
    )
