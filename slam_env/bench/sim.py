"""``slam-env bench sim``: simulator speed and the scenarios' statistics.

For each scenario: env steps per second through ``gymnasium.make`` with the autopilot in the
loop (the way datasets are recorded) and of the bare ``AiboFieldEnv`` stepping a constant
action; the same on a field of 1,000 landmarks (``scenarios.worlds.landmark_field``: the
``thesis_synthetic`` loop on a 30 m square among 1,000 solid landmarks); the wall time of a
whole ``gutmann`` episode; and each scenario's statistics (duration, motion steps,
observations) for seed 0. Timings are the best of several repeats, since the machine may be
shared. Targets on one core: >= 20,000 steps/s for ``thesis_synthetic`` and ``mrclam``,
>= 2,000 steps/s with 1,000 landmarks, the whole ``gutmann`` episode in <= 10 s.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import gymnasium as gym
import numpy as np

import scenarios
from scenarios import Scenario
from scenarios.worlds import landmark_field
from slam_env._about import ENV_ID
from slam_env.bench import Figure
from slam_env.env import AiboFieldEnv
from slam_env.episode import statistics, transitions
from slam_env.pilot import UNICYCLE_ACTION, autopilot

#: Landmarks of the large field's figure.
MANY_LANDMARKS = 1000
#: The scenarios with a speed target of 20,000 steps/s on one core.
FAST_SCENARIOS = ("thesis_synthetic", "mrclam")


def _steps_per_second_autopilot(scenario: str | Scenario, steps: int, repeats: int) -> float:
    env = gym.make(ENV_ID, scenario=scenario)
    best = float("inf")
    for _ in range(repeats):
        episode = transitions(env, autopilot(env), seed=0, max_steps=steps)
        next(episode)  # the reset is not timed
        started = time.perf_counter()
        taken = sum(1 for _transition in episode)
        best = min(best, (time.perf_counter() - started) / taken)
    env.close()
    return 1.0 / best


def _steps_per_second_bare(scenario: str | Scenario, steps: int, repeats: int) -> float:
    env = AiboFieldEnv(scenario)
    gait = env.scenario.gait
    action = np.array((0.5 * gait.max_forward, 0.0, 0.2 * gait.max_turn))
    if env.scenario.robot.kind == "differential":
        action = action[UNICYCLE_ACTION]
    best = float("inf")
    for _ in range(repeats):
        env.reset(seed=0)
        started = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        best = min(best, time.perf_counter() - started)
    return steps / best


def _speed_figures(
    label: str, scenario: str | Scenario, steps: int, repeats: int, target: str
) -> Iterator[Figure]:
    """Steps per second of ``scenario`` with the autopilot (against ``target``) and bare."""
    yield Figure(
        f"sim {label} steps/s (gymnasium.make + autopilot){target}",
        _steps_per_second_autopilot(scenario, steps, repeats),
        "steps/s",
    )
    yield Figure(
        f"sim {label} steps/s (bare AiboFieldEnv, constant action)",
        _steps_per_second_bare(scenario, min(steps, 1000), repeats),
        "steps/s",
    )


def run(quick: bool = False) -> Iterator[Figure]:
    repeats = 2 if quick else 5
    for name in scenarios.names():
        steps = 1000 if quick else scenarios.load(name).max_episode_steps
        target = " (target >= 20000)" if name in FAST_SCENARIOS else ""
        yield from _speed_figures(name, name, min(steps, 4000), repeats, target)
    many = landmark_field(scenarios.load("thesis_synthetic"), MANY_LANDMARKS)
    yield from _speed_figures(
        f"{MANY_LANDMARKS:,} landmarks",
        many,
        1000 if quick else 4000,
        repeats,
        " (target >= 2000)",
    )
    for name in scenarios.names():
        limit = 1000 if quick else None
        runs = [statistics(name, 0, autopilot, max_steps=limit) for _ in range(1 if quick else 2)]
        fastest = min(runs, key=lambda run: run.wall_time_s)
        label = f"sim {name}" + (" (first 1000 steps)" if quick else "")
        target = " (target <= 10)" if name == "gutmann" and not quick else ""
        yield Figure(f"{label} whole-episode wall time{target}", fastest.wall_time_s, "s")
        yield Figure(f"{label} duration", fastest.duration_s / 60.0, "min")
        yield Figure(f"{label} motion steps", fastest.steps, "steps")
        yield Figure(f"{label} observations", fastest.observations, "observations")
        yield Figure(f"{label} marked points reached", fastest.markers, "markers")
