"""The odometry against ground truth: windows of n steps, the estimators' motion noise fitted to
them, the scale of the odometry per kind of motion, and the motion across odometry gaps.

The estimators' odometry model (``estimators.models.odometry_coefficients``, ``noise_reading =
"std"``) gives each step's motion u_j = (dx, dy, dtheta), with D_j = |(dx, dy)| and
T_j = |dtheta|, independent zero-mean errors of standard deviations ``motion_noise`` D_j on dx
and dy and ``turn_noise`` T_j + ``drift_noise`` D_j on dtheta, in the frame of the pose before
the step. Over a window of n steps the odometry composes to a motion U and the truth moves by Z
(both in the frame of the window's first pose); to first order the error e = Z - U (heading
wrapped) is Gaussian with covariance

    Sigma = sum_j motion_noise^2 D_j^2 diag(1, 1, 0)
          + sum_j (turn_noise T_j + drift_noise D_j)^2 v_j v_j^T,   v_j = (J (p_n - p_j), 1),

where p_j is the odometry position after step j and J the rotation by +90 degrees (a heading
error at step j swings the rest of the window's path). The three parameters are fitted to the
disjoint windows in which the odometry moves, by the robust likelihood of
:mod:`slam_env.calibration.robust`. The model has no floor, as the estimators have none: what
the truth does while the odometry stands still is reported apart (:func:`scale_errors`), and
the truth's own noise (Vicon's millimetres) is part of what the fit at one step sees.

If the errors were independent from step to step, windows of 1, 10 and 30 steps would give the
same coefficients. On real logs they do not: a lag between command and motion makes one-step
errors cancel over the next steps, a scale error makes them add up. The fits at every length
are reported; which one the estimators get is the calibration's choice (docs/calibration.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from estimators import ODOMETRY_EXTRA_VARIANCE
from slam_env.calibration.robust import OUTLIER_SIGMAS, Fit, Term, covariances, fit, robust_std
from slam_env.dataset import Dataset
from slam_env.dataset.importers.common import GAP_EXTRA
from slam_env.errors import CalibrationError
from slam_env.se2 import relative_motion, wrap_angles

WINDOWS = (1, 10, 30, 100, 300)
"""Window lengths [steps] the odometry noise is fitted at."""
MOTION_PARAMETERS = ("motion_noise", "turn_noise", "drift_noise")

STOPPED, DRIVING, TURNING, MIXED = 0, 1, 2, 3
KINDS = {"stopped": STOPPED, "driving": DRIVING, "turning": TURNING}
"""What the odometry of a step says the robot did: nothing (no motion at all), driving (moving,
turning slower than ``TURNING_RATE``) or turning; a window is of one kind if all its steps are."""
TURNING_RATE = 0.1
"""[rad/s] A step turning faster than this is a turning step."""


@dataclass(frozen=True)
class Windows:
    """Disjoint windows of ``steps`` steps of one or more datasets (W windows).

    Attributes:
        steps: n.
        errors: (W, 3) truth minus odometry motion (dx [m], dy [m], dtheta [rad]) in the frame
            of the window's first true pose.
        odometry: (W, 3) the odometry composed over the window, same frame.
        distance: (W,) sum of D_j [m]; turn: (W,) sum of T_j [rad]; seconds: (W,) duration.
        kind: (W,) ``STOPPED``, ``DRIVING``, ``TURNING`` or ``MIXED``.
        gap: (W, 3) the held-command distance [m], turn [rad] and seconds inside odometry gaps
            (zero without the ``GAP_EXTRA`` member).
        dataset: (W,) index of the window's dataset.
        terms: the covariance model of the errors (module docstring), per window.
        extra: (W, 3, 3) the part of each window's covariance that the datasets' own
            ``odometry_extra_variance`` gives (propagated like the model's noise; zero where
            they have none): known, not fitted.
    """

    steps: int
    errors: np.ndarray
    odometry: np.ndarray
    distance: np.ndarray
    turn: np.ndarray
    seconds: np.ndarray
    kind: np.ndarray
    gap: np.ndarray
    dataset: np.ndarray
    terms: tuple[Term, ...]
    extra: np.ndarray

    def __len__(self) -> int:
        return int(self.errors.shape[0])


def step_kinds(odometry: np.ndarray, dt: float) -> np.ndarray:
    """(T,) the kind of each step's odometry (T, 3) with ``dt`` seconds per step."""
    distance = np.hypot(odometry[:, 0], odometry[:, 1])
    turn = np.abs(odometry[:, 2])
    kind = np.where(turn > TURNING_RATE * dt, TURNING, DRIVING)
    return np.where((distance == 0.0) & (turn == 0.0), STOPPED, kind)


