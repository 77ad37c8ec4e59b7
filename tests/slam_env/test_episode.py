"""The one episode loop: what it yields, where it stops, what it counts."""

import gymnasium as gym
import numpy as np

import slam_env
from slam_env.episode import Transition, statistics, transitions
from slam_env.pilot import autopilot, drive

STEPS = 5


def test_transitions_yield_the_reset_pair_then_one_per_step_until_the_time_limit():
    env = gym.make(
        slam_env.ENV_ID, scenario="thesis_synthetic", overrides={"max_episode_steps": STEPS}
    )
    episode = list(transitions(env, autopilot(env), seed=0))
    assert len(episode) == STEPS + 1 and all(isinstance(t, Transition) for t in episode)
    assert episode[0].action is None and episode[0].info["time"] == 0.0
    assert all(t.action.shape == (3,) for t in episode[1:])
    # the same seed and actions give the same stream as the env stepped by hand
    observation, info = env.reset(seed=0)
    pilot = autopilot(env)
    for transition in episode[1:]:
        action = pilot(info)
        np.testing.assert_array_equal(action, transition.action)
        observation, _, _, truncated, info = env.step(action)
        np.testing.assert_array_equal(observation["range"], transition.observation["range"])
        np.testing.assert_array_equal(info["pose"], transition.info["pose"])
    assert truncated


def test_max_steps_stops_the_episode_early():
    env = gym.make(slam_env.ENV_ID, scenario="gutmann")
    assert len(list(transitions(env, autopilot(env), seed=1, max_steps=3))) == 4


def test_statistics_count_the_episode_and_drive_is_their_autopilot_name():
    counted = statistics("gutmann", 2, autopilot, max_steps=40)
    env = gym.make(slam_env.ENV_ID, scenario="gutmann")
    episode = list(transitions(env, autopilot(env), seed=2, max_steps=40))
    assert counted.steps == 40 and counted.scenario == "gutmann" and counted.seed == 2
    assert counted.observations == sum(int(t.observation["valid"].sum()) for t in episode)
    assert counted.markers == sum(int(t.info["marker"] >= 0) for t in episode)
    assert counted.duration_s == episode[-1].info["time"]
    documented = drive("gutmann", seed=2, max_steps=40)
    assert (documented.steps, documented.observations) == (counted.steps, counted.observations)
