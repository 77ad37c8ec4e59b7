"""The slam-env dataset in memory, :class:`Dataset`, and :func:`load`, which reads one.

A dataset is one episode: per step an ``(observation, info)`` pair in the env's contract
(docs/simulator.md), the action that led to it, the true landmarks, and a JSON metadata document
(format name and version, kind, scenario text, seed, step length, which fields are ground
truth, counts, provenance). The rules it keeps are :mod:`slam_env.dataset.schema`'s, checked
on every construction and every read; its bytes on disk are :mod:`slam_env.dataset.archive`'s
(an ``.npz`` that opens with numpy alone). docs/dataset.md documents every field.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

import scenarios
from slam_env.dataset.archive import read_archive, write_archive
from slam_env.dataset.schema import (
    FORMAT_NAME,
    FORMAT_VERSION,
    IMPORTED_INFO_TYPES,
    normalised_json,
    software_versions,
    validate,
)


class Dataset:
    """One recorded episode, simulated or imported, replayable as the env's stream.

    ``len(ds)`` is the number of ``(observation, info)`` pairs (``T`` = motion steps + 1, the
    reset pair first). Arrays (read-only; copy them to modify):

    - ``ds.observations[key]``: (T, ...) the observation fields, dtypes exactly as the env's
      (``odometry`` (T, 3), ``range``/``bearing``/``signature``/``valid`` (T, K),
      ``head_pan`` (T, 1)).
    - ``ds.infos[key]``: (T, ...) the info fields (``pose`` (T, 3) [m, m, rad] field frame, NaN
      where unknown; ``time`` (T,) [s]; ``marker`` (T,) marked point index or -1;
      ``true_signature`` (T, K); ``detection_pose`` (T, K, 3) and ``detection_pan`` (T, K),
      NaN where unknown and, as in the env, 0 in empty slots).
    - ``ds.actions``: (T, 3) the action that led to each pair; row 0 (the reset) is NaN, and so
      is every row of a log that recorded no commands.
    - ``ds.landmark_ids`` (n,) int64, ``ds.landmark_positions`` (n, 2) [m] field frame, NaN
      where unknown.
    - ``ds.extras[name]``: importer-specific arrays (documented in docs/dataset.md).

    Build one with :meth:`from_episode` (the recorder and importers do), read one with
    :func:`load`, write one with :meth:`save`. Every construction validates shapes, dtypes,
    the empty-slot convention and the metadata, raising
    :class:`~slam_env.errors.DatasetFormatError` naming the origin and the offending field.
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        metadata: Mapping[str, Any],
        *,
        origin: str = "<dataset>",
        scenario: scenarios.Scenario | None = None,
    ) -> None:
        self._origin = origin
        self._metadata = normalised_json(dict(metadata), f"{origin}: metadata")
        self._arrays: dict[str, np.ndarray] = {}
        for name, value in arrays.items():
            array = np.array(value, copy=True)
            array.flags.writeable = False
            self._arrays[name] = array
        validate(self._arrays, self._metadata, origin)
        self._scenario = scenario
        md = self._metadata
        self._observations = MappingProxyType(
            {key: self._arrays[f"observations/{key}"] for key in md["observation_keys"]}
        )
        self._infos = MappingProxyType(
            {key: self._arrays[f"infos/{key}"] for key in md["info_keys"]}
        )
        self._extras = MappingProxyType(
            {
                name.removeprefix("extras/"): array
                for name, array in sorted(self._arrays.items())
                if name.startswith("extras/")
            }
        )

    @classmethod
    def from_episode(
        cls,
        *,
        kind: str,
        observations: Mapping[str, np.ndarray],
        infos: Mapping[str, np.ndarray],
        actions: np.ndarray,
        landmark_ids: np.ndarray,
        landmark_positions: np.ndarray,
        dt: float,
        ground_truth: Mapping[str, Any],
        name: str,
        scenario: scenarios.Scenario | None = None,
        seed: int | None = None,
        estimator_defaults: Mapping[str, Mapping[str, Any]] | None = None,
        source: Mapping[str, Any] | None = None,
        extras: Mapping[str, np.ndarray] | None = None,
        info_types: Mapping[str, str] | None = None,
        software: Mapping[str, str] | None = None,
        dropped_detections: int | None = None,
    ) -> Dataset:
        """Assemble a dataset from stacked per-step arrays (leading axis T).

        Args:
            kind: "simulated", "mrclam" or "gutmann".
            observations, infos: dicts of (T, ...) arrays in the env's contract; key order is
                kept (it is the order ``steps()`` hands them out in).
            actions: (T, A) float64, row 0 NaN.
            landmark_ids: (n,) int64; landmark_positions: (n, 2) float64, NaN where unknown.
            dt: nominal seconds per motion step.
            ground_truth: which fields are ground truth (docs/dataset.md), at least
                ``{"pose": "dense" | "sparse" | "none", "landmarks": bool}``.
            name: a human label ("gutmann seed 3", "MRCLAM6 robot 2").
            scenario: the ``scenarios.Scenario`` the data belongs to, or None.
            seed: the seed of a simulated episode.
            estimator_defaults: per estimator name, parameters suited to this data.
            source: provenance (importer, input files, counts), JSON-serialisable.
            extras: further (any shape) numeric arrays, stored as ``extras/<name>``.
            info_types: per info key, how ``steps()`` hands it out (INFO_TYPES); default:
                ``time`` a float, ``marker`` an int, the rest arrays (as the env does).
            software: versions of the software that made the data (default: this one's).
            dropped_detections: detections that found no free slot of the K (default: the
                sum of ``infos["dropped_detections"]`` where the episode has it, else not
                counted).
        """
        arrays: dict[str, np.ndarray] = {}
        for key, value in observations.items():
            arrays[f"observations/{key}"] = np.asarray(value)
        for key, value in infos.items():
            arrays[f"infos/{key}"] = np.asarray(value)
        arrays["actions"] = np.asarray(actions)
        arrays["landmarks/ids"] = np.asarray(landmark_ids)
        arrays["landmarks/positions"] = np.asarray(landmark_positions)
        for key, value in (extras or {}).items():
            arrays[f"extras/{key}"] = np.asarray(value)
        valid = arrays.get("observations/valid")
        if dropped_detections is None and "dropped_detections" in infos:
            dropped_detections = int(np.sum(infos["dropped_detections"]))
        dropped = {} if dropped_detections is None else {"dropped_detections": dropped_detections}
        metadata = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "kind": kind,
            "name": name,
            "software": dict(software) if software is not None else software_versions(),
            "scenario": None
            if scenario is None
            else {"name": scenario.name, "source": scenario.source, "text": scenario.text},
            "seed": None if seed is None else int(seed),
            "dt": float(dt),
            "counts": {
                "steps": int(valid.shape[0]) if valid is not None and valid.ndim else 0,
                "max_detections": int(valid.shape[1])
                if valid is not None and valid.ndim == 2
                else 0,
                "detections": int(np.count_nonzero(valid)) if valid is not None else 0,
                "landmarks": int(arrays["landmarks/ids"].shape[0]),
                **dropped,
            },
            "ground_truth": dict(ground_truth),
            "observation_keys": list(observations),
            "info_keys": list(infos),
            "info_types": dict(info_types)
            if info_types is not None
            else {key: IMPORTED_INFO_TYPES.get(key, "array") for key in infos},
            "estimator_defaults": {k: dict(v) for k, v in (estimator_defaults or {}).items()},
            "source": dict(source or {}),
            "arrays": {
                name: {"dtype": array.dtype.str, "shape": list(array.shape)}
                for name, array in sorted(arrays.items())
            },
        }
        return cls(arrays, metadata, origin=f"<{name}>", scenario=scenario)

    # ---------------------------------------------------------------- the episode stream
    def __len__(self) -> int:
        return int(self._metadata["counts"]["steps"])

    def __getitem__(self, index: int) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The ``(observation, info)`` pair of step ``index`` (0 = the reset pair)."""
        steps = len(self)
        if not isinstance(index, int | np.integer) or not -steps <= index < steps:
            raise IndexError(f"{self._origin}: step index {index!r} outside 0..{steps - 1}")
        index = int(index) % steps
        return self._observation(index), self._info(index)

    def steps(self) -> Iterator[tuple[dict[str, np.ndarray], dict[str, Any]]]:
        """Yield the ``(observation, info)`` pairs as the env produced them, reset pair first:
        fresh arrays with the env's dtypes and shapes, info scalars as Python scalars."""
        for index in range(len(self)):
            yield self._observation(index), self._info(index)

    def _observation(self, index: int) -> dict[str, np.ndarray]:
        return {key: array[index].copy() for key, array in self._observations.items()}

    def _info(self, index: int) -> dict[str, Any]:
        types = self._metadata["info_types"]
        info: dict[str, Any] = {}
        for key, array in self._infos.items():
            value = array[index]
            match types[key]:
                case "array":
                    info[key] = np.array(value, copy=True)
                case "float":
                    info[key] = float(value)
                case "int":
                    info[key] = int(value)
                case "bool":
                    info[key] = bool(value)
                case _:  # "numpy": a numpy scalar of the stored dtype
                    info[key] = array.dtype.type(value)
        return info

    # ---------------------------------------------------------------- arrays and metadata
    @property
    def observations(self) -> Mapping[str, np.ndarray]:
        return self._observations

    @property
    def infos(self) -> Mapping[str, np.ndarray]:
        return self._infos

    @property
    def actions(self) -> np.ndarray:
        return self._arrays["actions"]

    @property
    def landmark_ids(self) -> np.ndarray:
        return self._arrays["landmarks/ids"]

    @property
    def landmark_positions(self) -> np.ndarray:
        return self._arrays["landmarks/positions"]

    @property
    def extras(self) -> Mapping[str, np.ndarray]:
        return self._extras

    def arrays(self) -> Mapping[str, np.ndarray]:
        """Every array under its name in the file (``observations/range``, ``actions``, ...)."""
        return MappingProxyType(self._arrays)

    @property
    def metadata(self) -> dict[str, Any]:
        """The whole metadata document (a copy), exactly as stored in ``metadata.json``."""
        return copy.deepcopy(self._metadata)

    @property
    def kind(self) -> str:
        return self._metadata["kind"]

    @property
    def name(self) -> str:
        return self._metadata["name"]

    @property
    def seed(self) -> int | None:
        return self._metadata["seed"]

    @property
    def dt(self) -> float:
        """Nominal seconds per motion step."""
        return self._metadata["dt"]

    @property
    def max_detections(self) -> int:
        """K, the number of detection slots per step."""
        return self._metadata["counts"]["max_detections"]

    @property
    def ground_truth(self) -> dict[str, Any]:
        """Which fields are ground truth, e.g. ``{"pose": "sparse", "landmarks": True, ...}``."""
        return copy.deepcopy(self._metadata["ground_truth"])

    @property
    def source(self) -> dict[str, Any]:
        """Provenance: the importer, its input files and what it counted on the way."""
        return copy.deepcopy(self._metadata["source"])

    @property
    def estimator_defaults(self) -> Mapping[str, Mapping[str, Any]]:
        """Per estimator name, parameter values suited to this data: the scenario's tuned
        values for simulated data, the importer's documented choice for real logs."""
        return MappingProxyType(
            {
                name: MappingProxyType(dict(params))
                for name, params in self._metadata["estimator_defaults"].items()
            }
        )

    @property
    def detections_at_step_end(self) -> bool:
        """Whether each detection's range and bearing are relative to the robot's pose at the
        end of its step (``infos["pose"]``), as the estimators assume, rather than to its
        camera frame's pose (``infos["detection_pose"]``): motion-compensated simulations and
        MRCLAM imports, and the Gutmann log, whose observation lines are steps of their own."""
        scenario = self.scenario
        if scenario is not None:
            return bool(scenario.sensor.motion_compensation)
        return bool(self._metadata["source"].get("motion_compensation", True))

    @property
    def scenario(self) -> scenarios.Scenario | None:
        """The ``scenarios.Scenario`` rebuilt from the embedded text, or None."""
        embedded = self._metadata["scenario"]
        if embedded is None:
            return None
        if self._scenario is None:
            self._scenario = scenarios.loads(
                embedded["text"], source=f"{self._origin} (scenario {embedded['name']})"
            )
        return self._scenario

    @property
    def dropped_detections(self) -> int | None:
        """Detections dropped for want of a free slot of the K (None where not counted)."""
        return self._metadata["counts"].get("dropped_detections")

    def describe(self) -> str:
        """A one-line summary: steps, detections (and those dropped beyond K), landmarks,
        ground truth."""
        truth = self._metadata["ground_truth"]
        dropped = self.dropped_detections
        beyond = f"; {dropped:,} more dropped for want of a slot" if dropped else ""
        return (
            f"{self.name}: {len(self)} steps of {self.dt:g} s, "
            f"{self._metadata['counts']['detections']} detections (K={self.max_detections}"
            f"{beyond}) of {self.landmark_ids.shape[0]} landmarks; ground truth: pose "
            f"{truth['pose']}, landmarks {'yes' if truth['landmarks'] else 'no'}"
        )

    def __repr__(self) -> str:
        return f"<Dataset {self.kind} {self.name!r}: {len(self)} steps, from {self._origin}>"

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # Pickled (to worker processes) as its arrays and metadata; the read-only views are
        # rebuilt, and validated again, on the other side.
        return _restore, (dict(self._arrays), self._metadata, self._origin)

    # ---------------------------------------------------------------- file
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the dataset to ``path`` atomically (a complete file or none) and return the
        path. The bytes depend only on the dataset's content."""
        return write_archive(path, self._metadata, self._arrays)


def _restore(arrays: dict[str, np.ndarray], metadata: dict[str, Any], origin: str) -> Dataset:
    return Dataset(arrays, metadata, origin=origin)


def load(path: str | os.PathLike[str]) -> Dataset:
    """Read and validate a dataset file written by :meth:`Dataset.save`.

    Raises:
        DatasetError: the file does not exist or cannot be read.
        DatasetFormatError: not a slam-env dataset (not an .npz, an .npz without our
            metadata), truncated or corrupted, or an array of the wrong name/dtype/shape.
        DatasetVersionError: written in a format version newer than this slam-env reads.
    """
    path = Path(path)
    arrays, metadata = read_archive(path)
    return Dataset(arrays, metadata, origin=str(path))
