"""The calibration of one or more datasets with ground truth: every fit of
:mod:`~slam_env.calibration.odometry` and :mod:`~slam_env.calibration.measurements`, the time
scale the estimators get, and the estimator table that results (docs/calibration.md).

The time scale. Odometry and measurement errors on real logs are correlated in time, so a
white-noise model fitted over one step (or one detection) understates what the errors add up to
over the spans an estimator combines them over; fitted over longer windows the coefficients
grow. The table takes each at the span the data give the estimators:

- the odometry noise at the window nearest (on a log scale) to the mean span since the last
  detection (``odometry.mean_span_without_detection``: on MRCLAM 6, 84 steps: 100);
- the measurement noise at the scale nearest to the mean number of earlier detections of the
  same landmark (``measurements.mean_earlier_detections``: on MRCLAM 6, 136: 100), the white
  fit multiplied by that scale's factors where they exceed 1 by more than their resolution.

Windows and scales with fewer than ``MIN_WINDOWS`` samples are not used. On simulated data the
errors are white: every window gives the same coefficients and the factors are 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

import estimators
from estimators.config import MotionParameters
from slam_env.calibration import measurements as meas
from slam_env.calibration import odometry as odo
from slam_env.calibration.robust import covariances
from slam_env.dataset import Dataset
from slam_env.errors import CalibrationError

MIN_WINDOWS = 50
"""Fewest windows (odometry) or blocks (measurements) a time scale is used from."""
SCALE_WINDOW = 10
"""[steps] The window the scale errors per motion kind and the gap model are reported at: long
enough for the robot's lag behind its commands to even out inside a window, short enough for
windows of one kind of motion to be common."""

MOTION_TABLE = ("motion_noise", "turn_noise", "drift_noise")
MEASUREMENT_TABLE = ("range_noise", "range_bias_noise", "min_range_noise", "bearing_noise")
MEASUREMENT_TABLE = ("range_noise", "range_bias_noise", "min_range_noise", "bearing_noise")
FIXED_TABLE = {"motion_model": "odometry", "noise_reading": "std"}


@dataclass(frozen=True)
class Residuals:
    """The errors the fits saw, for figures (``slam-env calibrate --plot``).

    Attributes:
        relative_range: (N,) (r - r_true) / r_true per detection; bearings: (N,) the measured
            bearing [rad]; true_ranges: (N,) [m]; bearing_errors: (N,) [rad].
        odometry: per window length n, (W, 3) the window errors divided by the fitted model's
            standard deviations (each component on its own).
        window_turns: per n, (W,) the odometry's turn in the window [rad], signed.
        window_heading_errors: per n, (W,) the heading error [rad].
    """

    relative_range: np.ndarray
    bearings: np.ndarray
    true_ranges: np.ndarray
    bearing_errors: np.ndarray
    odometry: dict[int, np.ndarray]
    window_turns: dict[int, np.ndarray]
    window_heading_errors: dict[int, np.ndarray]


@dataclass(frozen=True)
class Calibration:
    """What :func:`calibrate` found (the fields are the fits of the modules named).

    Attributes:
        names: the datasets' names; dt: their step length [s].
        steps: motion steps with a true pose at both ends; detections: with ground truth.
        motion: one ``odometry.MotionNoise`` per ``odometry.WINDOWS`` length with at least
            ``MIN_WINDOWS`` windows (the shortest always).
        window: the length the table uses; span: the mean span since the last detection
            [steps] it was chosen by.
        scale_errors: ``odometry.ScaleError`` per motion kind (windows of ``SCALE_WINDOW``).
        gaps: the ``odometry.GapFit`` (None without gaps in the records).
        lag: the ``odometry.Lag``.
        measurement: the white ``measurements.MeasurementNoise``.
        time_scales: the ``measurements.TimeScale`` factors; detections_used: the scale the
            table uses; earlier: the mean number of earlier detections it was chosen by.
        curve: the ``measurements.BearingCurve``.
        landmarks: the ``measurements.LandmarkBias`` per landmark.
        importer: what the datasets' importer applied (``source.commands`` and
            ``source.range_bias`` of MRCLAM files), None where it records none.
        residuals: the errors behind the fits (:class:`Residuals`).
        settings: per estimator, the parameters of the datasets' own defaults that no fit
            here replaces and every dataset sets alike (an association quantile an importer
            chose): the tables keep them.
    """

    names: list[str]
    dt: float
    steps: int
    detections: int
    motion: list[odo.MotionNoise]
    window: int
    span: float
    scale_errors: list[odo.ScaleError]
    gaps: odo.GapFit | None
    lag: odo.Lag
    measurement: meas.MeasurementNoise
    time_scales: list[meas.TimeScale]
    detections_used: int
    earlier: float
    curve: meas.BearingCurve
    landmarks: list[meas.LandmarkBias]
    importer: dict[str, Any] | None = field(default=None)
    residuals: Residuals | None = field(default=None, repr=False)
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def used_motion(self) -> odo.MotionNoise:
        return next(m for m in self.motion if m.steps == self.window)

    @property
    def used_time_scale(self) -> meas.TimeScale:
        return next(t for t in self.time_scales if t.detections == self.detections_used)

    def noise(self) -> dict[str, float]:
        """The noise parameters the estimators get (``noise_reading = "std"``): the odometry
        noise at ``window`` steps; the measurement noise at ``detections_used`` detections,
        the white fit times the time scale's factors, with ``range_noise`` the white part and
        ``range_bias_noise`` the rest of the range's share."""
        white = self.measurement
        scale = self.used_time_scale
        range_factor = scale.significant(scale.range)
        total = range_factor * math.hypot(white.range_noise, white.range_bias_noise)
        values = dict(self.used_motion.values)
        values.update(
            range_noise=white.range_noise,
            range_bias_noise=math.sqrt(max(total**2 - white.range_noise**2, 0.0)),
            min_range_noise=range_factor * white.min_range_noise,
            bearing_noise=scale.significant(scale.bearing) * white.bearing_noise,
        )
        return values

    def estimator_tables(self) -> dict[str, dict[str, Any]]:
        """``[estimators.<name>]`` tables: for every registered estimator, the calibrated
        parameters it takes (dead reckoning the motion noise, the mapping estimators all),
        rounded to 4 significant digits, beside the data's own :attr:`settings`."""
        noise = {key: float(f"{value:.4g}") for key, value in self.noise().items()}
        tables = {}
        for name in estimators.names():
            accepted = estimators.parameters(name)
            table = {key: value for key, value in FIXED_TABLE.items() if key in accepted}
            table.update(self.settings.get(name, {}))
            table.update({key: value for key, value in noise.items() if key in accepted})
            if any(key in accepted for key in MOTION_TABLE):
                tables[name] = table
        return tables

    def importer_model(self) -> dict[str, dict[str, float]] | None:
        """For MRCLAM datasets, the command model and range bias that would leave the residual
        errors this calibration found at zero: the applied ones corrected by the lag, the scale
        errors, the gap fit and the range's bearing curve (one round of the procedure in
        docs/calibration.md). None for other datasets."""
        if self.importer is None:
            return None
        applied = dict(self.importer.get("commands", {}))
        kinds = {error.kind: error for error in self.scale_errors}
        commands = dict(applied)
        commands["delay"] = applied.get("delay", 0.0) + self.lag.seconds
        if math.isfinite(kinds["driving"].forward):
            commands["driving_gain"] = applied.get("driving_gain", 1.0) * kinds["driving"].forward
        if math.isfinite(kinds["turning"].forward):
            commands["turning_gain"] = applied.get("turning_gain", 1.0) * kinds["turning"].forward
        if math.isfinite(kinds["turning"].turn):
            commands["turn_gain"] = applied.get("turn_gain", 1.0) * kinds["turning"].turn
        if self.gaps is not None:
            commands["gap_scale"] = self.gaps.scale
            commands["gap_distance_noise"] = self.gaps.distance_noise
            commands["gap_turn_noise"] = self.gaps.turn_noise
        bias = dict(self.importer.get("range_bias", {}))
        range_bias = {
            "offset": bias.get("offset", 0.0) + self.curve.offset,
            "curvature": bias.get("curvature", 0.0) + self.curve.curvature,
            "bearing_limit": round(self.curve.bearing_limit, 2),
        }
        return {"commands": commands, "range_bias": range_bias}


