"""Episodes of the active task as Minari datasets (offline RL), through Minari's own
``create_dataset_from_buffers``; the only importer of minari (the ``minari`` extra:
``pip install 'slam-env[minari]'``). Datasets land where Minari keeps them
(``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``)."""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from slam_env._about import ACTIVE_ENV_ID
from slam_env.active.compare import Recording
from slam_env.errors import ExperimentError


def require_minari() -> None:
    """Raise a clear error, before any work, where Minari is not installed."""
    _minari()


def _minari() -> Any:
    try:
        # deferred: an optional extra that brings jax along, seconds to import
        import minari
    except ImportError:
        raise ExperimentError(
            "Minari export needs Minari: pip install 'slam-env[minari]'"
        ) from None
    return minari


def dataset_id(namespace: str, scenario: str, controller: str) -> str:
    """``NAMESPACE/SCENARIO-CONTROLLER-v0``, every run of characters other than letters and
    digits in the scenario and the controller spec made one ``_``."""
    parts = [re.sub(r"[^A-Za-z0-9]+", "_", text).strip("_") for text in (scenario, controller)]
    return f"{namespace.strip('/')}/{parts[0]}-{parts[1]}-v0"


def export(recordings: Sequence[Recording], dataset_id: str, *, algorithm_name: str) -> Any:
    """A Minari dataset ``dataset_id`` of ``recordings`` (episodes of one env configuration);
    returns the ``minari.MinariDataset``."""
    minari = _minari()
    if not recordings:
        raise ExperimentError(f"Minari export {dataset_id}: no episodes to export")
    from minari.data_collector import EpisodeBuffer  # deferred with minari itself

    kwargs = recordings[0].env_kwargs
    env = gym.make(ACTIVE_ENV_ID, **kwargs)
    try:
        buffers = [
            EpisodeBuffer(
                id=index,
                seed=recording.seed,
                observations=_stack(recording.observations),
                actions=_stack(recording.actions),
                rewards=list(recording.rewards),
                terminations=list(recording.terminations),
                truncations=list(recording.truncations),
                infos={},
            )
            for index, recording in enumerate(recordings)
        ]
        with warnings.catch_warnings():
            # Minari advises an author, e-mail and code link for published datasets; these are
            # a user's local ones, described by their env spec and controller
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author|author_email)`")
            return minari.create_dataset_from_buffers(
                dataset_id=dataset_id,
                buffer=buffers,
                env=env.spec,
                eval_env=env.spec,
                algorithm_name=algorithm_name,
                author="slam-env active compare",
                description=f"slam_env/AiboActive-v0 episodes driven by {algorithm_name}",
                action_space=env.action_space,
                observation_space=env.observation_space,
            )
    finally:
        env.close()


def _stack(values: list[Any]) -> Any:
    """A list of Dict observations as a dict of stacked arrays (Minari's layout), anything
    else as one stacked array."""
    if values and isinstance(values[0], dict):
        return {key: _stack([value[key] for value in values]) for key in values[0]}
    return np.stack([np.asarray(value) for value in values])
