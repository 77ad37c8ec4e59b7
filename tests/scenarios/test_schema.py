"""The scenario schema: shipped scenarios typed and frozen, every rule with a message that names
the file and the key, every key documented."""

from __future__ import annotations

import dataclasses
import pickle
import re
from pathlib import Path

import pytest

import scenarios
from scenarios import Scenario, ScenarioError
from scenarios.kinds import OptionalTable, Table, Tables, schema_fields
from tests.scenarios.texts import BASE

DOCS = Path(__file__).resolve().parents[2] / "docs" / "scenarios.md"


def _edit(pattern: str, replacement: str) -> str:
    text, count = re.subn(pattern, replacement, BASE, count=1, flags=re.MULTILINE)
    assert count == 1, pattern
    return text


@pytest.mark.parametrize("name", scenarios.names())
def test_shipped_scenario_is_typed_and_frozen(name):
    scenario = scenarios.load(name)
    assert scenario.name == name
    assert scenario.source == name, "a shipped scenario's source is its name, on every machine"
    assert isinstance(scenario.dt, float) and scenario.dt > 0
    assert isinstance(scenario.max_episode_steps, int)
    assert isinstance(scenario.sensor.max_detections, int)
    ids = [pole.id for pole in scenario.field.all_landmarks]
    assert ids == sorted(set(ids)) and all(isinstance(i, int) for i in ids)
    if scenario.robot.kind == "legged":  # the AIBO's six poles
        assert [pole.id for pole in scenario.field.poles] == list(range(6))
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.dt = 1.0  # type: ignore[misc]
    assert hash(scenario) == hash(scenarios.load(name))
    assert pickle.loads(pickle.dumps(scenario)) == scenario


@pytest.mark.parametrize("name", scenarios.names())
def test_mirror_twins_share_x_and_swap_their_bands(name):
    poles = {pole.id: pole for pole in scenarios.load(name).field.poles}
    for pole in poles.values():
        twin = poles[pole.twin]
        assert twin.twin == pole.id
        assert twin.position == (pole.position[0], -pole.position[1])
        assert twin.colors == pole.colors[::-1]


def test_gutmann_field_is_the_one_of_the_design():
    field = scenarios.load("gutmann").field
    assert (field.length, field.width) == (3.0, 2.0)
    assert {pole.position for pole in field.poles} == {
        (x, y) for x in (-1.5, 0.0, 1.5) for y in (-1.0, 1.0)
    }
    assert field.marked_points == ((0.0, 0.0), (0.5, 0.0), (0.5, -0.5), (-1.0, 0.5), (-1.0, 0.0))


