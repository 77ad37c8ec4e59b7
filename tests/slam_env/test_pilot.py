"""The scripted pilots: the gutmann figure-eight through the marked points, the synthetic
loop of exactly 1,000 steps a round."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import scenarios
import slam_env
from slam_env.pilot import LoopPilot, WaypointPilot, loop_length, loop_pose
from tests.slam_env.sim_episodes import episode


def test_autopilot_picks_the_scenarios_pilot():
    for name, kind in (("gutmann", WaypointPilot), ("thesis_synthetic", LoopPilot)):
        env = gym.make(slam_env.ENV_ID, scenario=name)
        assert isinstance(slam_env.autopilot(env), kind)
        assert isinstance(slam_env.autopilot(env.unwrapped), kind)


def test_gutmann_pilot_walks_the_figure_eight_through_the_marked_points():
    scenario = scenarios.load("gutmann")
    steps = episode("gutmann")
    markers = steps["info/marker"]
    reached = markers[markers >= 0]
    route = scenario.pilot.waypoints.route
    # The robot starts on point 0, then visits the route in order, lap after lap.
    assert reached[0] == 0
    expected = [route[i % len(route)] for i in range(len(reached) - 1)]
    assert reached[1:].tolist() == expected
    assert len(reached) >= 6 * 9, "about ten laps of the figure-eight in 58 minutes"
    points = np.array(scenario.field.marked_points)
    at = steps["info/pose"][markers >= 0, :2]
    distances = np.hypot(*(at - points[reached]).T)
    assert distances.max() <= scenario.field.marker_tolerance
    # Human-like: bounded speeds and smooth commands.
    actions = steps["action"]
    waypoints = scenario.pilot.waypoints
    assert np.all(actions[:, 0] <= waypoints.cruise_speed + 1e-12)
    assert np.all(actions[:, 1] == 0.0)
    assert np.all(np.abs(actions[:, 2]) <= waypoints.max_turn_rate + 1e-12)
    change = np.abs(np.diff(actions, axis=0))
    assert change[:, 0].max() <= waypoints.acceleration * scenario.dt + 1e-12
    assert change[:, 2].max() <= waypoints.turn_acceleration * scenario.dt + 1e-12
    # It stays well inside the field, away from the poles.
    poses = steps["info/pose"]
    assert np.abs(poses[:, 0]).max() < 1.3 and np.abs(poses[:, 1]).max() < 0.8


def test_synthetic_pilot_walks_four_rounds_of_1000_steps():
    scenario = scenarios.load("thesis_synthetic")
    steps = episode("thesis_synthetic")
    loop = scenario.pilot.loop
    assert scenario.max_episode_steps == 4 * loop.steps_per_round == 4000
    poses = steps["info/pose"]
    assert len(poses) == 4001
    start = np.array(scenario.robot.start_position)
    for round_end in range(0, 4001, loop.steps_per_round):
        assert np.hypot(*(poses[round_end, :2] - start)) < 0.005
    reference = np.array(
        [loop_pose(loop, k * loop_length(loop) / loop.steps_per_round) for k in range(4000)]
    )
    assert np.hypot(*(poses[:4000, :2] - reference[:, :2]).T).max() < 0.01
    # "Bigger steps" than gutmann's (thesis 5.1.1): compare the mean true step length.
    gutmann = episode("gutmann")["info/pose"]
    synthetic_step = np.hypot(*np.diff(poses[:, :2], axis=0).T).mean()
    gutmann_step = np.hypot(*np.diff(gutmann[:, :2], axis=0).T).mean()
    assert synthetic_step > 1.2 * gutmann_step


@pytest.mark.parametrize("clockwise", [False, True])
def test_loop_pose_is_continuous_and_closes(clockwise):
    loop = scenarios.load("thesis_synthetic").pilot.loop
    if clockwise:
        loop = (
            scenarios.load("thesis_synthetic")
            .with_overrides({"pilot.loop.clockwise": True, "robot.start_position": [0.0, 0.75]})
            .pilot.loop
        )
    length = loop_length(loop)
    samples = np.array([loop_pose(loop, s) for s in np.linspace(0.0, length, 5001)])
    gaps = np.hypot(*np.diff(samples[:, :2], axis=0).T)
    assert gaps.max() == pytest.approx(length / 5000, rel=1e-6)
    np.testing.assert_allclose(samples[0], samples[-1], atol=1e-12)
    headings = np.arctan2(np.diff(samples[:, 1]), np.diff(samples[:, 0]))
    turn = np.angle(np.exp(1j * (headings - samples[:-1, 2])))
    # A chord leaves the tangent by half the angle it turns: (chord / radius) / 2 on arcs.
    assert np.abs(turn).max() < 0.51 * gaps.max() / loop.corner_radius
    assert samples[0, 1] == (0.75 if clockwise else -0.75)


def test_pilots_are_deterministic_given_the_infos():
    steps = episode("gutmann", max_steps=600)
    env = gym.make(slam_env.ENV_ID, scenario="gutmann")
    pilot = slam_env.autopilot(env)
    keys = [key[5:] for key in steps if key.startswith("info/")]
    replayed = [pilot({key: steps[f"info/{key}"][index] for key in keys}) for index in range(600)]
    np.testing.assert_array_equal(np.array(replayed), steps["action"])


def test_pilot_restarts_its_route_on_reset():
    env = gym.make(slam_env.ENV_ID, scenario="gutmann")
    pilot = slam_env.autopilot(env)

    def actions_after_reset(steps: int) -> list[np.ndarray]:
        _, info = env.reset(seed=1)
        actions = []
        for _ in range(steps):
            actions.append(pilot(info))
            _, _, _, _, info = env.step(actions[-1])
        return actions

    first = actions_after_reset(400)
    again = actions_after_reset(400)
    np.testing.assert_array_equal(first, again)
    assert not math.isclose(np.abs(np.array(first)).sum(), 0.0)
