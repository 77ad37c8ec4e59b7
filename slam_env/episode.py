"""The one episode loop: an env driven by a policy (a callable ``info -> action``, such as the
scenario's autopilot) from ``reset`` until the episode ends or a step limit. Dataset recording
(``slam_env.dataset.record``), ``slam-env scenarios --stats`` and ``slam-env bench sim`` all run
their episodes through :func:`transitions`; :func:`statistics` counts what one produced.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from scenarios import Scenario
from slam_env._about import ENV_ID

Policy = Callable[[Mapping[str, Any]], np.ndarray]
"""What drives the robot: the step's info (the true pose, ``time``, ``marker``, ...) in, a
gait action (3,) out. ``slam_env.autopilot(env)`` returns the scenario's scripted one."""

PolicyFactory = Callable[[gym.Env], Policy]
"""Makes the policy for an env (``slam_env.autopilot`` is one)."""


@dataclasses.dataclass(frozen=True, slots=True)
class Transition:
    """One pair of an episode: the action that led to it (None for the reset pair) and the
    env's observation and info after it."""

    action: np.ndarray | None
    observation: dict[str, Any]
    info: dict[str, Any]


def transitions(
    env: gym.Env, policy: Policy, *, seed: int | None, max_steps: int | None = None
) -> Iterator[Transition]:
    """Reset ``env`` with ``seed``, then step it with ``policy``'s actions until the episode
    terminates or truncates (the ``TimeLimit`` of ``gymnasium.make``) or ``max_steps`` steps
    were taken; yield the reset pair first, then every step's."""
    observation, info = env.reset(seed=seed)
    yield Transition(None, observation, info)
    steps = 0
    while max_steps is None or steps < max_steps:
        action = np.asarray(policy(info), dtype=np.float64)
        observation, _, terminated, truncated, info = env.step(action)
        steps += 1
        yield Transition(action, observation, info)
        if terminated or truncated:
            return


@dataclasses.dataclass(frozen=True)
class EpisodeStatistics:
    """What one episode produced."""

    scenario: str
    seed: int
    steps: int
    duration_s: float
    observations: int
    markers: int
    wall_time_s: float

    def __str__(self) -> str:
        return (
            f"{self.scenario} (seed {self.seed}): {self.steps} motion steps, "
            f"{self.duration_s / 60:.1f} min, {self.observations} observations, "
            f"{self.markers} marked points reached, simulated in {self.wall_time_s:.2f} s"
        )


def statistics(
    scenario: str | Scenario,
    seed: int,
    policy_factory: PolicyFactory,
    *,
    overrides: Mapping[str, Any] | None = None,
    max_steps: int | None = None,
) -> EpisodeStatistics:
    """Run one episode of ``scenario`` through ``gymnasium.make`` with the policy that
    ``policy_factory`` makes for it, until the time limit (or ``max_steps``), and count what it
    produced."""
    env = gym.make(ENV_ID, scenario=scenario, overrides=overrides)
    try:
        started = time.perf_counter()
        observations = markers = steps = 0
        last = None
        for last in transitions(env, policy_factory(env), seed=seed, max_steps=max_steps):
            observations += int(last.observation["valid"].sum())
            markers += int(last.info["marker"] >= 0)
            steps += last.action is not None
        wall_time = time.perf_counter() - started
        name = env.unwrapped.scenario.name
    finally:
        env.close()
    return EpisodeStatistics(
        scenario=name,
        seed=seed,
        steps=steps,
        duration_s=float(last.info["time"]),
        observations=observations,
        markers=markers,
        wall_time_s=wall_time,
    )
