"""Recording a simulated episode: the env driven by the scenario's autopilot, every
``(observation, info)`` pair and action kept, as a :class:`~slam_env.dataset.Dataset` of kind
``"simulated"``."""

from __future__ import annotations

import importlib.metadata
import os
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

import scenarios
from slam_env import resources
from slam_env._about import ENV_ID
from slam_env.dataset.format import Dataset
from slam_env.dataset.schema import software_versions, step_bytes
from slam_env.episode import PolicyFactory, transitions
from slam_env.errors import DatasetError
from slam_env.field import FieldGeometry
from slam_env.landmark_camera import TRUTH_KEYS as CAMERA_TRUTH
from slam_env.odometry_errors import TRUTH_KEYS as ODOMETRY_TRUTH
from slam_env.pilot import autopilot
from slam_env.progress import progress_bar

ERROR_MODEL_TRUTH = CAMERA_TRUTH + ODOMETRY_TRUTH
"""The info keys of the simulator's error models' ground truth, declared ``"simulated"`` in
a recording's ``ground_truth`` where the model is on (docs/dataset.md)."""
RECORDING_COPIES = 4
"""Peak copies of a recording's arrays: the per-step arrays collected, their stacks, the
dataset's own copy and one in flight (measured with tracemalloc: 9.6-10.1 kB per gutmann step
of 2.4 kB arrays, 4.0 kB per thesis_synthetic step of 0.7 kB)."""
RECORDING_STEP_OVERHEAD = 1300
"""[bytes] per step beyond the arrays: the Python objects of the collected per-step arrays."""


def recording_bytes(steps: int, slots: int) -> int:
    """Estimated peak bytes of recording ``steps`` motion steps with K = ``slots``."""
    return (steps + 1) * (RECORDING_COPIES * step_bytes(slots) + RECORDING_STEP_OVERHEAD)


def record(
    scenario: str | os.PathLike[str] | scenarios.Scenario,
    seed: int,
    *,
    progress: bool | None = False,
    pilot: PolicyFactory = autopilot,
    provenance: Mapping[str, Any] | None = None,
) -> Dataset:
    """Run the env on ``scenario`` with ``seed`` under ``slam_env.autopilot`` for the
    scenario's ``max_episode_steps`` (or until the episode ends) and return the episode.

    Args:
        scenario: a scenario name, a path to a TOML file, or a ``scenarios.Scenario``.
        seed: integer >= 0, passed to ``env.reset(seed=seed)``; the same seed gives a
            bit-identical dataset.
        progress: show a tqdm progress bar on stderr (None: where stderr is a terminal).
        pilot: makes the policy that drives the robot (default the scenario's autopilot;
            ``slam_env.dataset.replay`` passes recorded commands).
        provenance: entries of the dataset's ``source`` beside the recorder's (what drove the
            robot, for a replay); None: ``{"pilot": "autopilot"}``.

    Returns:
        A dataset with ``len(ds) = steps + 1`` pairs (the reset pair first), full ground
        truth, the scenario's text and tuned estimator parameters.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise DatasetError(f"seed: expected an integer >= 0, got {seed!r}")
    chosen = scenarios.resolve(scenario, error=DatasetError)
    steps, slots = chosen.max_episode_steps, chosen.sensor.max_detections
    resources.require(
        recording_bytes(steps, slots),
        f"recording {steps:,} steps of scenario {chosen.name!r} with {slots} detection slots",
        advice="lower max_episode_steps or sensor.max_detections",
    )

    env = gymnasium.make(ENV_ID, scenario=chosen)
    try:
        episode = transitions(env, pilot(env), seed=int(seed), max_steps=chosen.max_episode_steps)
        first = next(episode)
        observations = {key: [np.asarray(value)] for key, value in first.observation.items()}
        infos = {key: [np.asarray(value)] for key, value in first.info.items()}
        info_types = {key: _info_type(value) for key, value in first.info.items()}
        actions = []
        with progress_bar(
            chosen.max_episode_steps, f"{chosen.name} seed {seed}", "step", progress, leave=False
        ) as bar:
            for transition in episode:
                actions.append(transition.action)
                for key, value in transition.observation.items():
                    observations[key].append(np.asarray(value))
                for key, value in transition.info.items():
                    infos[key].append(np.asarray(value))
                bar.update()
    finally:
        env.close()

    first_action = np.full((1, actions[0].shape[0] if actions else 3), np.nan)
    software = software_versions() | {
        name: importlib.metadata.version(name) for name in ("gymnasium", "pymunk")
    }
    geometry = FieldGeometry(chosen)
    return Dataset.from_episode(
        kind="simulated",
        name=f"{chosen.name} seed {seed}",
        observations={key: np.stack(values) for key, values in observations.items()},
        infos={key: np.stack(values) for key, values in infos.items()},
        actions=np.concatenate((first_action, np.asarray(actions).reshape(len(actions), -1))),
        landmark_ids=geometry.pole_ids,
        landmark_positions=geometry.pole_positions,
        dt=chosen.dt,
        ground_truth={
            "pose": "dense",
            "heading": True,
            "landmarks": True,
            "detection_pose": True,
            "true_signature": "simulated",
            "time": "simulated",
        }
        | {key: "simulated" for key in ERROR_MODEL_TRUTH if key in infos},
        scenario=chosen,
        seed=int(seed),
        estimator_defaults=chosen.estimators,
        source={"recorder": "slam_env.dataset.record", "env_id": ENV_ID}
        | dict(provenance or {"pilot": "autopilot"}),
        info_types=info_types,
        software=software,
    )


def _info_type(value: object) -> str:
    """How ``Dataset.steps()`` must hand this info value back to look like the env's."""
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, np.generic):
        return "numpy"
    if isinstance(value, np.ndarray):
        return "array"
    raise DatasetError(
        f"the env's info holds a {type(value).__name__}, which a dataset cannot store "
        "(expected numbers and numpy arrays)"
    )