def calibrate(datasets: Sequence[Dataset]) -> Calibration:
    """Fit the estimators' noise parameters to ``datasets`` (with dense ground truth: pose,
    heading and landmarks), robustly, at every time scale (module docstring).

    Raises:
        CalibrationError: no dataset, datasets of different step lengths, no ground truth, or
            too little data for a fit (the message says which).
    """
    datasets = list(datasets)
    if not datasets:
        raise CalibrationError("calibrate: expected at least one dataset")
    for dataset in datasets:
        _check_truth(dataset)
    steps = {float(d.dt) for d in datasets}
    if len(steps) > 1:
        raise CalibrationError(
            f"datasets of different step lengths ({', '.join(f'{s:g} s' for s in sorted(steps))})"
            ": the odometry noise per step would mean different things; import them with one dt"
        )
    motion = []
    windows_at: dict[int, odo.Windows] = {}
    for n in odo.WINDOWS:
        data = odo.windows(datasets, n)
        if (
            n == min(odo.WINDOWS)
            or int(((data.distance > 0) | (data.turn > 0)).sum()) >= MIN_WINDOWS
        ):
            windows_at[n] = data
            motion.append(odo.fit_motion_noise(data))
    counts = {fit.steps: fit.windows for fit in motion}
    span = odo.mean_span_without_detection(datasets)
    window = nearest([n for n in counts if counts[n] >= MIN_WINDOWS], span)
    at_scale = windows_at[SCALE_WINDOW] if SCALE_WINDOW in windows_at else windows_at[window]
    scale_noise = next(m for m in motion if m.steps == at_scale.steps)
    found = meas.detections(datasets)
    white = meas.fit_measurement_noise(found)
    time_scales = meas.time_scales(found, white)
    usable = [t.detections for t in time_scales if t.blocks >= MIN_WINDOWS]
    earlier = meas.mean_earlier_detections(found)
    return Calibration(
        names=[str(d.name) for d in datasets],
        dt=steps.pop(),
        steps=counts[min(counts)],
        detections=len(found),
        motion=motion,
        window=window,
        span=span,
        scale_errors=odo.scale_errors(at_scale),
        gaps=odo.fit_gaps(at_scale, scale_noise, _applied_gap_scale(datasets)),
        lag=odo.odometry_lag(datasets),
        measurement=white,
        time_scales=time_scales,
        detections_used=nearest(usable, earlier),
        earlier=earlier,
        curve=meas.bearing_curve(found),
        landmarks=meas.landmark_biases(found),
        importer=_importer(datasets),
        settings=_settings(datasets),
        residuals=Residuals(
            relative_range=found.relative_range_errors,
            bearings=found.bearings,
            true_ranges=found.true_ranges,
            bearing_errors=found.bearing_errors,
            odometry={m.steps: _normalised(windows_at[m.steps], m) for m in motion},
            window_turns={n: w.odometry[:, 2] for n, w in windows_at.items()},
            window_heading_errors={n: w.errors[:, 2] for n, w in windows_at.items()},
        ),
    )


