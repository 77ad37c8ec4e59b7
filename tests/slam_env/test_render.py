"""Top-down rgb_array pictures."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import scenarios
import slam_env
from slam_env import render
from slam_env.field import COLOR_RGB
from slam_env.rays import RAY_COLORS, ray_classes


@pytest.mark.parametrize("name", scenarios.names())
def test_render_draws_field_poles_and_robot_where_they_are(name):
    env = gym.make(slam_env.ENV_ID, scenario=name, render_mode="rgb_array")
    pilot = slam_env.autopilot(env)
    _, info = env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step(pilot(info))
    frame = env.render()
    geometry = env.unwrapped.geometry
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape == render.image_shape(geometry)
    scenario = env.unwrapped.scenario
    for pole in scenario.field.poles:
        row, column = render.to_pixel(geometry, *pole.position)
        top, bottom = (np.array(COLOR_RGB[color]) for color in pole.colors)
        assert np.array_equal(frame[row, column], bottom), "the inner disc is the bottom band"
        ring = frame[row - 8 : row + 9, column - 8 : column + 9].reshape(-1, 3)
        assert np.any(np.all(ring == top, axis=1)), "the outer ring is the top band"
    robot = np.all(frame == np.array(render.ROBOT), axis=2)
    rows, columns = np.nonzero(robot)
    x, y, _ = info["pose"]
    row, column = render.to_pixel(geometry, x, y)
    assert abs(rows.mean() - row) < 3 and abs(columns.mean() - column) < 3
    area = robot.sum() / render.pixels_per_metre(geometry) ** 2
    robot_spec = scenario.robot
    assert area == pytest.approx(robot_spec.length * robot_spec.width, rel=0.25)
    assert np.any(np.all(frame == np.array(render.FIELD_OF_VIEW), axis=2))


def test_render_without_mode_returns_none_and_pictures_differ_over_time():
    env = gym.make(slam_env.ENV_ID, scenario="gutmann", render_mode="rgb_array")
    pilot = slam_env.autopilot(env)
    _, info = env.reset(seed=0)
    first = env.render()
    for _ in range(60):
        _, _, _, _, info = env.step(pilot(info))
    assert not np.array_equal(first, env.render())
    detections = env.unwrapped._last_detections.valid.sum()
    assert detections > 0
    assert np.any(np.all(env.render() == np.array(RAY_COLORS["correct"]), axis=2))
    bare = gym.make(slam_env.ENV_ID, scenario="gutmann")
    bare.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert bare.unwrapped.render() is None


def test_rays_take_the_colour_of_their_class_as_in_the_viewer():
    """Misidentified detections are drawn red, correct ones light green, unidentified grey:
    the classes and colours of slam_env.rays, which the Rerun viewer draws too."""
    env = gym.make(
        slam_env.ENV_ID,
        scenario="gutmann",
        render_mode="rgb_array",
        overrides={"sensor.misidentification_rate": 0.3, "sensor.unidentified_rate": 0.3},
    )
    pilot = slam_env.autopilot(env)
    _, info = env.reset(seed=0)
    seen: set[str] = set()
    for _ in range(300):
        _, _, _, _, info = env.step(pilot(info))
        detections = env.unwrapped._last_detections
        valid = detections.valid == 1
        classes = set(ray_classes(detections.signature[valid], detections.true_signature[valid]))
        if not classes - seen:
            continue
        frame = env.render()
        for name in classes:
            assert np.any(np.all(frame == np.array(RAY_COLORS[name]), axis=2)), name
        seen |= classes
    assert {"correct", "misidentified", "unidentified"} <= seen


def test_the_heading_arrow_reaches_past_the_front_of_the_body():
    env = gym.make(slam_env.ENV_ID, scenario="gutmann", render_mode="rgb_array")
    _, info = env.reset(seed=0)
    frame = env.render()
    geometry = env.unwrapped.geometry
    x, y, theta = info["pose"]
    length = env.unwrapped.scenario.robot.length
    for reach, expected in ((0.3 * length, True), (0.7 * length, True), (-0.3 * length, False)):
        row, column = render.to_pixel(
            geometry, x + reach * np.cos(theta), y + reach * np.sin(theta)
        )
        around = frame[row - 1 : row + 2, column - 1 : column + 2].reshape(-1, 3)
        assert np.any(np.all(around == np.array(render.HEADING), axis=1)) == expected, reach
