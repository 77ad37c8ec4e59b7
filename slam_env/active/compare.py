"""``slam-env active compare``: head controllers on the same scenario, estimator and seeds,
scored against ground truth by ``slam_env.evaluation`` (errors in the map frame, no
alignment) and paired with a baseline (the sweep) seed by seed.

Every controller runs whole episodes of ``slam_env/AiboActive-v0`` (or its first
``max_steps``) with the same camera: same frames, same frame rate, so equal camera time. An
episode is seeded by its seed alone, so results do not depend on the executor.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from estimators import SlamEstimate
from slam_env._about import ACTIVE_ENV_ID
from slam_env.active import controllers
from slam_env.active.env import AiboActiveEnv
from slam_env.errors import ExperimentError
from slam_env.evaluation import GroundTruth, HistoryRecorder, evaluate

BASELINE = "sweep"


@dataclasses.dataclass(frozen=True)
class Recording:
    """One episode's transitions, for export (``slam_env.active.minari_export``): observations
    (T + 1 of them, a list of the env's observations), actions (T), rewards (T), terminations
    and truncations (T) and the env's keyword arguments."""

    seed: int
    observations: list[Any]
    actions: list[Any]
    rewards: list[float]
    terminations: list[bool]
    truncations: list[bool]
    env_kwargs: dict[str, Any]


@dataclasses.dataclass(frozen=True)
class EpisodeResult:
    """What one controller did on one seed (errors in metres). ``position_sd_mean``: the mean
    over steps of the estimator's own position standard deviation, sqrt(tr P_xy);
    ``landmark_sd_final``: the mean over its final landmarks of sqrt(tr Sigma_i). They are the
    errors the estimator expects (needing no truth), far steadier from seed to seed than the
    errors themselves (``docs/active.md``)."""

    controller: str
    seed: int
    steps: int
    robot_error_mean: float
    landmark_error_final: float
    position_sd_mean: float
    landmark_sd_final: float
    detections_per_camera_second: float
    nees_mean: float
    episode_return: float
    controller_ms_per_step: float
    wall_s: float

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def run_episode(
    scenario: str | Path,
    spec: str,
    seed: int,
    *,
    estimator: str = "ekf",
    estimator_params: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
    max_steps: int | None = None,
    record: bool = False,
) -> tuple[EpisodeResult, Recording | None]:
    """One episode of controller ``spec`` (``controllers.make``) on ``seed`` of ``scenario`` (a
    shipped name or a TOML path, so that the env's arguments stay plain data): its errors
    (``slam_env.evaluation.evaluate`` on the estimator's history against the truth) and, with
    ``record``, its transitions."""
    started = time.perf_counter()
    controller = controllers.make(spec)
    overrides = dict(overrides or {})
    if max_steps is not None:
        overrides["max_episode_steps"] = max_steps
    env_kwargs = {
        "scenario": str(scenario),
        "overrides": overrides,
        "control": controller.control,
        "observation": controller.observation,
        "estimator": estimator,
        "estimator_params": dict(estimator_params or {}),
    }
    env = gym.make(ACTIVE_ENV_ID, **env_kwargs)
    try:
        active: AiboActiveEnv = env.unwrapped
        observation, info = env.reset(seed=seed)
        controller.reset(active, seed)
        recorder = HistoryRecorder()
        diagnose = getattr(active.estimator, "diagnostics", None)
        recorder.append(active.estimate, diagnostics=diagnose() if diagnose else None)
        poses = [info["pose"]]
        position_sds = [_position_sd(active.estimate)]
        detections = int(np.count_nonzero(active.world_observation["valid"]))
        recording = _start_recording(record, seed, observation, env_kwargs)
        total_reward = controller_seconds = 0.0
        steps = 0
        while True:
            clock = time.perf_counter()
            action = controller(observation, info)
            controller_seconds += time.perf_counter() - clock
            observation, reward, terminated, truncated, info = env.step(action)
            steps += 1
            total_reward += reward
            recorder.append(active.estimate, diagnostics=diagnose() if diagnose else None)
            poses.append(info["pose"])
            position_sds.append(_position_sd(active.estimate))
            detections += int(np.count_nonzero(active.world_observation["valid"]))
            if recording is not None:
                recording.observations.append(observation)
                recording.actions.append(np.asarray(action))
                recording.rewards.append(float(reward))
                recording.terminations.append(bool(terminated))
                recording.truncations.append(bool(truncated))
            if terminated or truncated:
                break
        geometry = active.world.geometry
        truth = GroundTruth(np.array(poses), geometry.pole_ids, geometry.pole_positions)
        summary = evaluate(recorder.finish(), truth).summary()
        duration = steps * active.scenario.dt
        landmark_covs = active.estimate.landmark_covs
        landmark_sd = (
            float(np.sqrt(np.trace(landmark_covs, axis1=1, axis2=2)).mean())
            if landmark_covs.shape[0]
            else math.nan
        )
    finally:
        env.close()
    result = EpisodeResult(
        controller=spec,
        seed=seed,
        steps=steps,
        robot_error_mean=float(summary["robot_error_mean"]),
        landmark_error_final=float(summary["landmark_error_mean"]),
        position_sd_mean=float(np.mean(position_sds)),
        landmark_sd_final=landmark_sd,
        detections_per_camera_second=detections / duration if duration else math.nan,
        nees_mean=float(summary["nees_mean"]),
        episode_return=total_reward,
        controller_ms_per_step=1e3 * controller_seconds / max(steps, 1),
        wall_s=time.perf_counter() - started,
    )
    return result, recording


def _position_sd(estimate: SlamEstimate) -> float:
    """sqrt(tr P_xy) [m], the estimate's own position standard deviation."""
    return math.sqrt(max(float(estimate.pose_cov[0, 0] + estimate.pose_cov[1, 1]), 0.0))


def _start_recording(
    record: bool, seed: int, observation: Any, env_kwargs: dict[str, Any]
) -> Recording | None:
    if not record:
        return None
    return Recording(seed, [observation], [], [], [], [], env_kwargs)


@dataclasses.dataclass(frozen=True)
class ControllerRow:
    """A controller's figures over the seeds, paired with the baseline's on each seed."""

    controller: str
    episodes: tuple[EpisodeResult, ...]
    robot_error_ratio: float
    landmark_error_ratio: float
    seeds_better: int

    def _values(self, name: str) -> np.ndarray:
        return np.array([getattr(episode, name) for episode in self.episodes], dtype=float)

    def mean(self, name: str) -> float:
        values = self._values(name)
        values = values[np.isfinite(values)]
        return float(values.mean()) if values.size else math.nan

    def std(self, name: str) -> float:
        values = self._values(name)
        values = values[np.isfinite(values)]
        return float(values.std()) if values.size else math.nan

    def as_dict(self) -> dict[str, Any]:
        return {
            "controller": self.controller,
            "robot_error_mean": self.mean("robot_error_mean"),
            "robot_error_std": self.std("robot_error_mean"),
            "landmark_error_mean": self.mean("landmark_error_final"),
            "landmark_error_std": self.std("landmark_error_final"),
            "position_sd_mean": self.mean("position_sd_mean"),
            "landmark_sd_final": self.mean("landmark_sd_final"),
            "detections_per_camera_second": self.mean("detections_per_camera_second"),
            "nees_mean": self.mean("nees_mean"),
            "robot_error_ratio": self.robot_error_ratio,
            "landmark_error_ratio": self.landmark_error_ratio,
            "seeds_better": self.seeds_better,
            "controller_ms_per_step": self.mean("controller_ms_per_step"),
            "episodes": [episode.as_dict() for episode in self.episodes],
        }


@dataclasses.dataclass(frozen=True)
class ActiveComparison:
    """The table of ``slam-env active compare``."""

    scenario: str
    estimator: str
    seeds: tuple[int, ...]
    baseline: str
    rows: tuple[ControllerRow, ...]
    recordings: dict[str, list[Recording]]

    def as_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "estimator": self.estimator,
            "seeds": list(self.seeds),
            "baseline": self.baseline,
            "results": [row.as_dict() for row in self.rows],
        }

    def table(self) -> str:
        steps = sorted({episode.steps for row in self.rows for episode in row.episodes})
        lines = [
            f"active compare: {self.scenario}, {self.estimator}, {len(self.seeds)} seeds "
            f"({_seed_range(self.seeds)}), {'/'.join(map(str, steps))} steps per episode; "
            f"errors in the map frame, mean +- std over seeds; ratio: mean over seeds of "
            f"error / {self.baseline}'s; own sd: the estimator's own position sd (mean) / "
            f"landmark sd (final)",
            f"{'controller':<28} {'robot [mm]':>15} {'landmark [mm]':>15} {'det/cam-s':>9} "
            f"{'NEES':>6} {'own sd [mm]':>11} {'robot ratio':>11} {'better':>7} {'lm ratio':>8} "
            f"{'ctrl ms':>8}",
        ]
        for row in self.rows:
            robot = (
                f"{1e3 * row.mean('robot_error_mean'):.2f} +- "
                f"{1e3 * row.std('robot_error_mean'):.2f}"
            )
            landmark = (
                f"{1e3 * row.mean('landmark_error_final'):.2f} +- "
                f"{1e3 * row.std('landmark_error_final'):.2f}"
            )
            own_sd = (
                f"{1e3 * row.mean('position_sd_mean'):.2f}/"
                f"{1e3 * row.mean('landmark_sd_final'):.2f}"
            )
            lines.append(
                f"{row.controller:<28} {robot:>15} {landmark:>15} "
                f"{row.mean('detections_per_camera_second'):>9.2f} {row.mean('nees_mean'):>6.2f} "
                f"{own_sd:>11} "
                f"{row.robot_error_ratio:>11.3f} {row.seeds_better:>3}/{len(row.episodes):<3} "
                f"{row.landmark_error_ratio:>8.3f} {row.mean('controller_ms_per_step'):>8.3f}"
            )
        return "\n".join(lines)


