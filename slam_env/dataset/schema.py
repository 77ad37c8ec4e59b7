"""The rules of a slam-env dataset and the one validation that enforces them.

The rules: the format's name and version, the dataset kinds, the arrays of the env's contract
(name, dtype and per-step shape; "T" steps, "K" detection slots), how ``Dataset.steps()`` hands
each info value back, and the fields of the metadata document (docs/dataset.md documents every
one). :func:`validate` is the check every :class:`~slam_env.dataset.Dataset` passes, whether
built in memory or read from a file; :func:`check_format_and_version` is its first step, which
the archive reader also runs before it reads any array. Each raises a
:class:`~slam_env.errors.DatasetFormatError` naming the origin and the offending field.
"""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from estimators import ODOMETRY_EXTRA_VARIANCE
from slam_env._about import __version__
from slam_env.errors import DatasetError, DatasetFormatError, DatasetVersionError
from slam_env.sensing_errors import CLUTTER_SIGNATURE

FORMAT_NAME = "slam-env-dataset"
FORMAT_VERSION = 1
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
# Observation keys that only some datasets have (real logs that know their odometry's
# uncertainty beyond the estimators' model): checked where present.
OPTIONAL_OBSERVATION_FIELDS: dict[str, tuple[np.dtype, tuple[int | str, ...]]] = {
    ODOMETRY_EXTRA_VARIANCE: (np.dtype(np.float64), (3,)),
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

# Info fields a simulated or imported episode adds to the contract's: (K,) float64 each.
SLOT_INFO_EXTRAS = ("detection_pan", "detection_time")
ACTION_SIZE = 3


def step_bytes(slots: int) -> int:
    """Bytes per step of a dataset's arrays with K = ``slots`` detection slots: the
    observation and info fields of the contract, ``detection_pan`` and ``detection_time``, and
    the action (104 + 73 K), for memory estimates."""
    fields = (*OBSERVATION_FIELDS.values(), *INFO_FIELDS.values())
    contract = sum(
        dtype.itemsize * math.prod(slots if d == "K" else d for d in shape)
        for dtype, shape in fields
    )
    return contract + 8 * (len(SLOT_INFO_EXTRAS) * slots + ACTION_SIZE)


Failure = Callable[[str], DatasetFormatError]
"""Makes the error for a problem, the origin prefixed."""


def software_versions() -> dict[str, str]:
    """The metadata's default ``software``: the versions of what writes the dataset."""
    return {
        "slam_env": __version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def normalised_json(value: Any, what: str) -> Any:
    """``value`` after a JSON round trip (tuples become lists), so that a dataset's metadata in
    memory equals the metadata read back from its file."""
    try:
        return json.loads(json.dumps(value, allow_nan=False))
    except (TypeError, ValueError) as error:
        raise DatasetError(f"{what}: not JSON-serialisable without NaN/inf: {error}") from None


def _shape_text(shape: tuple[int | str, ...]) -> str:
    return "(" + ", ".join(str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"


def check_format_and_version(metadata: object, origin: str) -> None:
    """Raise DatasetFormatError unless ``metadata`` (any JSON value) names this format, and
    DatasetVersionError unless it is in a version this slam-env reads."""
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


def validate(arrays: Mapping[str, np.ndarray], md: Mapping[str, Any], origin: str) -> None:
    """Raise DatasetFormatError unless ``arrays`` and ``md`` form a consistent dataset."""
    check_format_and_version(md, origin)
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
        elif key in OPTIONAL_OBSERVATION_FIELDS:
            variance = check(f"observations/{key}", *OPTIONAL_OBSERVATION_FIELDS[key])
            if not (np.isfinite(variance).all() and (variance >= 0).all()):
                raise fail(f"array 'observations/{key}' holds values that are not finite and >= 0")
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


def _check_leading(arrays: Mapping[str, np.ndarray], name: str, steps: int, fail: Failure) -> None:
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

    def is_int(value: object) -> bool:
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
    dropped = counts.get("dropped_detections", 0)
    if not is_int(dropped) or dropped < 0:
        raise fail("counts", "an object whose optional 'dropped_detections' is an integer >= 0")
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


def _validate_values(
    arrays: Mapping[str, np.ndarray], md: Mapping[str, Any], fail: Failure
) -> None:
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
    occupied_bearings = bearings[occupied]
    if not np.isfinite(occupied_bearings).all():
        raise fail("array 'observations/bearing' holds a detection that is not finite")
    outside = (occupied_bearings <= -math.pi) | (occupied_bearings > math.pi)
    if outside.any():
        step, slot = np.argwhere(occupied)[np.flatnonzero(outside)[0]]
        raise fail(
            f"array 'observations/bearing' holds {float(bearings[step, slot])!r} rad at step "
            f"{step}, slot {slot}; bearings are wrapped to (-pi, pi]"
        )
    ids = arrays["landmarks/ids"]
    for name, values, special in (
        ("observations/signature", signatures, (-1,)),
        ("infos/true_signature", true_signatures, (-1, CLUTTER_SIGNATURE)),
    ):
        unknown = ~np.isin(values, special) & ~np.isin(values, ids)
        if unknown.any():
            step, slot = np.argwhere(unknown)[0]
            raise fail(
                f"array '{name}' holds {int(values[step, slot])} at step {step}, slot {slot}, "
                f"which is no landmark id of the file ({', '.join(map(str, ids.tolist()))}) "
                "nor -1 (unidentified)" + (" nor -2 (clutter)" if len(special) > 1 else "")
            )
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
    if np.unique(ids).shape[0] != ids.shape[0]:
        raise fail("array 'landmarks/ids' holds duplicate ids")
    if ids.shape[0] != counts["landmarks"]:
        raise fail(
            f"metadata counts {counts['landmarks']} landmarks, 'landmarks/ids' has {ids.shape[0]}"
        )
    dropped = arrays.get("infos/dropped_detections")
    if dropped is not None and int(dropped.sum()) != counts.get("dropped_detections"):
        raise fail(
            f"metadata counts {counts.get('dropped_detections')} dropped detections, "
            f"'infos/dropped_detections' sums to {int(dropped.sum())}"
        )
