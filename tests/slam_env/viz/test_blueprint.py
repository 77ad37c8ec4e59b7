"""The default blueprint: the field large beside the error plots and the event log, naming
entities the recording holds."""

from __future__ import annotations

import rerun.blueprint as rrb

import scenarios
from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.columns import SIM_TIME, STEP
from slam_env.viz.layout import FieldLayout


def _arrow(batch) -> list:
    return batch.as_arrow_array().to_pylist()


def test_the_default_blueprint_shows_the_field_large_beside_errors_and_events(recorded):
    rows, static = recorded
    layout = FieldLayout.from_scenario(scenarios.load("gutmann"))
    blueprint = default_blueprint(layout, ["fake"])
    root = blueprint.root_container
    assert isinstance(root, rrb.Horizontal) and len(root.contents) == 2
    field, side = root.contents
    shares = dict(zip(("field", "side"), root.column_shares, strict=True))
    assert shares["field"] > shares["side"], "the field view takes the larger column"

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
    for ranges in field.visualizer_overrides.values():
        assert {r["timeline"] for r in _arrow(ranges.ranges)} == {STEP, SIM_TIME}
        assert all(r["range"]["start"] is None for r in _arrow(ranges.ranges))  # from the start

    assert isinstance(side, rrb.Vertical)
    *plots, events = side.contents
    assert isinstance(events, rrb.TextLogView) and events.origin == "events"
    assert "/events" in rows
    tabs, *series = plots
    assert isinstance(tabs, rrb.Tabs)
    series = [*tabs.contents, *series]
    assert all(isinstance(view, rrb.TimeSeriesView) for view in series)
    origins = [view.origin for view in series]
    assert origins == ["errors/position", "errors/heading", "errors/landmarks", "errors/nees"]
    for origin in origins:
        assert f"/{origin}/fake" in rows, f"{origin} shows the logged series"
    for panel in (blueprint.blueprint_panel, blueprint.selection_panel, blueprint.time_panel):
        assert panel.state == "collapsed"

    without_estimators = default_blueprint().root_container
    assert [type(view) for view in without_estimators.contents[1].contents] == [rrb.TextLogView]
