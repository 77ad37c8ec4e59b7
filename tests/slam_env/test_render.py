"""Top-down rgb_array pictures."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import scenarios
import slam_env
from slam_env import render
from slam_env.field import COLOR_RGB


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
    area = robot.sum() / render.SCALE**2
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
    assert np.any(np.all(env.render() == np.array(render.RAY), axis=2))
    bare = gym.make(slam_env.ENV_ID, scenario="gutmann")
    bare.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert bare.unwrapped.render() is None
