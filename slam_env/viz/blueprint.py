"""The viewer's default layout, made so that the first screen tells the run's story: the field
view large on the left; on the right the error plots (tabs) above the pose NEES and its 95%
band, above the event log.

Every plot opens on the whole run. The NEES plot's y axis is fixed at [0, 3 x the band's upper
bound], so that an inconsistent spike (FastSLAM 2.0 reaches 10^5) cannot squash the band, and
has no legend (its colours are the error plots'); the error plots get the headroom of
:func:`error_ranges` where the data is known, so that their legends, in the top right corner,
sit above the curves. The dead reckoning is drawn under everything else; the dead-reckoning
baseline's own track and covariance ellipse (which grows over the whole field) are hidden in
the field view, where the dataset's dead reckoning draws the same path. The event log hides
DEBUG events (resampling, gate rejections) until asked for.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from slam_env.dataset import Dataset
from slam_env.evaluation import chi2_band
from slam_env.viz.columns import SIM_TIME, STEP, Recording
from slam_env.viz.entities import (
    DEAD_RECKONING_ESTIMATOR,
    ESTIMATORS,
    EVENTS,
    entity_name,
    trail_paths,
)
from slam_env.viz.layout import FieldLayout, dataset_layout

MARGIN = 0.15
"""Space around the field in the field view, as a fraction of its longer side."""
COLUMN_SHARES = (3, 2)
"""Widths of the field view and of the column beside it."""
ROW_SHARES = (3, 3, 2)
"""Heights of the error plots, the NEES plot and the event log in that column."""
ERROR_PLOTS = (
    ("position", "Position error [m]"),
    ("heading", "Heading error [rad]"),
    ("landmarks", "Landmark error [m]"),
)
"""The error series (``errors/<metric>``) shown as tabs, and their titles."""
NEES_Y_RANGE = (0.0, 3.0 * chi2_band(3)[1])
"""The NEES plot's y range: three times the upper bound of its 95% band (3 dof, one run)."""
LEGEND_CORNER = rrb.Corner2D.RightTop
HEADROOM = 2.0
"""Error plots span this multiple of the largest error, so that the legend has the top half."""
SHOWN_LEVELS = ("INFO", "WARN", "ERROR", "CRITICAL")
"""Text log levels the event log shows at first (DEBUG events are one click away)."""


def default_blueprint(
    layout: FieldLayout | None = None,
    estimator_names: Sequence[str] = (),
    *,
    y_ranges: Mapping[str, tuple[float, float]] | None = None,
) -> rrb.Blueprint:
    """The field view large on the left; on the right the event log, below the error and
    NEES plots if there are estimators.

    Args:
        layout: the field (bounds of the field view); None leaves them to the viewer.
        estimator_names: entity names of the estimators (see
            :func:`~slam_env.viz.entities.entity_name`).
        y_ranges: per error metric (``position``, ``heading``, ``landmarks``) the y range of
            its plot (:func:`error_ranges`); missing ones scale with the data.

    Trails of the truth, the dead reckoning and of each named estimator show their whole
    history up to the time cursor; everything else shows its state at the cursor.
    """
    y_ranges = y_ranges or {}
    side: list[rrb.Tabs | rrb.TimeSeriesView | rrb.TextLogView] = []
    if estimator_names:
        side = [
            rrb.Tabs(
                *(
                    _series_view(f"errors/{metric}", title, y_ranges.get(metric))
                    for metric, title in ERROR_PLOTS
                )
            ),
            _series_view("errors/nees", "Pose NEES (95% band in blue)", NEES_Y_RANGE, legend=False),
        ]
    events = rrb.TextLogView(
        origin=EVENTS, name="Events", rows=rrb.TextLogRows(filter_by_log_level=SHOWN_LEVELS)
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            _field_view(layout, estimator_names),
            rrb.Vertical(*side, events, row_shares=list(ROW_SHARES[-len(side) - 1 :])),
            column_shares=list(COLUMN_SHARES),
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


def error_ranges(series: Mapping[str, Sequence[np.ndarray]]) -> dict[str, tuple[float, float]]:
    """Y ranges for the error plots from the series they will show (per metric, the
    estimators' (T,) series), in which the curves fill the lower half: [0, HEADROOM x e] for
    the non-negative errors, [-e, (2 HEADROOM - 1) e] for the signed heading error, e the
    largest absolute error; metrics without a finite value are left out (the viewer scales
    them)."""
    ranges = {}
    for metric, values in series.items():
        finite = [np.abs(v[np.isfinite(v)]) for v in values]
        largest = max((float(v.max()) for v in finite if v.size), default=0.0)
        if largest <= 0.0:
            continue
        if metric == "heading":
            ranges[metric] = (-largest, (2.0 * HEADROOM - 1.0) * largest)
        else:
            ranges[metric] = (0.0, HEADROOM * largest)
    return ranges


def send_default_blueprint(
    dataset: Dataset,
    estimator_names: Sequence[str] = (),
    *,
    y_ranges: Mapping[str, tuple[float, float]] | None = None,
    recording: Recording = None,
) -> None:
    """Make :func:`default_blueprint` for ``dataset``'s field and these estimators (names or
    labels) the recording's active and default blueprint."""
    names = [entity_name(name) for name in estimator_names]
    rr.send_blueprint(
        default_blueprint(dataset_layout(dataset), names, y_ranges=y_ranges), recording=recording
    )


def _field_view(layout: FieldLayout | None, estimator_names: Sequence[str]) -> rrb.Spatial2DView:
    everything_until_cursor = rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                timeline,
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            )
            for timeline in (STEP, SIM_TIME)
        ]
    )
    overrides: dict[str, list] = {
        path: [everything_until_cursor] for path in trail_paths(estimator_names)
    }
    if DEAD_RECKONING_ESTIMATOR in estimator_names:
        # the dataset's dead reckoning draws its path, and its ellipse grows over the whole
        # field: one click in the blueprint panel shows them
        overrides[f"{ESTIMATORS}/{DEAD_RECKONING_ESTIMATOR}"] = [rrb.EntityBehavior(visible=False)]
    bounds = None
    if layout is not None:
        margin = MARGIN * max(layout.length, layout.width)
        bounds = rrb.VisualBounds2D(
            x_range=(-0.5 * layout.length - margin, 0.5 * layout.length + margin),
            y_range=(-0.5 * layout.width - margin, 0.5 * layout.width + margin),
        )
    return rrb.Spatial2DView(
        origin="/", contents="/field/**", name="Field", visual_bounds=bounds, overrides=overrides
    )


def _series_view(
    origin: str, name: str, y_range: tuple[float, float] | None, *, legend: bool = True
) -> rrb.TimeSeriesView:
    """A time series over the whole run (the plots' own range, not the time panel's window,
    which shows only the end of a long run), its legend (if any) in the top right corner."""
    whole_run = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
    )
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        axis_x=rrb.TimeAxis(view_range=whole_run, link=rrb.components.LinkAxis.Independent),
        axis_y=None if y_range is None else rrb.ScalarAxis(range=y_range),
        plot_legend=rrb.PlotLegend(LEGEND_CORNER, visible=legend),
    )