def windows(datasets: Sequence[Dataset], steps: int) -> Windows:
    """The disjoint windows of ``steps`` steps of ``datasets`` whose first and last pose have a
    true pose (heading included)."""
    parts = [_windows_of(ds, steps) for ds in datasets]
    stacked = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    stacked["dataset"] = np.concatenate(
        [np.full(p["errors"].shape[0], i) for i, p in enumerate(parts)]
    )
    terms = (
        Term(0, 0, stacked["translation"]),
        Term(1, 1, stacked["turn_turn"]),
        Term(1, 2, stacked["turn_drive"]),
        Term(2, 2, stacked["drive_drive"]),
    )
    return Windows(
        steps=steps,
        errors=stacked["errors"],
        odometry=stacked["odometry"],
        distance=stacked["distance"],
        turn=stacked["turn"],
        seconds=stacked["seconds"],
        kind=stacked["kind"],
        gap=stacked["gap"],
        dataset=stacked["dataset"],
        terms=terms,
        extra=stacked["extra"],
    )


def noise_free_truth(dataset: Dataset) -> bool:
    """Whether the motion the odometry noise scales with is the truth's (True) or the
    odometry's own (False): the noise-free one of the two. The simulator draws its odometry's
    noise around the motion the robot made (the truth, up to bumps), so on simulated data the
    truth is noise-free and the odometry noisy; a real log's odometry is the commanded or
    counted motion the noise model is written in, its truth the noisy outcome."""
    return dataset.kind == "simulated"


