"""The default blueprint: the field large beside the error plots, the NEES plot and the event
log, naming entities the recording holds, made to tell the run's story on the first screen
(whole-run plots, the NEES band in view, legends above the curves, the dead reckoning out of
the way, no DEBUG flood)."""

from __future__ import annotations

import numpy as np
import pytest
import rerun.blueprint as rrb

import scenarios
from slam_env.evaluation import chi2_band
from slam_env.viz.blueprint import COLUMN_SHARES, default_blueprint, error_ranges
from slam_env.viz.columns import SIM_TIME, STEP
from slam_env.viz.layout import FieldLayout


def _arrow(batch) -> list:
    return batch.as_arrow_array().to_pylist()


def _property(view, archetype: str, field: str) -> list:
    return _arrow(getattr(view.properties[archetype], field))


def test_the_default_blueprint_shows_the_field_large_beside_errors_and_events(recorded):
    rows, static = recorded
    layout = FieldLayout.from_scenario(scenarios.load("gutmann"))
    blueprint = default_blueprint(layout, ["fake"])
    root = blueprint.root_container
    assert isinstance(root, rrb.Horizontal) and len(root.contents) == 2
    field, side = root.contents
    assert root.column_shares == list(COLUMN_SHARES) and COLUMN_SHARES[0] > COLUMN_SHARES[1]

    assert isinstance(field, rrb.Spatial2DView) and (field.origin, field.contents) == (
        "/",
        "/field/**",
    )
    assert {path for path in static | set(rows) if path.startswith("/field/")}, "nothing drawn"
    ((bounds,),) = [_arrow(field.properties["VisualBounds2D"].range)]
    half_length, half_width = layout.length / 2, layout.width / 2
    assert bounds["x_range"][0] < -half_length and bounds["x_range"][1] > half_length
    assert bounds["y_range"][0] < -half_width and bounds["y_range"][1] > half_width
    trails = {"field/truth/trail", "field/dead_reckoning/trail", "field/estimators/fake/trail"}
    assert set(field.visualizer_overrides) == trails
    assert {f"/{path}" for path in trails} <= set(rows), "the overrides name logged entities"
    for (ranges,) in field.visualizer_overrides.values():
        assert {r["timeline"] for r in _arrow(ranges.ranges)} == {STEP, SIM_TIME}
        assert all(r["range"]["start"] is None for r in _arrow(ranges.ranges))  # from the start

    assert isinstance(side, rrb.Vertical)
    tabs, nees, events = side.contents
    assert isinstance(events, rrb.TextLogView) and events.origin == "events"
    assert any(path.startswith("/events/") for path in rows)
    assert isinstance(tabs, rrb.Tabs)
    series = [*tabs.contents, nees]
    assert all(isinstance(view, rrb.TimeSeriesView) for view in series)
    origins = [view.origin for view in series]
    assert origins == ["errors/position", "errors/heading", "errors/landmarks", "errors/nees"]
    for origin in origins:
        assert f"/{origin}/fake" in rows, f"{origin} shows the logged series"
    for panel in (blueprint.blueprint_panel, blueprint.selection_panel, blueprint.time_panel):
        assert panel.state == "collapsed"

    without_estimators = default_blueprint().root_container
    assert [type(view) for view in without_estimators.contents[1].contents] == [rrb.TextLogView]


def test_every_plot_opens_on_the_whole_run_with_its_legend_above_the_curves():
    """Linked to the time panel, the plots showed its window: the last ~1,700 steps of a
    gutmann run. Each plot's own range is the whole run; the error plots get the y ranges
    given, the NEES plot [0, 3 x the band's upper bound] and no legend."""
    ranges = {"position": (0.0, 0.8), "heading": (-0.1, 0.3)}
    tabs, nees, _ = (
        default_blueprint(None, ["ekf"], y_ranges=ranges).root_container.contents[1].contents
    )
    for view in [*tabs.contents, nees]:
        assert _property(view, "TimeAxis", "view_range") == [{"start": None, "end": None}]
        assert _property(view, "TimeAxis", "link") == [rrb.components.LinkAxis.Independent.value]
    position, heading, landmarks = tabs.contents
    assert _property(position, "ScalarAxis", "range") == [[0.0, 0.8]]
    assert _property(heading, "ScalarAxis", "range") == [[-0.1, 0.3]]
    assert "ScalarAxis" not in landmarks.properties  # no data range known: the viewer's
    for view in tabs.contents:
        assert _property(view, "PlotLegend", "corner") == [rrb.Corner2D.RightTop.value]
        assert _property(view, "PlotLegend", "visible") == [True]
    assert _property(nees, "ScalarAxis", "range") == [[0.0, pytest.approx(3 * chi2_band(3)[1])]]
    assert _property(nees, "PlotLegend", "visible") == [False]


def test_error_ranges_leave_the_top_half_to_the_legend():
    ranges = error_ranges(
        {
            "position": [np.array([0.1, 0.3, np.nan]), np.array([0.2])],
            "heading": [np.array([-0.05, 0.02])],
            "landmarks": [np.array([np.nan])],
        }
    )
    assert ranges["position"] == (0.0, pytest.approx(0.6))
    low, high = ranges["heading"]
    assert (low, high) == (pytest.approx(-0.05), pytest.approx(0.15))
    assert 0.05 - low <= 0.5 * (high - low), "the curves fill the lower half"
    assert "landmarks" not in ranges


def test_the_dead_reckoning_baseline_stays_out_of_the_field_view_and_debug_out_of_the_log():
    field, side = default_blueprint(None, ["ekf", "dead_reckoning"]).root_container.contents
    (hidden,) = field.visualizer_overrides["field/estimators/dead_reckoning"]
    assert isinstance(hidden, rrb.EntityBehavior) and _arrow(hidden.visible) == [False]
    assert "field/estimators/ekf" not in field.visualizer_overrides
    events = side.contents[-1]
    levels = set(_property(events, "TextLogRows", "filter_by_log_level"))
    assert {"INFO", "WARN", "ERROR"} <= levels and "DEBUG" not in levels
