"""The simulator's camera and error-model parameters fitted from datasets with ground truth
(``slam-env calibrate --scenario-tables``, docs/calibration.md, "The simulator's tables"): the
camera's field of view, range limits and frame rate, the detection probability against range,
the range bias per landmark, the outliers and the clutter, the odometry's scale per motion kind,
its time-correlated (Gauss-Markov) part, its heading bias per metre and its gaps. Written as
the scenario tables ``[sensor]``, ``[sensor.range_bias]``, ``[sensor.outliers]``,
``[sensor.clutter]``, ``[sensor.detection_falloff]``, ``[odometry]``, ``[odometry.scale]``,
``[odometry.correlated]``, ``[odometry.heading_bias]`` and ``[odometry.gaps]``
(``scenarios/mrclam.toml`` is this on MRCLAM 6 robots 1-3).

Every fit is a fixed rule on pooled data; nothing is chosen per dataset.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize

from slam_env.calibration import measurements as meas
from slam_env.calibration import odometry as odo
from slam_env.calibration.calibrate import SCALE_WINDOW, Calibration
from slam_env.calibration.robust import OUTLIER_SIGMAS, robust_std
from slam_env.dataset import Dataset
from slam_env.errors import CalibrationError
from slam_env.se2 import wrap_angles

VIEW_QUANTILE = 0.005
"""The share of detections left outside the measured limits at each end: the field of view is
twice the larger of |bearing| at this quantile and at 1 - it, the range limits the true ranges'
quantiles."""
CLUTTER_RANGE_ERROR = 0.5
"""A detection whose range is off by more than this fraction of the true range, or whose
bearing is off by more than :data:`CLUTTER_BEARING_ERROR`, is not of the landmark it names: a
false detection (clutter)."""
CLUTTER_BEARING_ERROR = 0.2
"""[rad] See :data:`CLUTTER_RANGE_ERROR`."""
RANGE_BINS = 12
"""Bins of the true range between the range limits for the detection probability."""
MIN_BIN_VIEWS = 50
"""Fewest steps with a landmark in view a range bin is fitted from."""
HEADING_BIAS_WINDOW = 100
"""[steps] the windows the heading bias per metre is fitted over: long against the robot's lag
behind its commands (a turn's error within a window then evens out), short enough for a run to
hold about a hundred of them."""
MIN_BIAS_WINDOWS = 20
"""Fewest windows a dataset's heading bias is fitted from."""


@dataclass(frozen=True)
class SimulatorFit:
    """What :func:`fit_simulator` found.

    Attributes:
        fov: [rad] the field of view; min_range, max_range: [m] the range limits.
        frame_interval: [s] the median interval between camera frames (distinct detection
            times).
        falloff: (detection probability at short range, midpoint [m], width [m]) of the
            logistic ``p / (1 + exp((r - midpoint) / width))`` per frame; bins: (B, 3) the
            range bin centres [m], the measured probability per frame and the steps in view.
        clutter_rate: false detections per frame; clutter: how many.
        outlier_rate, outlier_range, outlier_bearing: the share of the remaining detections
            beyond 5 sigma, the rms of their relative range errors and bearing errors [rad].
        range_bias_std: [m] the per-landmark range biases' spread at the median true range.
        correlation_time: [s] tau of the Gauss-Markov odometry error; correlated_std: its
            stationary standard deviation (forward [m/s], sideways [m/s], turn [rad/s]);
            growth: (n, heading variance [rad^2], forward variance [m^2], fitted heading
            variance) per window length.
        scales: (dx, dy, dtheta) odometry / truth per motion kind.
        gap_rate: [1/s] gaps per recorded second; gap_length: their mean length [steps].
        shared_bearing_std: [rad] the bearing error shared by the detections of a step
            (:func:`_shared_bearing`); shared_bearing_time: [s] its correlation time.
        heading_bias: (D, 2) per dataset the heading error per metre driven [rad/m] and its
            standard error (:func:`fit_heading_bias`); heading_bias_mean, heading_bias_std:
            [rad/m] their mean and the spread of the true constants across the datasets.
    """

    fov: float
    min_range: float
    max_range: float
    frame_interval: float
    falloff: tuple[float, float, float]
    bins: np.ndarray
    clutter_rate: float
    clutter: int
    outlier_rate: float
    outlier_range: float
    outlier_bearing: float
    range_bias_std: float
    correlation_time: float
    correlated_std: tuple[float, float, float]
    growth: np.ndarray
    scales: dict[str, tuple[float, float, float]]
    gap_rate: float
    gap_length: float
    shared_bearing_std: float
    shared_bearing_time: float
    heading_bias: np.ndarray
    heading_bias_mean: float
    heading_bias_std: float


SHARED_BEARING_LAGS = 30
"""[steps] the lags the shared bearing error's autocovariance is fitted over (3 s at 0.1 s)."""
MIN_LAG_PAIRS = 20
"""Pairs of steps with detections a lag needs to be fitted."""


def fit_simulator(datasets: Sequence[Dataset], calibration: Calibration) -> SimulatorFit:
    """The simulator's parameters from ``datasets`` (dense truth) and their ``calibration``
    (:func:`~slam_env.calibration.calibrate`: its white noise and scale errors)."""
    found = meas.detections(datasets)
    relative, bearing_errors = found.relative_range_errors, found.bearing_errors
    clutter = (np.abs(relative) > CLUTTER_RANGE_ERROR) | (
        np.abs(bearing_errors) > CLUTTER_BEARING_ERROR
    )
    real = ~clutter
    low, high = np.quantile(found.bearings[real], [VIEW_QUANTILE, 1.0 - VIEW_QUANTILE])
    fov = 2.0 * max(abs(low), abs(high))
    min_range, max_range = np.quantile(found.true_ranges[real], [VIEW_QUANTILE, 1 - VIEW_QUANTILE])
    interval = _frame_interval(datasets)
    dt = calibration.dt
    frames = sum(_truth_steps(d) for d in datasets) * dt / interval
    bins = _detection_bins(datasets, fov, min_range, max_range, dt / interval)
    white = calibration.measurement
    sigma_r = math.hypot(white.range_noise, white.range_bias_noise)
    normalised = np.maximum(
        np.abs(relative[real]) / sigma_r, np.abs(bearing_errors[real]) / white.bearing_noise
    )
    beyond = normalised > OUTLIER_SIGMAS
    median_range = float(np.median(found.true_ranges[real]))
    biases = np.array([fit_heading_bias(dataset) for dataset in datasets])
    bias_mean, bias_std = _between_datasets(biases)
    growth, tau, stds = _correlated(calibration.dt, datasets)
    gap_rate, gap_length = _gaps(datasets)
    shared_std, shared_time = _shared_bearing(found, real & ~_beyond(real, beyond), dt)
    return SimulatorFit(
        fov=float(fov),
        min_range=float(min_range),
        max_range=float(max_range),
        frame_interval=interval,
        falloff=_fit_falloff(bins),
        bins=bins,
        clutter_rate=float(clutter.sum() / frames),
        clutter=int(clutter.sum()),
        outlier_rate=float(beyond.mean()),
        outlier_range=_rms(relative[real][beyond]),
        outlier_bearing=_rms(bearing_errors[real][beyond]),
        range_bias_std=white.range_bias_noise * median_range,
        correlation_time=tau,
        correlated_std=stds,
        growth=growth,
        scales=_scales(calibration),
        gap_rate=gap_rate,
        gap_length=gap_length,
        shared_bearing_std=shared_std,
        shared_bearing_time=shared_time,
        heading_bias=biases,
        heading_bias_mean=bias_mean,
        heading_bias_std=bias_std,
    )


def fit_heading_bias(dataset: Dataset) -> tuple[float, float]:
    """(constant [rad/m], its standard error) the heading error per metre driven of one
    dataset, constant over its run: the least-squares fit of each window's heading error
    (odometry minus truth over ``HEADING_BIAS_WINDOW`` steps) to ``b d + c theta``, d [m] its
    distance and theta [rad] its turn (a turn scale error beside the bias; both of the
    noise-free motion, :func:`~slam_env.calibration.odometry.noise_free_truth`), the
    standard error from the residuals. Windows with gaps in the records count too: on MRCLAM
    most 10 s windows hold one, and a gap adds spread, not a heading error per metre."""
    windows = odo.windows([dataset], HEADING_BIAS_WINDOW)
    if len(windows) < MIN_BIAS_WINDOWS:
        raise CalibrationError(
            f"{dataset.name}: {len(windows)} odometry windows of {HEADING_BIAS_WINDOW} steps "
            f"with a true pose at both ends; at least {MIN_BIAS_WINDOWS} needed to fit the "
            "heading bias"
        )
    # theta of the noise-free motion, as d (odo.noise_free_truth): regressed on a turn that
    # holds the heading error's own noise, the turn term takes part of it and b, correlated
    # with it where the robot turns one way more, comes out 0.011 rad/m low on replays
    turn = windows.odometry[:, 2]
    if odo.noise_free_truth(dataset):
        turn = turn + windows.errors[:, 2]
    design = np.column_stack((windows.distance, turn))
    error = -windows.errors[:, 2]
    coefficients, *_ = np.linalg.lstsq(design, error, rcond=None)
    residual = error - design @ coefficients
    variance = float(residual @ residual) / max(residual.size - design.shape[1], 1)
    covariance = variance * np.linalg.pinv(design.T @ design)
    return float(coefficients[0]), math.sqrt(float(covariance[0, 0]))


def _between_datasets(biases: np.ndarray) -> tuple[float, float]:
    """The mean over the datasets of their constants (D, 2: value, standard error) and the
    spread of the true constants across them: the variance of the values less the mean of
    their squared standard errors (the method of moments), 0 where that is negative or there
    is one dataset."""
    values, errors = biases[:, 0], biases[:, 1]
    if values.size < 2:
        return float(values.mean()), 0.0
    spread = float(np.var(values, ddof=1) - np.mean(errors**2))
    return float(values.mean()), math.sqrt(max(spread, 0.0))


def _beyond(real: np.ndarray, beyond: np.ndarray) -> np.ndarray:
    """(N,) ``beyond`` (over the ``real`` detections) over all of them."""
    mask = np.zeros(real.shape, dtype=bool)
    mask[np.flatnonzero(real)[beyond]] = True
    return mask


def _shared_bearing(found: meas.Detections, usable: np.ndarray, dt: float) -> tuple[float, float]:
    """The bearing error shared by the detections of one step and correlated in time (std
    [rad], correlation time [s]), from the ``usable`` detections (N,) of ``found``: its
    variance is the mean product of the errors of two detections at one step (their white
    errors are independent); its autocovariance at l steps the mean product of the mean
    errors of two steps l apart, l = 1 ... ``SHARED_BEARING_LAGS``; the correlation time
    is the weighted least-squares fit of ``variance exp(-l dt / tau)`` to those. Each
    dataset's median error (a constant offset of its camera) is taken out first. (0, dt)
    where no step holds two detections or their errors do not correlate."""
    pair_sum = pair_count = 0.0
    lagged = np.zeros(SHARED_BEARING_LAGS)
    counts = np.zeros(SHARED_BEARING_LAGS)
    errors, steps, owners = found.bearing_errors[usable], found.steps[usable], found.dataset[usable]
    for owner in np.unique(owners):
        mine = owners == owner
        error = errors[mine] - np.median(errors[mine])
        step = steps[mine]
        sums = np.bincount(step, weights=error)
        squares = np.bincount(step, weights=error * error)
        seen = np.bincount(step)
        pair_sum += float(((sums**2 - squares) / 2.0).sum())
        pair_count += float((seen * (seen - 1) / 2.0).sum())
        mean = sums / np.maximum(seen, 1)
        for lag in range(1, SHARED_BEARING_LAGS + 1):
            both = (seen[:-lag] > 0) & (seen[lag:] > 0)
            lagged[lag - 1] += float((mean[:-lag] * mean[lag:])[both].sum())
            counts[lag - 1] += float(both.sum())
    variance = pair_sum / pair_count if pair_count else 0.0
    if not variance > 0.0:
        return 0.0, dt
    used = counts >= MIN_LAG_PAIRS
    covariance = lagged[used] / counts[used]
    lags = np.arange(1, SHARED_BEARING_LAGS + 1)[used] * dt

    def misfit(log_tau: float) -> float:
        fitted = variance * np.exp(-lags / math.exp(log_tau))
        return float(np.sum(counts[used] * (covariance - fitted) ** 2))

    longest = 10.0 * SHARED_BEARING_LAGS * dt
    best = optimize.minimize_scalar(
        misfit, bounds=(math.log(dt), math.log(longest)), method="bounded"
    )
    return math.sqrt(variance), float(math.exp(best.x))


def scenario_tables(fit: SimulatorFit, calibration: Calibration) -> dict[str, dict[str, Any]]:
    """The scenario tables (dotted table name -> keys) of ``fit``, with the white odometry
    noise of ``calibration``'s fit over ``SCALE_WINDOW`` steps (the one-step fit holds what the
    lag between command and motion leaves, which cancels over the next steps; the longer
    windows' growth is the correlated part), rounded to 4 significant digits. The frame rate is
    the fitted one; a scenario must make its interval a whole number of physics substeps. The
    shared bearing error is reported (:func:`format_fit`), not written: on MRCLAM 6 the
    transfer test agreed less with it on (docs/transfer.md), so ``[sensor.correlated_bearing]``
    stays an option to set by hand."""
    white = calibration.measurement
    white_steps = SCALE_WINDOW if any(m.steps == SCALE_WINDOW for m in calibration.motion) else 1
    one_step = next(m for m in calibration.motion if m.steps == white_steps).values
    probability, midpoint, width = fit.falloff

    def rounded(value: float) -> float:
        return float(f"{value:.4g}")

    # A gap as the records show it: the odometry holds the command at the importer's scale
    # while the robot covers the fitted fraction of it, with the fitted spread (the simulator's
    # gap steps report their extra variance by the importer's formula); without a gap fit, the
    # last reading held.
    gaps = calibration.gaps
    gap_model = (
        {"mode": "held"}
        if gaps is None
        else {
            "mode": "command",
            "distance_noise": rounded(gaps.distance_noise),
            "turn_noise": rounded(gaps.turn_noise),
            "recorded_scale": rounded(gaps.applied_scale),
            "covered_scale": rounded(gaps.scale),
        }
    )

    return {
        "sensor": {
            "max_range": rounded(fit.max_range),
            "min_range": rounded(fit.min_range),
            "fov_deg": rounded(math.degrees(fit.fov)),
            "frame_rate": rounded(1.0 / fit.frame_interval),
            "detection_probability": rounded(probability),
            "range_std_fraction": rounded(
                math.hypot(white.range_noise, white.min_range_noise / fit.max_range)
            ),
            "bearing_std_deg": rounded(math.degrees(white.bearing_noise)),
        },
        "sensor.range_bias": {"mean": 0.0, "std": rounded(fit.range_bias_std)},
        "sensor.outliers": {
            "rate": rounded(fit.outlier_rate),
            "distribution": "gaussian",
            "range_std_fraction": rounded(fit.outlier_range),
            "bearing_std_deg": rounded(math.degrees(fit.outlier_bearing)),
        },
        "sensor.clutter": {
            "rate": rounded(fit.clutter_rate),
            "min_range": rounded(fit.min_range),
            "identified_fraction": 1.0,
        },
        "sensor.detection_falloff": {
            "shape": "logistic",
            "midpoint": rounded(midpoint),
            "width": rounded(width),
        },
        "odometry": {
            "translation_std_fraction": rounded(one_step["motion_noise"]),
            "rotation_std_fraction": rounded(one_step["turn_noise"]),
            "rotation_std_per_meter": rounded(one_step["drift_noise"]),
        },
        "odometry.scale": {kind: [rounded(v) for v in fit.scales[kind]] for kind in fit.scales}
        | {"turn_rate": odo.TURNING_RATE},
        "odometry.correlated": {
            "correlation_time": rounded(fit.correlation_time),
            "std": [rounded(v) for v in fit.correlated_std],
        },
        "odometry.heading_bias": {
            "per_meter_mean": rounded(fit.heading_bias_mean),
            "per_meter_std": rounded(fit.heading_bias_std),
        },
        "odometry.gaps": {"rate": rounded(fit.gap_rate), "mean_length": rounded(fit.gap_length)}
        | gap_model,
    }


def _frame_interval(datasets: Sequence[Dataset]) -> float:
    """The median interval [s] between distinct detection times (the camera's frames)."""
    intervals = []
    for dataset in datasets:
        times = dataset.extras.get("measurement_time")
        if times is None:
            times = dataset.infos.get("detection_time")
        if times is None:
            continue
        valid = np.asarray(dataset.observations["valid"]) == 1
        distinct = np.unique(np.asarray(times)[valid])
        intervals.append(np.diff(distinct[np.isfinite(distinct)]))
    joined = np.concatenate(intervals) if intervals else np.empty(0)
    joined = joined[joined > 1e-3]  # detections of one frame share its time to the millisecond
    if not joined.size:
        raise CalibrationError("no detection times to measure the camera's frame rate from")
    return float(np.median(joined))


def _truth_steps(dataset: Dataset) -> int:
    return int(np.isfinite(np.asarray(dataset.infos["pose"])).all(axis=1).sum())


def _detection_bins(
    datasets: Sequence[Dataset], fov: float, low: float, high: float, frames_per_step: float
) -> np.ndarray:
    """(B, 3) per range bin: its centre [m], the detection probability per frame of a landmark
    in view (detections over frames in view) and the steps with a landmark in view there."""
    edges = np.linspace(low, high, RANGE_BINS + 1)
    views, seen = np.zeros(RANGE_BINS), np.zeros(RANGE_BINS)
    for dataset in datasets:
        poses = np.asarray(dataset.infos["pose"])
        known = np.isfinite(poses).all(axis=1)
        positions = np.asarray(dataset.landmark_positions)
        delta = positions[None, :, :] - poses[known, None, :2]
        ranges = np.hypot(delta[..., 0], delta[..., 1])
        bearings = wrap_angles(np.arctan2(delta[..., 1], delta[..., 0]) - poses[known, 2:3])
        in_view = (np.abs(bearings) <= 0.5 * fov) & (ranges >= low) & (ranges <= high)
        signatures = np.asarray(dataset.observations["signature"])[known]
        valid = np.asarray(dataset.observations["valid"])[known] == 1
        ids = np.asarray(dataset.landmark_ids)
        detected = ((signatures[:, :, None] == ids[None, None, :]) & valid[:, :, None]).sum(axis=1)
        index = np.clip(np.digitize(ranges, edges) - 1, 0, RANGE_BINS - 1)
        views += np.bincount(index[in_view], minlength=RANGE_BINS)
        seen += np.bincount(index[in_view], weights=detected[in_view], minlength=RANGE_BINS)
    centres = 0.5 * (edges[1:] + edges[:-1])
    with np.errstate(invalid="ignore", divide="ignore"):
        probability = seen / (views * frames_per_step)
    return np.column_stack((centres, probability, views))


def _fit_falloff(bins: np.ndarray) -> tuple[float, float, float]:
    """The logistic ``p / (1 + exp((r - m) / w))`` fitted to the bins (weighted by their
    steps in view), p at most 1."""
    usable = bins[:, 2] >= MIN_BIN_VIEWS
    if usable.sum() < 3:
        raise CalibrationError(
            "too few steps with a landmark in view to fit the detection fall-off"
        )
    r, p, n = bins[usable].T

    def curve(x: np.ndarray, top: float, midpoint: float, width: float) -> np.ndarray:
        return top / (1.0 + np.exp((x - midpoint) / width))

    start = (float(p.max()), float(np.median(r)), float(np.ptp(r) / 4 or 1.0))
    bounds = ([0.0, 0.0, 1e-3], [1.0, 10.0 * r.max(), 10.0 * r.max()])
    values, _ = optimize.curve_fit(curve, r, p, p0=start, sigma=1 / np.sqrt(n), bounds=bounds)
    return float(values[0]), float(values[1]), float(values[2])


def _correlated(
    dt: float, datasets: Sequence[Dataset]
) -> tuple[np.ndarray, float, tuple[float, float, float]]:
    """The Gauss-Markov part of the odometry error. Over n steps a white error's variance grows
    as n, a Gauss-Markov velocity error's (standard deviation s, correlation time tau) as
    ``2 s^2 tau^2 (x - 1 + exp(-x))``, x = n dt / tau; the windows' robust heading-error
    variance is fitted with both (white variance per step, s, tau), and the forward error with
    the same tau, on the windows without gaps in the records. tau is at most the longest
    window: a longer correlation cannot be told from a constant error per run there. The
    robust spreads are about each window length's median, which takes out most of a heading
    bias per metre (its error in a window grows with the window's distance, which varies
    little at a steady speed): that is :func:`fit_heading_bias`'s to fit."""
    rows = []
    for n in odo.WINDOWS:
        windows = odo.windows(datasets, n)
        # Gaps are a model of their own (and the estimators are told of them): left out here.
        moving = ((windows.distance > 0) | (windows.turn > 0)) & (windows.gap[:, 2] == 0)
        if int(moving.sum()) < 20:
            continue
        errors = windows.errors[moving]
        rows.append((n, robust_std(errors[:, 2]) ** 2, robust_std(errors[:, 0]) ** 2))
    growth = np.array(rows, dtype=np.float64)
    if growth.shape[0] < 3:
        raise CalibrationError("too few odometry windows to fit the correlated odometry error")
    n, heading, forward = growth.T

    def model(log_values: np.ndarray, variance: np.ndarray) -> np.ndarray:
        white, std, tau = np.exp(log_values)
        x = n * dt / tau
        fitted = n * white + 2.0 * std**2 * tau**2 * (x - 1.0 + np.exp(-x))
        return np.log(fitted) - np.log(variance)

    longest = float(n[-1] * dt)
    start = np.log([heading[0], math.sqrt(heading[-1]) / longest, 0.5 * longest])
    bounds = (np.log([1e-12, 1e-9, dt]), np.log([np.inf, np.inf, longest]))
    heading_fit = optimize.least_squares(model, start, args=(heading,), bounds=bounds).x
    tau = float(np.exp(heading_fit[2]))
    x = n * dt / tau
    shape = 2.0 * tau**2 * (x - 1.0 + np.exp(-x))
    forward_std = math.sqrt(max(np.median((forward - n * forward[0]).clip(0) / shape), 0.0))
    fitted = np.exp(model(heading_fit, heading) + np.log(heading))
    return (
        np.column_stack((growth, fitted)),
        tau,
        (forward_std, 0.0, float(np.exp(heading_fit[1]))),
    )


def _scales(calibration: Calibration) -> dict[str, tuple[float, float, float]]:
    """(dx, dy, dtheta) odometry / truth per motion kind (1 where not measured)."""
    scales = {"stopped": (1.0, 1.0, 1.0)}
    for error in calibration.scale_errors:
        if error.kind == "stopped":
            continue
        forward = 1.0 / error.forward if math.isfinite(error.forward) and error.forward else 1.0
        turn = 1.0 / error.turn if math.isfinite(error.turn) and error.turn else 1.0
        scales[error.kind] = (forward, forward, turn)
    return scales


def _gaps(datasets: Sequence[Dataset]) -> tuple[float, float]:
    """Gaps per second of recorded steps and their mean length [steps, at least 1]: from the
    importer's ``source.gaps`` (MRCLAM), or from a simulation's ``infos/odometry_gap``."""
    count, gap_seconds, seconds = 0, 0.0, 0.0
    for dataset in datasets:
        seconds += float(len(dataset) - 1) * float(dataset.dt)
        if "odometry_gap" in dataset.infos:
            in_gap = np.asarray(dataset.infos["odometry_gap"], dtype=bool)
            count += int(np.count_nonzero(in_gap[1:] & ~in_gap[:-1]))
            gap_seconds += float(in_gap.sum()) * float(dataset.dt)
        else:
            gaps = dataset.source.get("gaps", {})
            count += int(gaps.get("count", 0))
            gap_seconds += float(gaps.get("seconds", 0.0))
    if not count:
        return 0.0, 1.0
    rate = count / max(seconds - gap_seconds, 1e-9)
    return rate, max(gap_seconds / count / float(datasets[0].dt), 1.0)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else 0.0


def format_fit(fit: SimulatorFit) -> str:
    """The printed report of the simulator's parameters."""
    probability, midpoint, width = fit.falloff
    lines = [
        "simulator (camera and error models):",
        f"  field of view {math.degrees(fit.fov):.1f} deg, range {fit.min_range:.2f} .. "
        f"{fit.max_range:.2f} m ({VIEW_QUANTILE:.1%} of detections outside at each end), "
        f"frames every {fit.frame_interval:.3f} s",
        f"  detection probability per frame {probability:.3f} / (1 + exp((r - {midpoint:.2f}) / "
        f"{width:.2f}))",
        "      range [m]  per frame  steps in view",
    ]
    lines += [f"  {c:13.2f}  {p:9.3f}  {int(n):13,}" for c, p, n in fit.bins]
    lines += [
        f"  clutter {fit.clutter_rate:.4f} per frame ({fit.clutter:,} detections off by > "
        f"{CLUTTER_RANGE_ERROR:.0%} in range or > {CLUTTER_BEARING_ERROR} rad in bearing)",
        f"  outliers {fit.outlier_rate:.4%} beyond 5 sigma (rms {fit.outlier_range:.3f} of the "
        f"range, {fit.outlier_bearing:.4f} rad)",
        f"  range bias per landmark: std {fit.range_bias_std:.4f} m",
        f"  odometry correlated error: tau {fit.correlation_time:.2f} s, std forward "
        f"{fit.correlated_std[0]:.4f} m/s, turn {fit.correlated_std[2]:.4f} rad/s",
        "      window  heading var  forward var  fitted heading var",
    ]
    lines += [f"  {int(n):10d}  {h:11.3e}  {f:11.3e}  {m:18.3e}" for n, h, f, m in fit.growth]
    lines += [
        f"  odometry heading bias per metre (windows of {HEADING_BIAS_WINDOW} steps): "
        + ", ".join(f"{b:+.4f} +- {e:.4f}" for b, e in fit.heading_bias)
        + f" rad/m; mean {fit.heading_bias_mean:+.4f}, spread across datasets "
        f"{fit.heading_bias_std:.4f} (theirs less their errors: "
        f"{np.std(fit.heading_bias[:, 0], ddof=min(1, len(fit.heading_bias) - 1)):.4f} less "
        f"{math.sqrt(np.mean(fit.heading_bias[:, 1] ** 2)):.4f})",
        "  odometry / truth per motion kind: "
        + ", ".join(f"{k} {v[0]:.3f} / {v[2]:.3f}" for k, v in fit.scales.items()),
        f"  gaps: {fit.gap_rate:.4f} per second, mean {fit.gap_length:.2f} steps",
        f"  bearing error shared by a step's detections: std {fit.shared_bearing_std:.4f} rad, "
        f"correlation time {fit.shared_bearing_time:.2f} s",
    ]
    return "\n".join(lines)