def _windows_of(dataset: Dataset, n: int) -> dict[str, np.ndarray]:
    truth = np.asarray(dataset.infos["pose"], dtype=np.float64)
    odometry = np.asarray(dataset.observations["odometry"], dtype=np.float64)
    times = np.asarray(dataset.infos["time"], dtype=np.float64)
    count = (truth.shape[0] - 1) // n
    starts = np.arange(count) * n
    known = np.isfinite(truth[starts]).all(axis=1) & np.isfinite(truth[starts + n]).all(axis=1)
    starts = starts[known]
    # (W, n, 3) the steps of each window: rows a + 1 .. a + n
    u = odometry[starts[:, None] + 1 + np.arange(n)[None, :]]
    heading = np.cumsum(u[..., 2], axis=1)
    before = heading - u[..., 2]
    cos, sin = np.cos(before), np.sin(before)
    step_x = cos * u[..., 0] - sin * u[..., 1]
    step_y = sin * u[..., 0] + cos * u[..., 1]
    x, y = np.cumsum(step_x, axis=1), np.cumsum(step_y, axis=1)
    composed = np.stack((x[:, -1], y[:, -1], wrap_angles(heading[:, -1])), axis=1)
    start_pose, end_pose = truth[starts], truth[starts + n]
    c, s = np.cos(start_pose[:, 2]), np.sin(start_pose[:, 2])
    delta = end_pose[:, :2] - start_pose[:, :2]
    true_motion = np.stack(
        (
            c * delta[:, 0] + s * delta[:, 1],
            -s * delta[:, 0] + c * delta[:, 1],
            wrap_angles(end_pose[:, 2] - start_pose[:, 2]),
        ),
        axis=1,
    )
    errors = true_motion - composed
    errors[:, 2] = wrap_angles(errors[:, 2])

    # D_j and T_j of the noise model: of the noise-free motion (errors in the variables of a
    # variance model bias it: regressed on a noisy odometry, the drift comes out 10% low)
    scaled = (
        relative_motion(np.where(np.isfinite(truth), truth, 0.0))
        if noise_free_truth(dataset)
        else odometry
    )
    steps_of = scaled[starts[:, None] + 1 + np.arange(n)[None, :]]
    distance = np.hypot(steps_of[..., 0], steps_of[..., 1])
    turn = np.abs(steps_of[..., 2])
    # v_j = (J (p_n - p_j), 1): how a heading error after step j moves the window's end
    rest_x, rest_y = x[:, -1:] - x, y[:, -1:] - y
    v = np.stack((-rest_y, rest_x, np.ones_like(rest_x)), axis=-1)
    outer = v[..., :, None] * v[..., None, :]
    translation = np.zeros((starts.size, 3, 3))
    translation[:, 0, 0] = translation[:, 1, 1] = (distance**2).sum(axis=1)

    rows = starts[:, None] + 1 + np.arange(n)[None, :]
    if ODOMETRY_EXTRA_VARIANCE in dataset.observations:
        variance = np.asarray(dataset.observations[ODOMETRY_EXTRA_VARIANCE])[rows]
    else:
        variance = np.zeros((starts.size, n, 3))
    extra = np.einsum("wj,wjab->wab", variance[..., 2], outer)
    extra[:, 0, 0] += variance[..., :2].max(axis=2).sum(axis=1)
    extra[:, 1, 1] += variance[..., :2].max(axis=2).sum(axis=1)
    kinds = step_kinds(odometry, float(dataset.dt))[rows]
    same = (kinds == kinds[:, :1]).all(axis=1)
    gap_steps = (
        np.asarray(dataset.extras[GAP_EXTRA], dtype=np.float64)
        if GAP_EXTRA in dataset.extras
        else np.zeros((truth.shape[0], 3))
    )
    gap = gap_steps[rows].sum(axis=1)
    return {
        "errors": errors,
        "odometry": composed,
        "distance": distance.sum(axis=1),
        "turn": turn.sum(axis=1),
        "seconds": times[starts + n] - times[starts],
        "kind": np.where(same, kinds[:, 0], MIXED),
        "gap": gap,
        "translation": translation,
        "extra": extra,
        "turn_turn": np.einsum("wj,wjab->wab", turn**2, outer),
        "turn_drive": np.einsum("wj,wjab->wab", turn * distance, outer),
        "drive_drive": np.einsum("wj,wjab->wab", distance**2, outer),
    }


def mean_span_without_detection(datasets: Sequence[Dataset]) -> float:
    """[steps] How long, averaged over the time, the estimators have been running on odometry
    alone: in a stretch of L steps between detections the span since the last one is L / 2 on
    average, so over the data sum L^2 / (2 sum L). The span of the odometry noise's time
    scale."""
    lengths = []
    for dataset in datasets:
        seen = (np.asarray(dataset.observations["valid"]) == 1).any(axis=1)
        marks = np.concatenate(([0], np.flatnonzero(seen), [seen.shape[0] - 1]))
        lengths.append(np.diff(marks))
    lengths = np.concatenate(lengths).astype(np.float64)
    total = lengths.sum()
    return float((lengths**2).sum() / (2.0 * total)) if total > 0 else 1.0


@dataclass(frozen=True)
class MotionNoise:
    """The odometry noise fitted at one window length.

    Attributes:
        steps: the window length n.
        windows: how many windows were fitted (those in which the odometry moves).
        values: ``MOTION_PARAMETERS`` -> value (as the estimators read them with
            ``noise_reading = "std"``).
        outlier_rate: fraction of windows beyond 5 robust sigma.
        mean_nees: mean NEES of the inliers under the fit (3 where the model fits).
    """

    steps: int
    windows: int
    values: dict[str, float]
    outlier_rate: float
    mean_nees: float


