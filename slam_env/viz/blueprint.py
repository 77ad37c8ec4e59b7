"""The viewer's default layout: the field view large on the left; on the right the error and
NEES plots (when there are estimators) above the event log."""

from __future__ import annotations

from collections.abc import Sequence

import rerun as rr
import rerun.blueprint as rrb

from slam_env.dataset import Dataset
from slam_env.viz.columns import SIM_TIME, STEP, Recording
from slam_env.viz.entities import EVENTS, entity_name, trail_paths
from slam_env.viz.layout import FieldLayout, dataset_layout

MARGIN = 0.15
"""Space around the field in the field view, as a fraction of its longer side."""


def default_blueprint(
    layout: FieldLayout | None = None, estimator_names: Sequence[str] = ()
) -> rrb.Blueprint:
    """The field view large on the left; on the right the event log, below the error and
    NEES plots if there are estimators.

    Trails of the truth, the dead reckoning and of each named estimator (entity names, see
    :func:`~slam_env.viz.entities.entity_name`) show their whole history up to the time cursor;
    everything else shows its state at the cursor.
    """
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
    bounds = None
    if layout is not None:
        margin = MARGIN * max(layout.length, layout.width)
        bounds = rrb.VisualBounds2D(
            x_range=(-0.5 * layout.length - margin, 0.5 * layout.length + margin),
            y_range=(-0.5 * layout.width - margin, 0.5 * layout.width + margin),
        )
    field_view = rrb.Spatial2DView(
        origin="/",
        contents="/field/**",
        name="Field",
        visual_bounds=bounds,
        overrides={path: everything_until_cursor for path in trail_paths(estimator_names)},
    )
    plots: list[rrb.Tabs | rrb.TimeSeriesView] = []
    if estimator_names:
        plots = [
            rrb.Tabs(
                _series_view("errors/position", "Position error [m]"),
                _series_view("errors/heading", "Heading error [rad]"),
            ),
            _series_view("errors/landmarks", "Landmark error [m]"),
            _series_view("errors/nees", "Pose NEES"),
        ]
    return rrb.Blueprint(
        rrb.Horizontal(
            field_view,
            rrb.Vertical(*plots, rrb.TextLogView(origin=EVENTS, name="Events")),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


def send_default_blueprint(
    dataset: Dataset,
    estimator_names: Sequence[str] = (),
    *,
    recording: Recording = None,
) -> None:
    """Make :func:`default_blueprint` for ``dataset``'s field and these estimators (names or
    labels) the recording's active and default blueprint."""
    names = [entity_name(name) for name in estimator_names]
    rr.send_blueprint(default_blueprint(dataset_layout(dataset), names), recording=recording)


def _series_view(origin: str, name: str) -> rrb.TimeSeriesView:
    """A time series over the whole run (not the viewer's default window around the cursor),
    its time axis linked with the other plots'."""
    whole_run = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
    )
    return rrb.TimeSeriesView(
        origin=origin, name=name, axis_x=rrb.TimeAxis(view_range=whole_run, link="LinkToGlobal")
    )