BAD_FILES = {
    "unknown key": (
        _edit(r"^fov_deg = .*$|^max_range = ", "fov = 50.0\nmax_range = "),
        r"sensor\.fov: unknown key; sensor takes: max_range",
    ),
    "unknown top-level key": ("colour = 1\n" + BASE, r"colour: unknown key; the top level takes"),
    "wrong type": (
        _edit(r"^max_range = .*$", 'max_range = "far"'),
        r'sensor\.max_range: expected a number > 0, got "far"',
    ),
    "boolean for a number": (
        _edit(r"^dt = .*$", "dt = true"),
        r"dt: expected a number > 0, got true",
    ),
    "float for an integer": (
        _edit(r"^max_detections = .*$", "max_detections = 3.5"),
        r"sensor\.max_detections: expected an integer from 1 to 4,096, got 3\.5",
    ),
    "impossible probability": (
        _edit(r"^detection_probability = .*$", "detection_probability = 1.5"),
        r"sensor\.detection_probability: expected a number in \[0, 1\]",
    ),
    "negative noise": (
        _edit(r"^range_std_fraction = .*$", "range_std_fraction = -0.1"),
        r"sensor\.range_std_fraction: expected a number >= 0",
    ),
    "pan beyond the ERS-210 limit": (
        _edit(r"^pan_amplitude_deg = .*$", "pan_amplitude_deg = 95.0"),
        r"head\.pan_amplitude_deg: expected a number in \[0, 89\.6\]",
    ),
    "pan too fast": (
        _edit(r"^pan_period = .*$", "pan_period = 2.0"),
        r"head\.pan_period: expected a period >= 3\.26",
    ),
    "minimum range beyond the maximum": (
        _edit(r"^max_range = .*$", "max_range = 3.6\nmin_range = 4.0"),
        r"sensor\.min_range: expected a range < max_range = 3\.6, got 4",
    ),
    "frames off the substep grid": (
        _edit(r"^frame_rate = .*$", "frame_rate = 24.0"),
        r"sensor\.frame_rate: expected a rate whose frame interval",
    ),
    "missing key": (_edit(r"^dt = .*\n", ""), r"dt: missing; expected a number > 0"),
    "wrong colour": (
        _edit(r'colors = \["blue", "magenta"\]', 'colors = ["blue", "red"]'),
        r'field\.poles\.0\.colors\.1: expected one of "green", "magenta"',
    ),
    "asymmetric twin": (
        _edit(r"^twin = 1$", "twin = 2"),
        r"field\.poles\.0\.twin: expected -1 or the id of another pole",
    ),
    "duplicate pole id": (
        _edit(r"^id = 1$", "id = 0"),
        r"field\.poles\.1\.id: expected an id no other landmark has",
    ),
    "pole outside the field": (
        _edit(r"^position = \[-1\.5, -1\.0\]", "position = [-1.6, -1.0]"),
        r"field\.poles\.0\.position: expected a point on or inside",
    ),
    "start in a wall": (
        _edit(r"^start_position = .*$", "start_position = [1.45, 0.0]"),
        r"robot\.start_position: expected a point at least",
    ),
    "route off the marked points": (
        _edit(r"^route = .*$", "route = [1, 7]"),
        r"pilot\.waypoints\.route\.1: expected an index of field\.marked_points",
    ),
    "both pilot tables": (
        BASE + "\n[pilot.loop]\nhalf_length = 1.0\nhalf_width = 0.5\n"
        "corner_radius = 0.2\nsteps_per_round = 100\n",
        r"pilot: expected exactly one of the tables",
    ),
    "malformed TOML": (BASE + "\n[sensor\n", r"malformed TOML"),
    "unknown estimator": (
        BASE + "\n[estimators.nonexistent_estimator]\nn_particles = 10\n",
        r"estimators\.nonexistent_estimator: unknown estimator",
    ),
    "no particles": (
        _edit(r"^n_particles = 100$", "n_particles = 0"),
        r"estimators\.fastslam1\.n_particles: expected an integer >= 1, got 0 "
        r"\(estimator 'fastslam1'\)",
    ),
    "unknown association": (
        _edit(r'(\[estimators\.fastslam2\][^\[]*)association = "gated"', r'\1association = "nope"'),
        r"estimators\.fastslam2\.association: expected one of 'known', 'gated', 'unknown', "
        r"'jcbb', got 'nope'",
    ),
    "more steps than 64 bits hold": (
        _edit(r"^max_episode_steps = .*$", "max_episode_steps = 99999999999999999999"),
        r"max_episode_steps: expected an integer from 1 to 2\^63 - 1, got 99999999999999999999",
    ),
    "more detection slots than a step can carry": (
        _edit(r"^max_detections = .*$", "max_detections = 5000"),
        r"sensor\.max_detections: expected an integer from 1 to 4,096, got 5000",
    ),
    "more substeps than a step can run": (
        _edit(r"^substeps = .*$", "substeps = 1000000"),
        r"physics\.substeps: expected an integer from 1 to 100,000, got 1000000",
    ),
    "a pole id beyond 64 bits": (
        _edit(r"^id = 5$", "id = 9223372036854775808"),
        r"field\.poles\.5\.id: expected an integer from 0 to 2\^63 - 1",
    ),
    "an estimator integer beyond 64 bits": (
        _edit(r"^n_particles = 100$", "n_particles = 100000000000000000000"),
        r"estimators\.fastslam1\.n_particles: expected an integer from -2\^63 to 2\^63 - 1",
    ),
    "contradicting estimator values": (
        _edit(
            r"^\[estimators\.ekf\]$",
            "[estimators.ekf]\ngate_probability = 0.99\nnew_landmark_probability = 0.9",
        ),
        r"estimators\.ekf\.new_landmark_probability: expected at least gate_probability",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_file_raises_scenario_error_naming_file_and_key(case, tmp_path):
    text, expected = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=expected) as error:
        scenarios.load(path)
    assert str(path) in str(error.value)
    with pytest.raises(ScenarioError, match=expected):
        scenarios.loads(text)


def _dotted_keys(cls: type, prefix: str = "") -> list[str]:
    keys = []
    for field in schema_fields(cls):
        key = f"{prefix}{field.name}"
        kind = field.metadata["kind"]
        if isinstance(kind, Table | OptionalTable | Tables):
            keys.append(key)
            keys.extend(_dotted_keys(kind.cls, key + "."))
        else:
            keys.append(key)
    return keys


def test_every_key_is_documented():
    text = DOCS.read_text()
    missing = [key for key in _dotted_keys(Scenario) if f"`{key}`" not in text]
    assert not missing, f"docs/scenarios.md does not document {missing}"