def fit_motion_noise(data: Windows) -> MotionNoise:
    """The odometry noise of ``data`` by the robust likelihood (module docstring)."""
    if len(data) < 2 * len(MOTION_PARAMETERS):
        raise CalibrationError(
            f"{len(data)} windows of {data.steps} steps with ground truth at both ends: too few "
            "to fit the odometry noise"
        )
    moving = (data.distance > 0) | (data.turn > 0)
    terms = [Term(t.a, t.b, t.matrices[moving]) for t in data.terms]
    extra = data.extra[moving] if data.extra[moving].any() else None
    result: Fit = fit(data.errors[moving], terms, _starting_guess(data), fixed=extra)
    return MotionNoise(
        steps=data.steps,
        windows=int(moving.sum()),
        values=dict(zip(MOTION_PARAMETERS, (float(v) for v in result.theta), strict=True)),
        outlier_rate=result.outlier_rate,
        mean_nees=result.mean_nees,
    )


def _starting_guess(data: Windows) -> np.ndarray:
    """Robust ratios of error to motion: within a factor of a few of the fit."""
    moving = data.distance > 0
    turning = data.turn > 0
    translation = robust_std(np.hypot(*data.errors[moving, :2].T) / data.distance[moving])
    rotation = robust_std(np.abs(data.errors[:, 2]))
    per_turn = rotation / max(float(np.median(data.turn[turning])) if turning.any() else 1.0, 1e-6)
    per_metre = rotation / max(
        float(np.median(data.distance[moving])) if moving.any() else 1.0, 1e-6
    )
    guess = np.array([translation * math.sqrt(data.steps), per_turn, per_metre])
    return np.where(np.isfinite(guess) & (guess > 0), guess, 0.1)


@dataclass(frozen=True)
class ScaleError:
    """How far the truth moved per unit of odometry in the windows of one motion kind.

    Attributes:
        kind: ``stopped``, ``driving`` or ``turning``.
        windows: how many windows of that kind.
        forward: truth forward motion / odometry forward motion (NaN if the odometry does not
            move; for ``stopped``, the truth's mean speed [m/s] instead).
        turn: signed truth turn / odometry turn along the odometry's sense (for ``stopped``,
            the truth's mean turn rate [rad/s] instead).
    """

    kind: str
    windows: int
    forward: float
    turn: float


def scale_errors(data: Windows) -> list[ScaleError]:
    """The scale of the odometry against the truth per motion kind (windows of one kind)."""
    truth = data.errors + data.odometry
    result = []
    for name, code in KINDS.items():
        chosen = data.kind == code
        count = int(chosen.sum())
        if code == STOPPED:
            seconds = data.seconds[chosen].sum()
            forward = np.abs(truth[chosen, 0]).sum() / seconds if seconds > 0 else math.nan
            turn = np.abs(truth[chosen, 2]).sum() / seconds if seconds > 0 else math.nan
        else:
            forward = _ratio(truth[chosen, 0], data.odometry[chosen, 0])
            turn = _ratio(
                truth[chosen, 2] * np.sign(data.odometry[chosen, 2]),
                np.abs(data.odometry[chosen, 2]),
            )
        result.append(ScaleError(name, count, float(forward), float(turn)))
    return result


def _ratio(truth: np.ndarray, odometry: np.ndarray) -> float:
    total = float(np.sum(odometry))
    return float(np.sum(truth)) / total if abs(total) > 1e-9 else math.nan


