"""The slam-env dataset file and its in-memory form, :class:`Dataset`.

A dataset is one episode: per step an ``(observation, info)`` pair in the env's contract
(DESIGN.md), the action that led to it, the true landmarks, and a JSON metadata document
(format name and version, kind, scenario text, seed, step length, which fields are ground
truth, counts, provenance). On disk it is a numpy ``.npz`` archive (a zip of ``.npy`` files,
deflate-compressed) with one extra member, ``metadata.json``, so that it opens without this
package: ``numpy.load(path)`` for the arrays and ``json.loads(numpy.load(path)["metadata.json"])``
for the metadata. docs/dataset.md documents every field.

Writes are atomic and deterministic (fixed member order and timestamps, no creation time), so
the same episode always gives the same bytes. Every read is validated: a file that is not a
dataset, a damaged file, a newer format version or an array of the wrong shape raises a
:class:`~slam_env.errors.DatasetError` subclass naming the file and the problem.
"""

from __future__ import annotations

import copy
import io
import json
import math
import os
import platform
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

import scenarios
from slam_env import files
from slam_env._about import __version__
from slam_env.errors import DatasetError, DatasetFormatError, DatasetVersionError

FORMAT_NAME = "slam-env-dataset"
FORMAT_VERSION = 1
METADATA_ENTRY = "metadata.json"
KINDS = ("simulated", "mrclam", "gutmann")
POSE_TRUTH = ("dense", "sparse", "none")

# Per-step shapes of the env contract; "K" is the number of detection slots.
OBSERVATION_FIELDS: dict[str, tuple[np.dtype, tuple[int | str, ...]]] = {
    "odometry": (np.dtype(np.float64), (3,)),
    "range": (np.dtype(np.float64), ("K",)),
    "bearing": (np.dtype(np.float64), ("K",)),
    "signature": (np.dtype(np.int64), ("K",)),
    "valid": (np.dtype(np.int8), ("K",)),
    "head_pan": (np.dtype(np.float64), (1,)),
}
INFO_FIELDS: dict[str, tuple[np.dtype, tuple[int | str, ...]]] = {
    "pose": (np.dtype(np.float64), (3,)),
    "time": (np.dtype(np.float64), ()),
    "marker": (np.dtype(np.int64), ()),
    "true_signature": (np.dtype(np.int64), ("K",)),
    "detection_pose": (np.dtype(np.float64), ("K", 3)),
}
# How a per-step info value is handed back by Dataset.steps(): as the env hands it out.
INFO_TYPES = ("array", "float", "int", "bool", "numpy")
IMPORTED_INFO_TYPES = {
    "pose": "array",
    "time": "float",
    "marker": "int",
    "true_signature": "array",
    "detection_pose": "array",
    "detection_pan": "array",
}

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"


