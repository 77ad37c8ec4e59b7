"""The scenario loader: shipped names, loading from names, paths and text, resolving, dumps."""

from __future__ import annotations

from pathlib import Path

import pytest

import scenarios
from scenarios import ScenarioError


def test_names_lists_the_shipped_scenarios():
    assert {"gutmann", "thesis_synthetic"} <= set(scenarios.names())
    assert scenarios.names() == sorted(scenarios.names())


@pytest.mark.parametrize("name", scenarios.names())
def test_text_and_dumps_round_trip(name):
    scenario = scenarios.load(name)
    assert scenarios.loads(scenario.text) == scenario
    again = scenarios.loads(scenarios.dumps(scenario))
    assert again == scenario and again.source == "<string>"


def test_unknown_name_and_missing_file():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'nope'.*gutmann"):
        scenarios.load("nope")
    with pytest.raises(ScenarioError, match="unknown scenario"):
        scenarios.load(Path("/nonexistent/dir/x.toml"))


class _CallersError(Exception):
    pass


def test_resolve_takes_a_name_a_path_or_a_scenario_with_overrides(tmp_path):
    gutmann = scenarios.load("gutmann")
    path = tmp_path / "mine.toml"
    path.write_text(gutmann.text)
    assert scenarios.resolve("gutmann") == gutmann
    assert scenarios.resolve(path) == gutmann and scenarios.resolve(str(path)) == gutmann
    assert scenarios.resolve(gutmann) is gutmann
    changed = scenarios.resolve("gutmann", {"sensor.max_range": 2.5})
    assert changed == gutmann.with_overrides({"sensor.max_range": 2.5})
    with pytest.raises(_CallersError, match=r"scenario: expected a scenario name.*got 42"):
        scenarios.resolve(42, error=_CallersError)
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'"):
        scenarios.resolve("nope", error=_CallersError)
