"""Dotted-key overrides: a new validated scenario that round-trips, the loader's messages."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios import ScenarioError


@pytest.mark.parametrize("name", scenarios.names())
def test_overrides_give_a_new_validated_scenario_that_round_trips(name):
    scenario = scenarios.load(name)
    radius_key = "field.poles.0.radius" if scenario.field.poles else "field.landmarks.radius"
    changed = scenario.with_overrides(
        {
            "sensor.misidentification_rate": 0.1,
            radius_key: np.float64(0.04),
            "sensor.max_detections": np.int64(40),
            "robot.start_position": (0.1, -0.2) if name == "gutmann" else [0.0, -0.75],
        }
    )
    assert changed.sensor.misidentification_rate == 0.1
    assert changed.field.all_landmarks[0].radius == 0.04
    assert changed.sensor.max_detections == 40 and isinstance(changed.sensor.max_detections, int)
    assert changed != scenario and scenario.sensor.max_detections != 40
    assert scenarios.loads(changed.text) == changed
    assert "sensor.misidentification_rate = 0.1" in changed.text


def test_override_errors_use_the_same_messages():
    scenario = scenarios.load("gutmann")
    with pytest.raises(
        ScenarioError, match=r'sensor\.fov_deg: expected a number in \(0, 180\], got "wide"'
    ):
        scenario.with_overrides({"sensor.fov_deg": "wide"})
    with pytest.raises(ScenarioError, match=r"sensor\.fov: unknown key"):
        scenario.with_overrides({"sensor.fov": 50.0})
    with pytest.raises(ScenarioError, match=r"field\.poles\.9: no such key or array index"):
        scenario.with_overrides({"field.poles.9.radius": 0.1})
    with pytest.raises(ScenarioError, match="with overrides"):
        scenario.with_overrides({"dt": -1.0})
    with pytest.raises(ScenarioError, match=r"with overrides\): dt: expected a number, boolean"):
        scenario.with_overrides({"dt": None})
