"""Data sources of experiments: where a run's ``(observation, info)`` pairs and ground truth come
from. Simulated data is recorded once per seed and replayed through every estimator (simulate
once, run many); a dataset file is the same data for every seed (only the estimators' own
randomness changes, as in the thesis' runs on the Gutmann log).

Sources are small, frozen and picklable, so that they travel to worker processes and Dask
workers; each worker keeps the last few datasets it built, so that the estimators of one seed
share one recording.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import scenarios
from slam_env.dataset import Dataset, load, record
from slam_env.dataset.archive import READ_COPIES
from slam_env.dataset.recording import recording_bytes
from slam_env.dataset.replay import replay, with_log_truth
from slam_env.errors import ExperimentError


@dataclasses.dataclass(frozen=True)
class DataSize:
    """The sizes of a source's data that its runs' memory depends on.

    Attributes:
        steps: motion steps of a dataset; slots: K, detection slots per step; landmarks: the
            data's landmarks.
        peak_bytes: estimated peak bytes of making one dataset in a worker (recording or
            reading it).
    """

    steps: int
    slots: int
    landmarks: int
    peak_bytes: int

    @classmethod
    def of(cls, data: Dataset, copies: int) -> DataSize:
        """The sizes of a dataset in memory, made with ``copies`` copies of its arrays."""
        arrays = sum(array.nbytes for array in data.arrays().values())
        return cls(len(data) - 1, data.max_detections, len(data.landmark_ids), copies * arrays)


class _Simulations:
    """What the simulated sources share: a ``scenario`` (which their dataclass fields define)
    whose models generate a new recording per seed, made once in a process
    (:func:`_cached_dataset` calls ``_build``), and pickling of the fields alone (the cached
    scenario and recordings stay behind)."""

    scenario: scenarios.Scenario

    @property
    def varies_with_seed(self) -> bool:
        return True

    def estimator_defaults(self) -> Mapping[str, Mapping[str, Any]]:
        """The scenario's ``[estimators.<name>]`` parameter values."""
        return self.scenario.estimators

    @property
    def kind(self) -> str:
        return "simulated"

    def generating_scenario(self) -> scenarios.Scenario:
        """The scenario whose models generate the data (its noise is the ``matched``
        profile's)."""
        return self.scenario

    def dataset(self, seed: int) -> Dataset:
        return _cached_dataset(self, seed)

    def __getstate__(self) -> dict[str, Any]:
        return {field.name: getattr(self, field.name) for field in dataclasses.fields(self)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)


@dataclasses.dataclass(frozen=True)
class ScenarioSource(_Simulations):
    """Simulated data: ``slam_env.dataset.record(scenario, seed)`` per seed.

    Attributes:
        text: the scenario's full TOML text (workers rebuild the scenario from it, so a
            scenario file need not exist on a remote worker).
        origin: where the text came from (a shipped name or a path), for messages.
        max_steps: keep only the first ``max_steps`` motion steps (smoke tests), or None.
    """

    text: str
    origin: str
    max_steps: int | None = None

    @classmethod
    def load(cls, name_or_path: str, *, max_steps: int | None = None) -> ScenarioSource:
        return cls(scenarios.load(name_or_path).text, str(name_or_path), max_steps)

    @functools.cached_property
    def scenario(self) -> scenarios.Scenario:
        scenario = scenarios.loads(self.text, source=self.origin)
        if self.max_steps is not None and self.max_steps < scenario.max_episode_steps:
            scenario = dataclasses.replace(scenario, max_episode_steps=self.max_steps)
        return scenario

    @property
    def label(self) -> str:
        return self.scenario.name

    def size(self) -> DataSize:
        """The sizes of a recording, from the scenario alone."""
        scenario = self.scenario
        steps, slots = scenario.max_episode_steps, scenario.sensor.max_detections
        return DataSize(steps, slots, len(scenario.pole_ids), recording_bytes(steps, slots))

    def _build(self, seed: int) -> Dataset:
        return record(self.scenario, seed)


@dataclasses.dataclass(frozen=True)
class DatasetSource:
    """A dataset file (``slam_env.dataset.load``): the same data for every seed.

    On a Dask cluster the path must be readable by the workers (a shared filesystem).
    """

    path: str

    @property
    def label(self) -> str:
        return Path(self.path).name

    @property
    def varies_with_seed(self) -> bool:
        return False

    def estimator_defaults(self) -> Mapping[str, Mapping[str, Any]]:
        return self.dataset(0).estimator_defaults

    @property
    def kind(self) -> str:
        """The dataset's kind: ``simulated``, or the importer of a real log."""
        return self.dataset(0).kind

    def generating_scenario(self) -> scenarios.Scenario | None:
        """The scenario that generated a simulated dataset; None for a real log."""
        return _generating_scenario(self.dataset(0))

    def dataset(self, seed: int) -> Dataset:
        return _cached_dataset(self, None)

    def size(self) -> DataSize:
        return DataSize.of(self.dataset(0), READ_COPIES)

    def _build(self, seed: int | None) -> Dataset:
        return load(self.path)


