"""Whole autopilot episodes of the shipped scenarios, recorded once per test session and shared
by the simulator's test modules (a full ``gutmann`` episode takes seconds)."""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numpy as np

import scenarios
import slam_env


@functools.cache
def episode(
    name: str,
    seed: int = 0,
    max_steps: int | None = None,
    overrides: tuple[tuple[str, Any], ...] = (),
) -> dict[str, np.ndarray]:
    """The stacked observations, infos and actions of one episode of scenario ``name`` (with
    the dotted ``overrides``, as (key, value) pairs so that the episode can be cached)
    through ``gymnasium.make`` with the autopilot: keys ``obs/<key>``, ``info/<key>`` (leading
    axis: steps + 1, the reset first) and ``action`` (steps, 3)."""
    scenario = scenarios.load(name)
    if overrides:
        scenario = scenario.with_overrides(dict(overrides))
    return scenario_episode(scenario, seed, max_steps)


@functools.cache
def scenario_episode(
    scenario: scenarios.Scenario, seed: int = 0, max_steps: int | None = None
) -> dict[str, np.ndarray]:
    """:func:`episode` of a ``scenarios.Scenario`` (hashable, so that it is cached too)."""
    env = gym.make(slam_env.ENV_ID, scenario=scenario)
    pilot = slam_env.autopilot(env)
    observation, info = env.reset(seed=seed)
    pairs = [(observation, info)]
    actions = []
    truncated = False
    while not truncated and (max_steps is None or len(actions) < max_steps):
        action = pilot(info)
        observation, _, terminated, truncated, info = env.step(action)
        assert not terminated
        pairs.append((observation, info))
        actions.append(action)
    env.close()
    stacked = {f"obs/{key}": np.stack([obs[key] for obs, _ in pairs]) for key in pairs[0][0]}
    for key in pairs[0][1]:
        stacked[f"info/{key}"] = np.stack([np.asarray(info[key]) for _, info in pairs])
    stacked["action"] = np.array(actions)
    stacked["truncated"] = np.array(truncated)
    return stacked