def software_versions() -> dict[str, str]:
    return {
        "slam_env": __version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _shape_text(shape: tuple[int | str, ...]) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"


def _normalised_json(value: Any, what: str) -> Any:
    """``value`` after a JSON round trip (tuples become lists), so that a dataset's metadata in
    memory equals the metadata read back from its file."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as error:
        raise DatasetError(f"{what}: not JSON-serialisable without NaN/inf: {error}") from None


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
        scenario: Any = None,
    ) -> None:
        self._origin = origin
        self._metadata = _normalised_json(dict(metadata), f"{origin}: metadata")
        self._arrays: dict[str, np.ndarray] = {}
        for name, value in arrays.items():
            array = np.array(value, copy=True)
            array.flags.writeable = False
            self._arrays[name] = array
        _validate(self._arrays, self._metadata, origin)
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
        scenario: Any = None,
        seed: int | None = None,
        estimator_defaults: Mapping[str, Mapping[str, Any]] | None = None,
        source: Mapping[str, Any] | None = None,
        extras: Mapping[str, np.ndarray] | None = None,
        info_types: Mapping[str, str] | None = None,
        software: Mapping[str, str] | None = None,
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
        metadata = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "kind": kind,
            "name": name,
            "software": dict(software) if software is not None else software_versions(),
            "scenario": None
            if scenario is None
            else {"name": scenario.name, "source": str(scenario.source), "text": scenario.text},
            "seed": None if seed is None else int(seed),
            "dt": float(dt),
            "counts": {
                "steps": int(valid.shape[0]) if valid is not None and valid.ndim else 0,
                "max_detections": int(valid.shape[1])
                if valid is not None and valid.ndim == 2
                else 0,
                "detections": int(np.count_nonzero(valid)) if valid is not None else 0,
                "landmarks": int(arrays["landmarks/ids"].shape[0]),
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
    def scenario(self) -> Any:
        """The ``scenarios.Scenario`` rebuilt from the embedded text, or None."""
        embedded = self._metadata["scenario"]
        if embedded is None:
            return None
        if self._scenario is None:
            self._scenario = scenarios.loads(
                embedded["text"], source=f"{self._origin} (scenario {embedded['name']})"
            )
        return self._scenario

    def describe(self) -> str:
        """A one-line summary: steps, detections, landmarks, ground truth."""
        truth = self._metadata["ground_truth"]
        return (
            f"{self.name}: {len(self)} steps of {self.dt:g} s, "
            f"{self._metadata['counts']['detections']} detections (K={self.max_detections}) "
            f"of {self.landmark_ids.shape[0]} landmarks; ground truth: pose {truth['pose']}, "
            f"landmarks {'yes' if truth['landmarks'] else 'no'}"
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
        target = Path(path)
        text = json.dumps(self._metadata, indent=1, sort_keys=True, allow_nan=False)
        with files.atomic_path(target) as temporary:
            with zipfile.ZipFile(temporary, "w", allowZip64=True) as archive:
                with archive.open(_member_info(METADATA_ENTRY), "w") as member:
                    member.write(text.encode("utf-8"))
                for name in sorted(self._arrays):
                    with archive.open(_member_info(f"{name}.npy"), "w", force_zip64=True) as member:
                        np.lib.format.write_array(member, self._arrays[name], allow_pickle=False)
        return target


def _restore(arrays: dict[str, np.ndarray], metadata: dict[str, Any], origin: str) -> Dataset:
    return Dataset(arrays, metadata, origin=origin)


def _member_info(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    return info


def read_input(path: Path, what: str = "file", *, limit: int | None = None) -> bytes:
    """The bytes of the input file ``path`` (the first ``limit`` of them, if given), or a
    DatasetError naming it: ``<path>: no such <what>`` or ``<path>: cannot read: <why>``."""
    try:
        with path.open("rb") as handle:
            return handle.read() if limit is None else handle.read(limit)
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such {what}") from None
    except OSError as error:
        raise DatasetError(f"{path}: cannot read: {error.strerror or error}") from None


_IMPORT_HINT = (
    "a recorded log must be converted into a dataset first: "
    "`slam-env import gutmann LOG --output FILE.npz` (a Gutmann AIBO log) or "
    "`slam-env import mrclam DIR --robot N --output FILE.npz` (a UTIAS MRCLAM directory)"
)
_TEXT_BYTES = frozenset(range(0x20, 0x7F)) | {0x09, 0x0A, 0x0D}


def _looks_like_text(head: bytes) -> bool:
    """Whether the first bytes of a file are plain ASCII text (a log, not a binary file)."""
    return all(byte in _TEXT_BYTES for byte in head)


def load(path: str | os.PathLike[str]) -> Dataset:
    """Read and validate a dataset file written by :meth:`Dataset.save`.

    Raises:
        DatasetError: the file does not exist or cannot be read.
        DatasetFormatError: not a slam-env dataset (not an .npz, an .npz without our
            metadata), truncated or corrupted, or an array of the wrong name/dtype/shape.
        DatasetVersionError: written in a format version newer than this slam-env reads.
    """
    path = Path(path)
    if path.is_dir():
        raise DatasetFormatError(
            f"{path}: is a directory, not a slam-env dataset file; {_IMPORT_HINT}"
        )
    head = read_input(path, "dataset file", limit=8)
    if not head:
        raise DatasetFormatError(f"{path}: is empty, not a slam-env dataset")
    if head.startswith(_NPY_MAGIC):
        raise DatasetFormatError(
            f"{path}: is a single .npy array, not a slam-env dataset (an .npz archive)"
        )
    if not head.startswith(_ZIP_MAGIC):
        hint = f"; it looks like text: {_IMPORT_HINT}" if _looks_like_text(head) else ""
        raise DatasetFormatError(
            f"{path}: is not a slam-env dataset: not an .npz (zip) archive "
            f"(it starts with {head[:4]!r}){hint}"
        )
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, EOFError, OSError) as error:
        raise DatasetFormatError(
            f"{path}: is truncated or corrupted: the zip archive cannot be opened ({error})"
        ) from None
    with archive:
        members = archive.namelist()
        if METADATA_ENTRY not in members:
            arrays = ", ".join(m.removesuffix(".npy") for m in members[:8]) or "none"
            raise DatasetFormatError(
                f"{path}: is an .npz/zip archive but not a slam-env dataset: it has no "
                f"'{METADATA_ENTRY}' entry (entries: {arrays})"
            )
        raw = _read_member(archive, METADATA_ENTRY, path)
        try:
            metadata = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as error:
            raise DatasetFormatError(
                f"{path}: '{METADATA_ENTRY}' is not valid JSON (corrupted?): {error}"
            ) from None
        _check_format_and_version(metadata, str(path))
        arrays: dict[str, np.ndarray] = {}
        for member in members:
            if member == METADATA_ENTRY:
                continue
            name = member.removesuffix(".npy")
            if name == member:
                raise DatasetFormatError(
                    f"{path}: unexpected entry '{member}' (a dataset holds only "
                    f"'{METADATA_ENTRY}' and .npy arrays)"
                )
            data = _read_member(archive, member, path)
            try:
                arrays[name] = np.lib.format.read_array(io.BytesIO(data), allow_pickle=False)
            except (ValueError, OSError, EOFError) as error:
                raise DatasetFormatError(
                    f"{path}: array '{name}' cannot be read (corrupted?): {error}"
                ) from None
    return Dataset(arrays, metadata, origin=str(path))


def _read_member(archive: zipfile.ZipFile, member: str, path: Path) -> bytes:
    try:
        return archive.read(member)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as error:
        raise DatasetFormatError(
            f"{path}: is truncated or corrupted: entry '{member}' cannot be read ({error})"
        ) from None


def _check_format_and_version(metadata: Any, origin: str) -> None:
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT_NAME:
        found = metadata.get("format") if isinstance(metadata, dict) else type(metadata).__name__
        raise DatasetFormatError(
            f"{origin}: not a slam-env dataset: metadata 'format' is {found!r}, "
            f"expected {FORMAT_NAME!r}"
        )
    version = metadata.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise DatasetFormatError(
            f"{origin}: metadata 'format_version' is {version!r}, expected an integer"
        )
    if not 1 <= version <= FORMAT_VERSION:
        raise DatasetVersionError(
            f"{origin}: written in dataset format version {version}; this slam-env "
            f"({__version__}) reads versions 1 to {FORMAT_VERSION}"
            + (": upgrade slam-env to read it" if version > FORMAT_VERSION else "")
        )


# -------------------------------------------------------------------- validation
def _validate(arrays: Mapping[str, np.ndarray], md: Mapping[str, Any], origin: str) -> None:
    """Raise DatasetFormatError unless ``arrays`` and ``md`` form a consistent dataset."""
    _check_format_and_version(md, origin)
    _validate_metadata(md, origin)

    def fail(problem: str) -> DatasetFormatError:
        return DatasetFormatError(f"{origin}: {problem}")

    inventory = md["arrays"]
    for name in inventory:
        if name not in arrays:
            spec = inventory[name]
            raise fail(
                f"missing array '{name}' (expected dtype {spec.get('dtype')}, shape "
                f"{_shape_text(tuple(spec.get('shape', ())))})"
            )
    for name, array in arrays.items():
        if name not in inventory:
            raise fail(f"array '{name}' is not listed in the metadata's 'arrays'")
        spec = inventory[name]
        if array.dtype.str != spec.get("dtype") or list(array.shape) != spec.get("shape"):
            raise fail(
                f"array '{name}' has dtype {array.dtype.str} and shape {array.shape}; the "
                f"metadata lists dtype {spec.get('dtype')} and shape "
                f"{_shape_text(tuple(spec.get('shape', ())))}"
            )
        if array.dtype.hasobject or array.dtype.kind not in "biuf":
            raise fail(f"array '{name}' has dtype {array.dtype}; expected a numeric dtype")

    steps = md["counts"]["steps"]
    slots = md["counts"]["max_detections"]
    sizes = {"T": steps, "K": slots}

    def check(name: str, dtype: np.dtype, per_step: tuple[int | str, ...]) -> np.ndarray:
        expected = (steps, *(sizes.get(d, d) for d in per_step))
        if name not in arrays:
            raise fail(f"missing array '{name}' (expected {dtype}, shape {_shape_text(expected)})")
        array = arrays[name]
        if array.dtype != dtype or array.shape != expected:
            symbolic = _shape_text(("T", *per_step))
            raise fail(
                f"array '{name}' has dtype {array.dtype} and shape {array.shape}; expected "
                f"{dtype} and {symbolic} = {_shape_text(expected)}"
            )
        return array

    for key in md["observation_keys"]:
        if key in OBSERVATION_FIELDS:
            check(f"observations/{key}", *OBSERVATION_FIELDS[key])
        else:
            _check_leading(arrays, f"observations/{key}", steps, fail)
    for key in md["info_keys"]:
        if key in INFO_FIELDS:
            check(f"infos/{key}", *INFO_FIELDS[key])
        else:
            _check_leading(arrays, f"infos/{key}", steps, fail)
    actions = arrays.get("actions")
    if actions is None or actions.dtype != np.float64 or actions.ndim != 2:
        found = "missing" if actions is None else f"{actions.dtype} {actions.shape}"
        raise fail(f"array 'actions': expected float64 of shape (T, A) = ({steps}, A), {found}")
    if actions.shape[0] != steps:
        raise fail(f"array 'actions' has shape {actions.shape}; expected ({steps}, A)")
    ids = arrays.get("landmarks/ids")
    if ids is None or ids.dtype != np.int64 or ids.ndim != 1:
        found = "missing" if ids is None else f"{ids.dtype} {ids.shape}"
        raise fail(f"array 'landmarks/ids': expected int64 of shape (n,), {found}")
    landmarks = ids.shape[0]
    positions = arrays.get("landmarks/positions")
    if positions is None or positions.dtype != np.float64 or positions.shape != (landmarks, 2):
        found = "missing" if positions is None else f"{positions.dtype} {positions.shape}"
        raise fail(
            f"array 'landmarks/positions': expected float64 of shape (n, 2) = ({landmarks}, 2), "
            f"{found}"
        )
    for name in arrays:
        top = name.split("/", 1)[0]
        if top not in ("observations", "infos", "extras", "landmarks", "actions") or name in (
            "landmarks",
            "extras",
        ):
            raise fail(f"unexpected array '{name}'")
        if top == "landmarks" and name not in ("landmarks/ids", "landmarks/positions"):
            raise fail(f"unexpected array '{name}' (landmark arrays are ids and positions)")
        if top in ("observations", "infos"):
            key = name.split("/", 1)[1]
            keys = md["observation_keys"] if top == "observations" else md["info_keys"]
            if key not in keys:
                raise fail(f"array '{name}' is not listed in the metadata's '{top[:-1]}_keys'")

    _validate_values(arrays, md, fail)


def _check_leading(arrays: Mapping[str, np.ndarray], name: str, steps: int, fail: Any) -> None:
    array = arrays.get(name)
    if array is None:
        raise fail(f"missing array '{name}' (expected shape (T, ...) with T = {steps})")
    if array.ndim == 0 or array.shape[0] != steps:
        raise fail(f"array '{name}' has shape {array.shape}; expected (T, ...) with T = {steps}")


def _validate_metadata(md: Mapping[str, Any], origin: str) -> None:
    def fail(key: str, expected: str) -> DatasetFormatError:
        return DatasetFormatError(
            f"{origin}: metadata '{key}' is {md.get(key, '<missing>')!r}, expected {expected}"
        )

    def is_int(value: Any) -> bool:
        return isinstance(value, int) and not isinstance(value, bool)

    if md.get("kind") not in KINDS:
        raise fail("kind", f"one of {', '.join(KINDS)}")
    if not isinstance(md.get("name"), str):
        raise fail("name", "a string")
    software = md.get("software")
    if not isinstance(software, dict) or not all(isinstance(v, str) for v in software.values()):
        raise fail("software", "an object of version strings")
    scenario = md.get("scenario")
    if scenario is not None and not (
        isinstance(scenario, dict)
        and all(isinstance(scenario.get(key), str) for key in ("name", "source", "text"))
    ):
        raise fail("scenario", "null or an object with string 'name', 'source' and 'text'")
    if md.get("seed") is not None and not is_int(md.get("seed")):
        raise fail("seed", "null or an integer")
    dt = md.get("dt")
    if (
        isinstance(dt, bool)
        or not isinstance(dt, int | float)
        or not (math.isfinite(dt) and dt > 0)
    ):
        raise fail("dt", "a positive number of seconds")
    counts = md.get("counts")
    keys = ("steps", "max_detections", "detections", "landmarks")
    if not isinstance(counts, dict) or not all(
        is_int(counts.get(k)) and counts[k] >= 0 for k in keys
    ):
        raise fail("counts", f"an object of integers >= 0: {', '.join(keys)}")
    if counts["steps"] < 1:
        raise fail("counts", "at least one step (the reset pair)")
    truth = md.get("ground_truth")
    if (
        not isinstance(truth, dict)
        or truth.get("pose") not in POSE_TRUTH
        or not isinstance(truth.get("landmarks"), bool)
    ):
        raise fail(
            "ground_truth", "an object with 'pose' (dense, sparse or none) and 'landmarks' (bool)"
        )
    for key, required in (("observation_keys", OBSERVATION_FIELDS), ("info_keys", INFO_FIELDS)):
        value = md.get(key)
        if (
            not isinstance(value, list)
            or not all(isinstance(k, str) and k and "/" not in k for k in value)
            or len(set(value)) != len(value)
        ):
            raise fail(key, "a list of distinct key names")
        missing = [k for k in required if k not in value]
        if missing:
            raise fail(key, f"a list including {', '.join(missing)}")
    types = md.get("info_types")
    if (
        not isinstance(types, dict)
        or set(types) != set(md["info_keys"])
        or any(t not in INFO_TYPES for t in types.values())
    ):
        raise fail("info_types", f"one of {', '.join(INFO_TYPES)} for each of 'info_keys'")
    defaults = md.get("estimator_defaults")
    if not isinstance(defaults, dict) or not all(
        isinstance(params, dict)
        and all(isinstance(v, str | int | float | bool) for v in params.values())
        for params in defaults.values()
    ):
        raise fail("estimator_defaults", "an object of objects of scalars")
    if not isinstance(md.get("source"), dict):
        raise fail("source", "an object")
    inventory = md.get("arrays")
    if not isinstance(inventory, dict) or not all(
        isinstance(spec, dict)
        and isinstance(spec.get("dtype"), str)
        and isinstance(spec.get("shape"), list)
        and all(is_int(d) and d >= 0 for d in spec["shape"])
        for spec in inventory.values()
    ):
        raise fail("arrays", "an object of {dtype, shape} per array")


def _validate_values(arrays: Mapping[str, np.ndarray], md: Mapping[str, Any], fail: Any) -> None:
    """The contract's value conventions: the empty-slot convention, finite detections, the
    reset pair's zero odometry, consistent counts."""
    counts = md["counts"]
    valid = arrays["observations/valid"]
    if not np.isin(valid, (0, 1)).all():
        raise fail("array 'observations/valid' holds values other than 0 and 1")
    occupied = valid == 1
    if int(np.count_nonzero(occupied)) != counts["detections"]:
        raise fail(
            f"metadata counts {counts['detections']} detections, 'observations/valid' "
            f"marks {int(np.count_nonzero(occupied))}"
        )
    ranges = arrays["observations/range"]
    bearings = arrays["observations/bearing"]
    signatures = arrays["observations/signature"]
    true_signatures = arrays["infos/true_signature"]
    empty = ~occupied
    if (ranges[empty] != 0).any() or (bearings[empty] != 0).any():
        raise fail("empty detection slots (valid 0) must hold range 0 and bearing 0")
    if (signatures[empty] != -1).any() or (true_signatures[empty] != -1).any():
        raise fail("empty detection slots (valid 0) must hold signature and true_signature -1")
    if not np.isfinite(ranges[occupied]).all() or (ranges[occupied] < 0).any():
        raise fail("array 'observations/range' holds a detection that is not finite and >= 0")
    if not np.isfinite(bearings[occupied]).all():
        raise fail("array 'observations/bearing' holds a detection that is not finite")
    if (signatures < -1).any() or (true_signatures < -1).any():
        raise fail("signatures must be >= -1 (-1 = unidentified)")
    if not np.isfinite(arrays["observations/odometry"]).all():
        raise fail("array 'observations/odometry' holds values that are not finite")
    if (arrays["observations/odometry"][0] != 0).any():
        raise fail("the reset observation (step 0) must have zero odometry")
    if (arrays["infos/marker"] < -1).any():
        raise fail("array 'infos/marker' holds values below -1")
    times = arrays["infos/time"]
    if not np.isfinite(times).all() or (np.diff(times) < 0).any():
        raise fail("array 'infos/time' must be finite and non-decreasing")
    if not np.isnan(arrays["actions"][0]).all():
        raise fail("row 0 of 'actions' (the reset pair, which no action led to) must be NaN")
    ids = arrays["landmarks/ids"]
    if np.unique(ids).shape[0] != ids.shape[0]:
        raise fail("array 'landmarks/ids' holds duplicate ids")
    if ids.shape[0] != counts["landmarks"]:
        raise fail(
            f"metadata counts {counts['landmarks']} landmarks, 'landmarks/ids' has {ids.shape[0]}"
        )
