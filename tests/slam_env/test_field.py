"""Field geometry: the pole table and marked points."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from slam_env.field import COLOR_CODES, FieldGeometry, MarkerTracker


def test_log_colour_codes():
    assert COLOR_CODES == {"green": 0, "magenta": 1, "yellow": 2, "blue": 3}


@pytest.mark.parametrize("name", scenarios.names())
def test_geometry_arrays_follow_the_scenario(name):
    scenario = scenarios.load(name)
    geometry = FieldGeometry(scenario)
    landmarks = scenario.field.all_landmarks
    assert geometry.pole_positions.shape == (len(landmarks), 2)
    assert geometry.pole_ids.dtype == np.int64
    np.testing.assert_array_equal(geometry.pole_twins, [pole.twin for pole in landmarks])
    assert geometry.marked_points.shape == (len(scenario.field.marked_points), 2)
    assert geometry.contains(0.0, 0.0, margin=0.9)
    assert not geometry.contains(scenario.field.length / 2 + 0.1, 0.0)


def test_marker_is_reported_once_per_visit():
    tracker = MarkerTracker(FieldGeometry(scenarios.load("gutmann")))
    tolerance = scenarios.load("gutmann").field.marker_tolerance
    assert tracker.update(0.5 + 0.9 * tolerance, 0.0) == 1
    assert tracker.update(0.5, 0.0) == -1, "still inside: the same visit"
    assert tracker.update(0.5 + 1.5 * tolerance, 0.0) == -1, "not yet re-armed"
    assert tracker.update(0.5, 0.0) == -1
    assert tracker.update(0.5 + 2.5 * tolerance, 0.0) == -1
    assert tracker.update(0.5, 0.01) == 1, "a new visit after leaving twice the tolerance"
    assert tracker.update(1.2, 0.9) == -1
    tracker.reset()
    assert tracker.update(-1.0, 0.5) == 3
