"""``slam-env bench active``: the active SLAM task's speed.

Env + estimator steps per second of ``slam_env/AiboActive-v0`` (``gymnasium.make``, head
control, EKF inside, the autopilot driving) on the ``belief_vector`` observation, per scenario;
each controller's milliseconds per step (the time it takes to choose an action, on the first
1,000 steps of a ``gutmann`` and a ``thesis_synthetic`` episode); and the wall time of
``slam-env active compare`` on ``gutmann`` with the default controllers on 8 seeds and 2
worker processes (not with ``--quick``). Timings are the best of several repeats, since the
machine may be shared. Targets: >= 4,000 steps/s on ``thesis_synthetic``; the comparison in
<= 300 s on 2 cores.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import gymnasium as gym
import numpy as np

import scenarios
from slam_env._about import ACTIVE_ENV_ID
from slam_env.active.compare import compare, run_episode
from slam_env.bench import Figure
from slam_env.experiments.executors import process_pool

CONTROLLERS = ("sweep", "fixed", "random", "greedy", "lookahead")

COMPARE_CONTROLLERS = ("sweep", "random", "greedy", "lookahead")


def _steps_per_second(name: str, steps: int, repeats: int) -> float:
    env = gym.make(ACTIVE_ENV_ID, scenario=name, control="head", observation="belief_vector")
    action = np.zeros(1, dtype=np.float32)
    best = float("inf")
    for seed in range(repeats):
        env.reset(seed=seed)
        started = time.perf_counter()
        for _ in range(steps):
            env.step(action)
        best = min(best, time.perf_counter() - started)
    env.close()
    return steps / best


def active_scenarios() -> list[str]:
    """The shipped scenarios the active task runs on: the legged ones (it commands the AIBO's
    head and gait)."""
    return [name for name in scenarios.names() if scenarios.load(name).robot.kind == "legged"]


def run(quick: bool = False) -> Iterator[Figure]:
    repeats = 2 if quick else 5
    steps = 500 if quick else 3000
    for name in active_scenarios():
        target = " (target >= 4000)" if name == "thesis_synthetic" else ""
        yield Figure(
            f"active {name} env + ekf steps/s (belief_vector, head control){target}",
            _steps_per_second(name, steps, repeats),
            "steps/s",
        )
    episode_steps = 200 if quick else 1000
    for name in active_scenarios():
        for spec in CONTROLLERS:
            best = min(
                run_episode(name, spec, seed, max_steps=episode_steps)[0].controller_ms_per_step
                for seed in range(repeats)
            )
            yield Figure(f"active {name} controller {spec} per step", best, "ms")
    if quick:
        return
    pool = process_pool(2)
    try:
        started = time.perf_counter()
        compare("gutmann", COMPARE_CONTROLLERS, range(8), executor=pool)
        wall = time.perf_counter() - started
    finally:
        pool.shutdown(wait=True)
    yield Figure(
        f"active compare gutmann {','.join(COMPARE_CONTROLLERS)}, 8 seeds, 2 workers "
        "(target <= 300)",
        wall,
        "s",
    )
