"""The field's landmarks: poles with or without colours and twins, point landmarks given as
arrays, validated across both; robot kinds and their action limits."""

from __future__ import annotations

import pytest

import scenarios
from scenarios import ScenarioError

SYNTHETIC = scenarios.load("thesis_synthetic")
POINTS = {"ids": [10, 11, 12], "positions": [[0.5, 0.5], [-0.5, 0.5], [1.0, -0.9]]}


def test_landmarks_given_as_arrays_follow_the_poles():
    scenario = SYNTHETIC.with_overrides({"field.landmarks": {**POINTS, "radius": 0.02}})
    landmarks = scenario.field.all_landmarks
    assert scenario.pole_ids == (0, 1, 2, 3, 4, 5, 10, 11, 12)
    assert landmarks[:6] == scenario.field.poles
    assert [pole.position for pole in landmarks[6:]] == [tuple(p) for p in POINTS["positions"]]
    assert all(
        pole.colors is None and pole.twin == -1 and pole.radius == 0.02 and pole.solid
        for pole in landmarks[6:]
    )
    assert scenarios.loads(scenario.text) == scenario
    assert scenarios.loads(scenarios.dumps(scenario)) == scenario


def test_a_field_of_uncoloured_points_alone():
    scenario = SYNTHETIC.with_overrides(
        {"field.poles": [{"id": 3, "position": [0.0, 1.0]}], "field.landmarks": POINTS}
    )
    assert scenario.field.poles[0].colors is None
    assert "colors" not in scenarios.dumps(scenario)
    assert scenario.pole_ids == (3, 10, 11, 12)


BAD = {
    "no landmark": ({"field.poles": []}, r"field: expected at least one landmark"),
    "id of a pole again": (
        {"field.landmarks": {"ids": [5], "positions": [[0.0, 0.0]]}},
        r"field\.landmarks\.ids\.0: expected an id no other landmark has, got 5",
    ),
    "id twice among the points": (
        {"field.landmarks": {"ids": [7, 7], "positions": [[0.0, 0.0], [0.1, 0.0]]}},
        r"field\.landmarks\.ids\.1: expected an id no other landmark has",
    ),
    "positions not one per id": (
        {"field.landmarks": {"ids": [7, 8], "positions": [[0.0, 0.0]]}},
        r"field\.landmarks\.positions: expected 2 positions, one per id",
    ),
    "a point outside": (
        {"field.landmarks": {"ids": [7], "positions": [[2.0, 0.0]]}},
        r"field\.landmarks\.positions\.0: expected a point on or inside the 3 m x 2 m field",
    ),
    "twin of a point": (
        {"field.poles.0.twin": 7, "field.landmarks": {"ids": [7], "positions": [[0.0, 0.5]]}},
        r"field\.poles\.0\.twin: expected -1 or the id of another pole whose twin is 0",
    ),
    "start on a solid point": (
        {"field.landmarks": {"ids": [7], "positions": [[0.0, -0.75]]}},
        r"robot\.start_position: expected a point at least .* from pole 7",
    ),
    "unknown robot kind": ({"robot.kind": "wheeled"}, r'robot\.kind: expected one of "legged"'),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_landmarks_are_refused_naming_the_key(case):
    overrides, expected = BAD[case]
    with pytest.raises(ScenarioError, match=expected):
        SYNTHETIC.with_overrides(overrides)


def test_the_robot_may_start_on_a_landmark_that_is_no_body():
    marks = {"ids": [7], "positions": [[0.0, -0.75]], "solid": False}
    assert SYNTHETIC.with_overrides({"field.landmarks": marks}).pole_ids[-1] == 7


def test_a_differential_robot_has_no_sideways_limit():
    gait = SYNTHETIC.gait
    assert SYNTHETIC.robot.kind == "legged"
    assert SYNTHETIC.action_limits == (gait.max_forward, gait.max_sideways, gait.max_turn)
    differential = SYNTHETIC.with_overrides({"robot.kind": "differential"})
    assert differential.action_limits == (gait.max_forward, 0.0, gait.max_turn)