@dataclass(frozen=True)
class GapFit:
    """How the robot moved across gaps in the odometry records (datasets whose importer keeps
    ``GAP_EXTRA``), against the held command.

    Attributes:
        windows: windows with a gap; seconds: the gap time in them.
        scale: the fraction of the held command's motion the robot covered (distance and turn
            pooled): the importer's ``gap_scale`` that would leave no bias.
        distance_noise, turn_noise: the standard deviation of that fraction beyond the
            odometry noise of the windows, for the distance and the turn.
        applied_scale: the ``gap_scale`` the importer applied (the fraction of the held
            command its odometry records across a gap).
    """

    windows: int
    seconds: float
    scale: float
    distance_noise: float
    turn_noise: float
    applied_scale: float


def fit_gaps(data: Windows, noise: MotionNoise, applied_scale: float) -> GapFit | None:
    """The gap model of ``data`` (None without gaps), given the odometry noise fitted at the
    same window length and the ``gap_scale`` the importer applied.

    The error of a window whose odometry holds a gap is, to first order,
    (scale - applied_scale) g + noise along the odometry's direction (g the held command's
    distance in the gap) and the same with the turns on the heading; the slope gives the scale,
    the variance beyond the window's modelled odometry noise the spread.
    """
    has_gap = (data.gap[:, 2] > 0) & ((data.distance > 0) | (data.turn > 0))
    if has_gap.sum() < 10:
        return None
    theta = np.array([noise.values[name] for name in MOTION_PARAMETERS])
    sigma = covariances([Term(t.a, t.b, t.matrices[has_gap]) for t in data.terms], theta)
    direction = data.odometry[has_gap, :2]
    length = np.hypot(direction[:, 0], direction[:, 1])
    direction = direction / np.where(length > 0, length, 1.0)[:, None]
    along = (data.errors[has_gap, :2] * direction).sum(axis=1)
    along_variance = np.einsum("ni,nij,nj->n", direction, sigma[:, :2, :2], direction)
    held_distance, held_turn = data.gap[has_gap, 0], data.gap[has_gap, 1]
    heading = data.errors[has_gap, 2]
    # one scale for distance and turn: both in one weighted regression, over the windows whose
    # odometry has a modelled noise in that direction (not a turn on the spot for the distance)
    by_distance = (along_variance > _NO_VARIANCE) & (held_distance != 0)
    by_turn = (sigma[:, 2, 2] > _NO_VARIANCE) & (held_turn != 0)
    errors = np.concatenate((along[by_distance], heading[by_turn]))
    held = np.concatenate((held_distance[by_distance], held_turn[by_turn]))
    variances = np.concatenate((along_variance[by_distance], sigma[by_turn, 2, 2]))
    slope = _robust_slope(errors, held, variances)
    distance_noise = _excess_fraction(
        along[by_distance] - slope * held_distance[by_distance],
        held_distance[by_distance],
        along_variance[by_distance],
    )
    turn_noise = _excess_fraction(
        heading[by_turn] - slope * held_turn[by_turn], held_turn[by_turn], sigma[by_turn, 2, 2]
    )
    return GapFit(
        windows=int(has_gap.sum()),
        seconds=float(data.gap[has_gap, 2].sum()),
        scale=float(applied_scale + slope),
        distance_noise=distance_noise,
        turn_noise=turn_noise,
        applied_scale=float(applied_scale),
    )


_NO_VARIANCE = 1e-12  # [m^2, rad^2] a window with less modelled noise than this has none


def _robust_slope(errors: np.ndarray, held: np.ndarray, variances: np.ndarray) -> float:
    """Weighted least-squares slope of ``errors`` on ``held`` through the origin, the samples
    beyond 5 sigma trimmed."""
    keep = np.ones(errors.shape[0], dtype=bool)
    slope = 0.0
    scale = np.sqrt(variances)
    for _ in range(10):
        weights = 1.0 / variances[keep]
        slope = float(
            (weights * held[keep] * errors[keep]).sum() / (weights * held[keep] ** 2).sum()
        )
        normalised = (errors - slope * held) / scale
        spread = robust_std(normalised)
        updated = np.abs(normalised - np.median(normalised)) <= OUTLIER_SIGMAS * spread
        if np.array_equal(updated, keep):
            break
        keep = updated
    return slope