def _seed_range(seeds: Sequence[int]) -> str:
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(map(str, seeds))


def compare(
    scenario: str | Path,
    specs: Sequence[str],
    seeds: Iterable[int],
    *,
    estimator: str = "ekf",
    estimator_params: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
    max_steps: int | None = None,
    record: bool = False,
    executor: concurrent.futures.Executor | None = None,
) -> ActiveComparison:
    """Run every controller of ``specs`` on every seed (tasks submitted to ``executor``, this
    process if None) and pair each with the baseline (``sweep`` if among them, else the
    first) seed by seed."""
    specs = list(specs)
    seeds = tuple(seeds)
    if not specs or not seeds:
        raise ExperimentError("active compare: expected at least one controller and one seed")
    if len(set(specs)) != len(specs):
        raise ExperimentError(f"active compare: controllers named twice in {specs}")
    for spec in specs:
        controllers.make(spec)  # a bad spec fails here, before any episode runs
    tasks = [(spec, seed) for spec in specs for seed in seeds]
    options = {
        "estimator": estimator,
        "estimator_params": estimator_params,
        "overrides": overrides,
        "max_steps": max_steps,
        "record": record,
    }
    if executor is None:
        outcomes = [run_episode(scenario, spec, seed, **options) for spec, seed in tasks]
    else:
        futures = [
            executor.submit(run_episode, scenario, spec, seed, **options) for spec, seed in tasks
        ]
        outcomes = [future.result() for future in futures]
    by_spec: dict[str, list[EpisodeResult]] = {spec: [] for spec in specs}
    recordings: dict[str, list[Recording]] = {spec: [] for spec in specs}
    for (spec, _seed), (result, recording) in zip(tasks, outcomes, strict=True):
        by_spec[spec].append(result)
        if recording is not None:
            recordings[spec].append(recording)
    baseline = BASELINE if BASELINE in specs else specs[0]
    rows = tuple(_row(spec, by_spec[spec], by_spec[baseline]) for spec in specs)
    return ActiveComparison(str(scenario), estimator, seeds, baseline, rows, recordings)


def _row(spec: str, episodes: list[EpisodeResult], baseline: list[EpisodeResult]) -> ControllerRow:
    robot = np.array([e.robot_error_mean for e in episodes])
    robot_base = np.array([e.robot_error_mean for e in baseline])
    landmark = np.array([e.landmark_error_final for e in episodes])
    landmark_base = np.array([e.landmark_error_final for e in baseline])
    return ControllerRow(
        spec,
        tuple(episodes),
        _mean_ratio(robot, robot_base),
        _mean_ratio(landmark, landmark_base),
        int(np.sum(robot < robot_base)),
    )


def _mean_ratio(values: np.ndarray, baseline: np.ndarray) -> float:
    """The mean over seeds of values / baseline, over the seeds where both are finite."""
    usable = np.isfinite(values) & np.isfinite(baseline) & (baseline > 0)
    return float(np.mean(values[usable] / baseline[usable])) if usable.any() else math.nan
