"""Helpers of the dataset tests: a small in-memory episode in the env's contract, archive
surgery for damaged-file tests, bit-exact comparison, and the locations of the fixtures and of
the shared MRCLAM 6 recording."""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np

import scenarios
from slam_env.dataset import Dataset, record
from slam_env.dataset.importers.kinematics import unicycle_arc

FIXTURES = Path(__file__).parent / "fixtures"
MRCLAM_FIXTURE = FIXTURES / "mrclam_small"
REPO = Path(__file__).resolve().parents[3]
# SLAM_ENV_MRCLAM6 names the recording where it is not beside the repository (a worktree)
SHARED_MRCLAM = Path(
    os.environ.get("SLAM_ENV_MRCLAM6") or REPO.parent / "shared" / "datasets" / "mrclam6"
)


def small_episode(steps: int = 6, slots: int = 2, seed: int = 0, **overrides) -> Dataset:
    """A random but contract-conforming simulated-looking episode of ``steps`` pairs."""
    rng = np.random.default_rng(seed)
    valid = (rng.random((steps, slots)) < 0.6).astype(np.int8)
    occupied = valid == 1
    odometry = rng.normal(0.0, 0.01, (steps, 3))
    odometry[0] = 0.0
    signature = np.where(occupied, rng.integers(-1, 6, (steps, slots)), -1).astype(np.int64)
    detection_pose = np.where(occupied[..., None], rng.normal(size=(steps, slots, 3)), np.nan)
    actions = rng.normal(size=(steps, 3))
    actions[0] = np.nan
    arguments = {
        "kind": "simulated",
        "name": f"small episode {seed}",
        "observations": {
            "odometry": odometry,
            "range": np.where(occupied, rng.uniform(0.2, 3.0, (steps, slots)), 0.0),
            "bearing": np.where(occupied, rng.uniform(-2.0, 2.0, (steps, slots)), 0.0),
            "signature": signature,
            "valid": valid,
            "head_pan": rng.uniform(-1.5, 1.5, (steps, 1)),
        },
        "infos": {
            "pose": rng.normal(size=(steps, 3)),
            "time": np.arange(steps) * 0.25,
            "marker": np.where(rng.random(steps) < 0.3, rng.integers(0, 5, steps), -1),
            "true_signature": signature.copy(),
            "detection_pose": detection_pose,
        },
        "actions": actions,
        "landmark_ids": np.arange(6, dtype=np.int64),
        "landmark_positions": rng.normal(size=(6, 2)),
        "dt": 0.25,
        "ground_truth": {"pose": "dense", "landmarks": True},
        "seed": seed,
        "estimator_defaults": {"ekf": {"range_noise": 0.1, "association": "gated"}},
        "source": {"made_by": "tests"},
    }
    arguments.update(overrides)
    return Dataset.from_episode(**arguments)


def rewrite_archive(source: Path, target: Path, *, metadata=None, drop=(), replace=None) -> None:
    """Copy dataset ``source`` to ``target`` with its metadata changed by ``metadata(md)``,
    members in ``drop`` left out and ``replace`` {member: array} substituted."""
    replace = replace or {}
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for name in old.namelist():
            if name in drop:
                continue
            data = old.read(name)
            if name == "metadata.json" and metadata is not None:
                md = json.loads(data)
                metadata(md)
                data = json.dumps(md).encode()
            if name in replace:
                buffer = io.BytesIO()
                np.save(buffer, replace[name])
                data = buffer.getvalue()
            new.writestr(name, data)


def assert_same_dataset(a: Dataset, b: Dataset) -> None:
    """Bit-exact equality of every array (dtype, shape, bytes) and of the metadata."""
    assert a.metadata == b.metadata
    assert_same_arrays(a, b)


def assert_same_arrays(a: Dataset, b: Dataset) -> None:
    """Bit-exact equality of every array: dtype, shape and bytes."""
    arrays_a, arrays_b = a.arrays(), b.arrays()
    assert sorted(arrays_a) == sorted(arrays_b)
    for name in arrays_a:
        assert arrays_a[name].dtype == arrays_b[name].dtype, name
        assert arrays_a[name].shape == arrays_b[name].shape, name
        assert arrays_a[name].tobytes() == arrays_b[name].tobytes(), name


def command_log(steps: int = 300) -> Dataset:
    """A log of smoothly varying differential-drive commands from rest whose odometry is their
    exact integration (one arc per step), on the arrays of a short ``mrclam`` recording (its
    truth, landmarks and detections): a command file that always exists."""
    base = record(scenarios.load("mrclam").with_overrides({"max_episode_steps": steps}), 0)
    t = np.arange(steps + 1) * base.dt
    # From rest, as a real run starts.
    commands = np.column_stack((0.07 * np.sin(0.1 * t) ** 2, 0.4 * np.sin(0.15 * t)))
    commands[0] = np.nan
    odometry = np.zeros((steps + 1, 3))
    dx, dy = unicycle_arc(0.0, commands[1:, 0], commands[1:, 1], base.dt)
    odometry[1:] = np.column_stack((dx, dy, commands[1:, 1] * base.dt))
    observations = dict(base.observations) | {"odometry": odometry}
    return Dataset.from_episode(
        kind="simulated",
        observations=observations,
        infos=dict(base.infos),
        actions=commands,
        landmark_ids=base.landmark_ids,
        landmark_positions=base.landmark_positions,
        dt=base.dt,
        ground_truth=base.ground_truth,
        name="synthetic commands",
        seed=0,
        info_types=base.metadata["info_types"],
    )