def _normalised(data: odo.Windows, noise: odo.MotionNoise) -> np.ndarray:
    """(W, 3) the window errors over the fitted model's standard deviations (NaN where the
    model has none: windows in which the odometry stands still)."""
    theta = np.array([noise.values[name] for name in odo.MOTION_PARAMETERS])
    sigma = covariances(data.terms, theta, data.extra)
    deviation = np.sqrt(np.diagonal(sigma, axis1=1, axis2=2))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(deviation > 1e-6, data.errors / deviation, np.nan)


def nearest(choices: Sequence[int], span: float) -> int:
    """The one of ``choices`` nearest to ``span`` on a log scale (1 where there are none)."""
    if not choices:
        return 1
    return min(choices, key=lambda n: abs(math.log(n) - math.log(max(span, 1.0))))


def _check_truth(dataset: Dataset) -> None:
    truth = dataset.ground_truth
    name = dataset.name
    if truth.get("pose") != "dense" or not truth.get("heading", True):
        raise CalibrationError(
            f"{name}: calibration needs dense ground truth with headings (ground_truth.pose is "
            f"{truth.get('pose')!r}, heading {truth.get('heading', True)!r})"
        )
    if not truth.get("landmarks") or not np.isfinite(dataset.landmark_positions).all(axis=1).any():
        raise CalibrationError(f"{name}: calibration needs the true landmark positions")


def _applied_gap_scale(datasets: Sequence[Dataset]) -> float:
    """The ``gap_scale`` the datasets' importer applied (1: the held command), which must be
    one and the same for the gap fit to mean anything."""
    applied = {float(d.source.get("commands", {}).get("gap_scale", 1.0)) for d in datasets}
    if len(applied) > 1:
        raise CalibrationError(
            f"datasets imported with different gap models (gap_scale {sorted(applied)}): "
            "calibrate them apart"
        )
    return applied.pop()


def _settings(datasets: Sequence[Dataset]) -> dict[str, dict[str, Any]]:
    """Per estimator, the datasets' default parameters that calibration does not replace (it
    replaces the whole motion model and the measurement noise) and every dataset sets to one
    value."""
    written = {parameter.name for parameter in fields(MotionParameters)} | {*MEASUREMENT_TABLE}
    tables = [d.estimator_defaults for d in datasets]
    settings = {}
    for name in set.intersection(*(set(table) for table in tables)):
        keys = set.intersection(*(set(table[name]) for table in tables)) - written
        same = {key for key in keys if all(t[name][key] == tables[0][name][key] for t in tables)}
        if same:
            settings[name] = {key: tables[0][name][key] for key in sorted(same)}
    return settings


def _importer(datasets: Sequence[Dataset]) -> dict[str, Any] | None:
    models = [
        {key: d.source[key] for key in ("commands", "range_bias") if key in d.source}
        for d in datasets
    ]
    if not all(models):
        return None
    if any(model != models[0] for model in models[1:]):
        raise CalibrationError(
            "datasets imported with different command or range models: calibrate them apart"
        )
    return models[0]


def as_plain(value: Any) -> Any:
    """A calibration's parts as JSON-ready values (dataclasses as dicts, NaN as None)."""
    if isinstance(value, Residuals):
        return None  # arrays for figures, not for the record
    if hasattr(value, "__dataclass_fields__"):
        return {key: as_plain(getattr(value, key)) for key in value.__dataclass_fields__}
    if isinstance(value, Mapping):
        return {str(key): as_plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [as_plain(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, np.generic):
        return as_plain(value.item())
    return value