@dataclasses.dataclass(frozen=True, eq=False)
class InMemorySource:
    """A ``Dataset`` object already in memory (from Python): the same data for every seed. It is
    pickled to every task, so prefer :class:`DatasetSource` for large data on many workers."""

    data: Dataset

    @property
    def label(self) -> str:
        return str(getattr(self.data, "name", "dataset"))

    @property
    def varies_with_seed(self) -> bool:
        return False

    def estimator_defaults(self) -> Mapping[str, Mapping[str, Any]]:
        return getattr(self.data, "estimator_defaults", {})

    @property
    def kind(self) -> str | None:
        return getattr(self.data, "kind", None)

    def generating_scenario(self) -> scenarios.Scenario | None:
        """The scenario that generated a simulated dataset; None for a real log."""
        return _generating_scenario(self.data)

    def dataset(self, seed: int) -> Dataset:
        return self.data

    def size(self) -> DataSize | None:
        """The data's sizes (it travels pickled: two copies in a worker); None for a
        ``Dataset``-like object without the sizes."""
        if not isinstance(self.data, Dataset):
            return None
        return DataSize.of(self.data, 2)


def _generating_scenario(dataset: Dataset) -> scenarios.Scenario | None:
    if getattr(dataset, "kind", None) != "simulated":
        return None
    return dataset.scenario


@dataclasses.dataclass(frozen=True)
class ReplaySource(_Simulations):
    """Simulations of a real log: ``slam_env.dataset.replay.replay(scenario, log, seed)`` per
    seed (the scenario in the log's arena with its landmarks, driven by its commands), their
    true poses left out where the log has none (``with_log_truth``: both scored on the same
    steps).

    Attributes:
        text: the scenario's full TOML text; origin: where it came from, for messages.
        log: the log's dataset file (on a Dask cluster, readable by the workers).
        max_steps: simulate only the first ``max_steps`` motion steps, or None.
    """

    text: str
    origin: str
    log: str
    max_steps: int | None = None

    @functools.cached_property
    def scenario(self) -> scenarios.Scenario:
        return scenarios.loads(self.text, source=self.origin)

    @property
    def label(self) -> str:
        return f"{self.scenario.name} replay of {Path(self.log).name}"

    def _build(self, seed: int) -> Dataset:
        log = _cached_dataset(DatasetSource(self.log), None)
        steps = {"max_episode_steps": self.max_steps} if self.max_steps else None
        return with_log_truth(replay(self.scenario, log, seed, overrides=steps), log)


Source = ScenarioSource | DatasetSource | InMemorySource | ReplaySource
"""Any object with ``label`` (str), ``varies_with_seed`` (bool), ``estimator_defaults()``
(estimator name -> parameter values) and ``dataset(seed)`` (a ``Dataset``-like object:
``steps()``, ``len``, ``infos["pose"]``, ``landmark_ids``, ``landmark_positions``) is a source;
these four are the shipped ones. Optionally ``kind`` (``simulated`` or an importer's name)
and ``generating_scenario()`` (the scenario that generated simulated data, else None), which
the ``matched`` noise profile needs (``slam_env.experiments.parameters``); an optional
``size()`` (a :class:`DataSize`, or None) lets runs estimate their memory before they start."""


def as_source(value: Source | Dataset | str | Path, *, max_steps: int | None = None) -> Source:
    """A source from a source (anything with its surface), a ``Dataset``, a dataset file
    (``.npz``) or a scenario name or path."""
    if all(hasattr(value, name) for name in ("dataset", "estimator_defaults", "label")):
        return value
    if hasattr(value, "steps") and hasattr(value, "infos"):
        return InMemorySource(value)
    if isinstance(value, str | Path):
        path = Path(value)
        if path.suffix == ".npz":
            if not path.is_file():
                raise ExperimentError(f"dataset {str(path)!r}: no such file")
            return DatasetSource(str(path))
        return ScenarioSource.load(str(value), max_steps=max_steps)
    raise ExperimentError(
        f"data source: expected a scenario name or path, a dataset file or a Dataset, got {value!r}"
    )


@functools.lru_cache(maxsize=3)
def _cached_dataset(
    source: ScenarioSource | DatasetSource | ReplaySource, seed: int | None
) -> Dataset:
    return source._build(seed)
