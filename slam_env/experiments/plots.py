"""The figures' drawing primitives, on matplotlib's non-interactive Agg backend: the only module
of slam-env that imports matplotlib. The thesis' figures (``slam_env.experiments.thesis``) and
``slam-env sweep --plot`` (:func:`plot_sweep`) and ``slam-env calibrate --plot``
(:func:`plot_calibration`) are drawn through them.

matplotlib is the optional extra ``slam-env[plot]``; :func:`require_matplotlib` says so where it
is missing, before any work that would end in a figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from slam_env import files
from slam_env.calibration import Calibration
from slam_env.errors import ExperimentError
from slam_env.experiments.montecarlo import Sweep

if TYPE_CHECKING:  # for the annotations only: matplotlib is optional and loads on first use
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

DPI = 110
"""Dots per inch of the PNG files."""
GRID_ALPHA = 0.3
"""Opacity of the grid lines."""
SWEEP_SIZE = (10, 4)
"""[inch] the sweep figure: robot and landmark error side by side."""


def require_matplotlib() -> ModuleType:
    """``matplotlib.pyplot`` on the non-interactive Agg backend, or a clear error."""
    try:
        import matplotlib  # deferred: an optional extra (slam-env[plot]) and slow to import
    except ImportError:
        raise ExperimentError("figures need matplotlib: pip install 'slam-env[plot]'") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt  # deferred with matplotlib, after its backend is chosen

    return plt


def new_figure(
    size: tuple[float, float], rows: int = 1, columns: int = 1
) -> tuple[Figure, Axes | np.ndarray]:
    """A figure of ``size`` [inch] with a constrained layout and its axes: one ``Axes`` for
    1 x 1, else an array of them, (columns,) for one row and (rows, columns) otherwise."""
    plt = require_matplotlib()
    return plt.subplots(rows, columns, figsize=size, constrained_layout=True)


def error_bars(
    axis: Axes,
    x: Sequence[float],
    mean: Sequence[float],
    std: Sequence[float],
    label: str,
) -> None:
    """One line of ``mean`` over ``x`` with markers and ``std`` as error bars."""
    axis.errorbar(x, mean, yerr=std, marker="o", capsize=3, label=label)


def line_over_steps(axis: Axes, series: np.ndarray, style: str, color: str, label: str) -> None:
    """(T,) ``series`` over the step index, its finite values only, as a thin line of matplotlib
    format ``style`` ("-", "--") and ``color``."""
    steps = np.arange(series.size)
    finite = np.isfinite(series)
    axis.plot(steps[finite], series[finite], style, color=color, label=label, linewidth=1)


def finish_axis(
    axis: Axes,
    *,
    xlabel: str,
    ylabel: str,
    title: str | None = None,
    log_x: bool = False,
    log_y: bool = False,
    legend_size: str | None = None,
) -> None:
    """Labels, a light grid, the scales and the legend (of font size ``legend_size``, e.g.
    "small"; matplotlib's default if None) of a drawn axis."""
    if log_y:
        axis.set_yscale("log")
    if title is not None:
        axis.set_title(title)
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.grid(alpha=GRID_ALPHA)
    if log_x:
        axis.set_xscale("log")
    axis.legend(fontsize=legend_size)


def save(figure: Figure, path: str | Path) -> None:
    """Write ``figure`` to ``path`` as PNG (atomically) and close it."""
    with files.atomic_path(path, suffix=".png") as temporary:
        figure.savefig(temporary, dpi=DPI, format="png")
    require_matplotlib().close(figure)


def plot_sweep(result: Sweep, path: str | Path) -> None:
    """Robot and landmark error [m] versus the swept value, one line per estimator (mean, with
    the standard deviation over seeds as error bars), written to ``path`` (PNG). Values that
    are not all numbers are spaced evenly and named on the axis."""
    figure, axes = new_figure(SWEEP_SIZE, 1, 2)
    for name in result.estimators:
        rows = result.rows_of(name)
        values = [value for value, _row in rows]
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
        x = values if numeric else list(range(len(values)))
        for axis, key in zip(axes, ("robot_error", "landmark_error"), strict=True):
            mean = [getattr(row, f"{key}_mean") for _value, row in rows]
            std = [getattr(row, f"{key}_std") for _value, row in rows]
            error_bars(axis, x, mean, std, name)
            if not numeric:
                axis.set_xticks(x, [str(v) for v in values])
    for axis, title in zip(axes, ("robot position error", "landmark position error"), strict=True):
        finish_axis(axis, xlabel=result.parameter, ylabel=f"{title} [m]")
    figure.suptitle(f"{result.source}: {len(result.seeds)} seed(s)")
    save(figure, path)


CALIBRATION_SIZE = (11, 8)
"""[inch] the calibration figure: four panels of residuals."""


def plot_calibration(calibration: Calibration, path: str | Path) -> None:
    """The residuals behind ``calibration`` (``slam-env calibrate --plot``), written to
    ``path`` (PNG): the relative range error against the bearing with the fitted curve, the
    bearing error against the range, the heading error of the used odometry windows against
    their turn, and the normalised odometry errors of every window length against N(0, 1)."""
    residuals = calibration.residuals
    figure, axes = new_figure(CALIBRATION_SIZE, 2, 2)
    (ranges, bearings), (headings, normalised) = axes
    ranges.plot(
        residuals.bearings, 100 * residuals.relative_range, ".", ms=1, alpha=0.3, label="detections"
    )
    phi = np.linspace(residuals.bearings.min(), residuals.bearings.max(), 100)
    curve = calibration.curve
    ranges.plot(phi, 100 * (curve.offset + curve.curvature * phi**2), "-", label="fitted curve")
    ranges.set_ylim(-15, 15)
    finish_axis(ranges, xlabel="bearing [rad]", ylabel="(r - r_true) / r_true [%]")
    bearings.plot(
        residuals.true_ranges, residuals.bearing_errors, ".", ms=1, alpha=0.3, label="detections"
    )
    bearings.set_ylim(-0.1, 0.1)
    finish_axis(bearings, xlabel="true range [m]", ylabel="bearing error [rad]")
    n = calibration.window
    headings.plot(
        residuals.window_turns[n],
        residuals.window_heading_errors[n],
        ".",
        ms=2,
        alpha=0.4,
        label=f"{n}-step windows",
    )
    finish_axis(headings, xlabel="odometry turn in the window [rad]", ylabel="heading error [rad]")
    edges = np.linspace(-6, 6, 61)
    for steps, errors in residuals.odometry.items():
        values = errors[np.isfinite(errors)]
        normalised.hist(values, bins=edges, density=True, histtype="step", label=f"{steps} steps")
    centres = 0.5 * (edges[1:] + edges[:-1])
    normalised.plot(centres, np.exp(-0.5 * centres**2) / np.sqrt(2 * np.pi), "k--", label="N(0, 1)")
    finish_axis(normalised, xlabel="odometry error / modelled sigma", ylabel="density", log_y=True)
    figure.suptitle(f"calibration residuals: {', '.join(calibration.names)}", fontsize="small")
    save(figure, path)
