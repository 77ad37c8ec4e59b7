"""Scenarios of many landmarks made from shipped ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scenarios
from scenarios import ScenarioError
from scenarios.worlds import FIELD_SIDE, landmark_field, scattered_landmarks


def _loop_path(loop, samples: int = 4000) -> np.ndarray:
    """(samples, 2) points along the rounded rectangle, computed here by its pieces."""
    a, b, r = (
        loop.half_length - loop.corner_radius,
        loop.half_width - loop.corner_radius,
        loop.corner_radius,
    )
    angles = np.linspace(0.0, 2 * math.pi, samples)
    corner = np.stack([np.sign(np.cos(angles)) * a, np.sign(np.sin(angles)) * b], axis=1)
    arc = corner + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    straight_x = np.stack([np.linspace(-a, a, samples), np.full(samples, loop.half_width)], axis=1)
    straight_y = np.stack([np.full(samples, loop.half_length), np.linspace(-b, b, samples)], axis=1)
    path = np.concatenate([arc, straight_x, -straight_x, straight_y, -straight_y])
    return path + np.asarray(loop.center)


@pytest.mark.parametrize("name", scenarios.names())
def test_scattered_landmarks_keep_clear_of_the_route(name):
    base = scenarios.load(name)
    scenario = scattered_landmarks(base, 200, seed=3, clearance=0.2, radius=0.01)
    positions = np.array(scenario.field.landmarks.positions)
    assert scenario.field.poles == () and scenario.pole_ids == tuple(range(200))
    assert np.all(np.abs(positions) <= [base.field.length / 2, base.field.width / 2])
    start = np.asarray(base.robot.start_position)
    assert np.hypot(*(positions - start).T).min() >= 0.2
    if base.pilot.loop is not None:
        path = _loop_path(base.pilot.loop)
    else:
        marked = np.asarray(base.field.marked_points)
        stops = [start, *(marked[i] for i in base.pilot.waypoints.route)]
        path = np.concatenate(
            [np.linspace(p, q, 400) for p, q in zip(stops, stops[1:] + stops[1:2], strict=True)]
        )
    gaps = np.hypot(*(positions[:, None] - path[None]).transpose(2, 0, 1))
    assert gaps.min() >= 0.2 - 2e-3  # the path sampled every few millimetres
    again = scattered_landmarks(base, 200, seed=3, clearance=0.2, radius=0.01)
    assert again == scenario and scattered_landmarks(base, 200, seed=4) != scenario


def test_landmark_field_is_the_large_field_of_the_bench():
    field = landmark_field(scenarios.load("thesis_synthetic"), 1000)
    assert field.field.length == field.field.width == FIELD_SIDE
    assert len(field.pole_ids) == 1000
    assert scenarios.loads(field.text) == field
    with pytest.raises(ScenarioError, match=r"needs a scenario with \[pilot\.loop\]"):
        landmark_field(scenarios.load("gutmann"))
    with pytest.raises(ScenarioError, match="count: expected an integer >= 1"):
        scattered_landmarks(scenarios.load("gutmann"), 0)
    with pytest.raises(ScenarioError, match="cannot place 10 landmarks 5 m clear"):
        scattered_landmarks(scenarios.load("gutmann"), 10, clearance=5.0)