def _excess_fraction(residual: np.ndarray, held: np.ndarray, variance: np.ndarray) -> float:
    """k of the variance model variance + (k held)^2 for ``residual``, by the robust
    likelihood (the windows' own odometry noise fixed)."""
    result = fit(residual, (Term(0, 0, (held**2)[:, None, None]),), np.array([0.3]), fixed=variance)
    return float(result.theta[0])


LAG_WINDOW = 10
"""[steps] The window the odometry's lag is measured over."""
LAG_SEARCH = 0.5
"""[s] The lags tried: -LAG_SEARCH .. LAG_SEARCH."""
LAG_RESOLUTION = 0.025
"""[s] Their spacing."""


@dataclass(frozen=True)
class Lag:
    """How late the truth follows the odometry.

    Attributes:
        seconds: the shift of the odometry, later by this much, that best matches the truth's
            heading changes over ``LAG_WINDOW``-step windows; 0 where no shift lowers their
            spread by more than its resolution (two standard errors: the odometry is on
            time, as far as the data can tell).
        heading_error: the robust standard deviation of those heading errors [rad] at that
            shift; at_zero: the same unshifted.
    """

    seconds: float
    heading_error: float
    at_zero: float


def odometry_lag(datasets: Sequence[Dataset]) -> Lag:
    """The lag of the truth behind the odometry (:class:`Lag`), pooled over ``datasets``."""
    shifts = np.arange(-LAG_SEARCH, LAG_SEARCH + 0.5 * LAG_RESOLUTION, LAG_RESOLUTION)
    spreads, counts = np.array([_heading_spread(datasets, shift) for shift in shifts]).T
    zero = int(np.argmin(np.abs(shifts)))
    # a robust standard deviation from N values has a relative standard error of about
    # 1.17 / sqrt(2 N) (the MAD's efficiency is 37%)
    resolution = 2.0 * 1.17 / np.sqrt(2.0 * counts[zero])
    if spreads.min() > spreads[zero] * (1.0 - resolution):
        return Lag(0.0, float(spreads[zero]), float(spreads[zero]))
    best = int(np.clip(np.argmin(spreads), 1, shifts.size - 2))
    # the vertex of the parabola through the best shift and its neighbours
    left, centre, right = spreads[best - 1 : best + 2]
    curvature = left - 2.0 * centre + right
    offset = 0.5 * (left - right) / curvature if curvature > 0 else 0.0
    seconds = float(shifts[best] + np.clip(offset, -1.0, 1.0) * LAG_RESOLUTION)
    return Lag(seconds, float(_heading_spread(datasets, seconds)[0]), float(spreads[zero]))


def _heading_spread(datasets: Sequence[Dataset], shift: float) -> tuple[float, int]:
    """(robust spread of the windows' heading errors [rad] with the odometry ``shift`` [s]
    later, how many windows)."""
    errors = []
    for dataset in datasets:
        truth = np.asarray(dataset.infos["pose"], dtype=np.float64)
        times = np.asarray(dataset.infos["time"], dtype=np.float64)
        heading = np.cumsum(np.asarray(dataset.observations["odometry"])[:, 2])
        shifted = np.interp(times - shift, times, heading)
        starts = np.arange(0, truth.shape[0] - LAG_WINDOW, LAG_WINDOW)
        ends = starts + LAG_WINDOW
        known = np.isfinite(truth[starts, 2]) & np.isfinite(truth[ends, 2])
        true_turn = wrap_angles(truth[ends, 2] - truth[starts, 2])
        errors.append(wrap_angles(true_turn - (shifted[ends] - shifted[starts]))[known])
    pooled = np.concatenate(errors)
    return robust_std(pooled), pooled.size
