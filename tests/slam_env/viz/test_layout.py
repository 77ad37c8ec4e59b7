"""The field as drawn: from a scenario, or from a real log's landmarks alone."""

from __future__ import annotations

import numpy as np

import scenarios
from slam_env.viz.layout import FieldLayout, dataset_layout


def test_a_scenario_layout_has_its_coloured_poles_and_a_readable_camera_cone(dataset):
    scenario = scenarios.load("gutmann")
    layout = FieldLayout.from_scenario(scenario)
    assert (layout.length, layout.width) == (scenario.field.length, scenario.field.width)
    assert len(layout.pole_colors) == len(layout.pole_ids) == 6
    assert layout.reach <= 0.5 * layout.length
    from_dataset = dataset_layout(dataset)  # the synthetic episode carries the gutmann scenario
    assert from_dataset.pole_colors == layout.pole_colors
    np.testing.assert_array_equal(from_dataset.pole_positions, layout.pole_positions)


def test_a_field_known_only_by_its_landmarks_holds_them_all():
    positions = np.array([[-1.5, 1.0], [2.0, -0.5], [np.nan, np.nan]])
    layout = FieldLayout.from_landmarks(np.array([1, 2, 3]), positions)
    assert (layout.length, layout.width) == (4.0, 2.0)
    assert layout.pole_colors == () and len(layout.marked_points) == 0
