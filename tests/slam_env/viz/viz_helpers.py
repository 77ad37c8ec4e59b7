"""Helpers of the viewer tests: a short synthetic episode with exact detections, the history of
a fake estimator off by a known offset, saving and reading back recordings, a parser with
Rerun's flags."""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import RrdReader

import scenarios
from estimators import SlamEstimate
from estimators.base import UpdateDiagnostics
from slam_env.dataset import Dataset
from slam_env.evaluation import History, HistoryRecorder
from slam_env.se2 import (
    apply_to_poses,
    apply_to_positions,
    inverse_of_pose,
    relative_motion,
    wrap_angles,
)
from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.flags import add_rerun_args
from slam_env.viz.session import APPLICATION_ID

REPO = Path(__file__).resolve().parents[3]
RERUN_CLI = Path(sys.executable).with_name("rerun")
STEPS = 60
SLOTS = 8
DT = 0.1
MISIDENTIFIED_STEP = 7
UNIDENTIFIED_STEP = 9
MARKER_STEP = 12
RESAMPLED_STEP = 5
OFFSET = np.array([0.05, -0.02, 0.01])  # the fake estimator's error, map frame


def synthetic_dataset(steps: int = STEPS) -> Dataset:
    """A short episode on the gutmann field with exact (noise-free) detections of every pole in
    the camera's field of view, one misidentified and one unidentified detection, one marker."""
    scenario = scenarios.load("gutmann")
    t = np.arange(steps)
    x = -0.6 + 0.02 * t
    y = 0.3 * np.sin(t / 15.0)
    theta = np.arctan2(np.gradient(y), np.gradient(x))
    poses = np.c_[x, y, theta]
    head_pan = 0.9 * np.sin(2 * np.pi * t / 20.0)
    ids = np.array([pole.id for pole in scenario.field.poles])
    positions = np.array([pole.position for pole in scenario.field.poles])
    twins = np.array([pole.twin for pole in scenario.field.poles])

    ranges = np.zeros((steps, SLOTS))
    bearings = np.zeros((steps, SLOTS))
    signatures = np.full((steps, SLOTS), -1)
    true_signatures = np.full((steps, SLOTS), -1)
    valid = np.zeros((steps, SLOTS), dtype=np.int8)
    detection_pose = np.full((steps, SLOTS, 3), np.nan)
    for step in range(steps):
        delta = positions - poses[step, :2]
        distance = np.hypot(delta[:, 0], delta[:, 1])
        bearing = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - theta[step])
        seen = np.abs(wrap_angles(bearing - head_pan[step])) < 0.5 * scenario.sensor.fov
        for slot, pole in enumerate(np.flatnonzero(seen)):
            ranges[step, slot] = distance[pole]
            bearings[step, slot] = bearing[pole]
            signatures[step, slot] = true_signatures[step, slot] = ids[pole]
            valid[step, slot] = 1
            detection_pose[step, slot] = poses[step]
    assert valid[MISIDENTIFIED_STEP, 0] and valid[UNIDENTIFIED_STEP, 0]
    signatures[MISIDENTIFIED_STEP, 0] = twins[true_signatures[MISIDENTIFIED_STEP, 0]]
    signatures[UNIDENTIFIED_STEP, 0] = -1

    odometry = relative_motion(poses)
    markers = np.full(steps, -1)
    markers[MARKER_STEP] = 1
    return Dataset.from_episode(
        kind="simulated",
        observations={
            "odometry": odometry,
            "range": ranges,
            "bearing": bearings,
            "signature": signatures.astype(np.int64),
            "valid": valid,
            "head_pan": head_pan[:, None],
        },
        infos={
            "pose": poses,
            "time": t * DT,
            "marker": markers.astype(np.int64),
            "true_signature": true_signatures.astype(np.int64),
            "detection_pose": detection_pose,
        },
        actions=np.full((steps, 3), np.nan),
        landmark_ids=ids.astype(np.int64),
        landmark_positions=positions,
        dt=DT,
        ground_truth={"pose": "dense", "landmarks": True},
        name="viz test",
        scenario=scenario,
    )


def offset_history(dataset: Dataset, particles: int = 30) -> History:
    """What an estimator off by ``OFFSET`` reports (map frame), with particles, landmarks from
    their first sight on, and diagnostics with one resampling and one gate rejection."""
    to_map = inverse_of_pose(dataset.infos["pose"][0])
    truth = apply_to_poses(to_map, dataset.infos["pose"])
    true_landmarks = apply_to_positions(to_map, dataset.landmark_positions)
    sighted = dataset.observations["signature"][:, :, None] == dataset.landmark_ids
    seen = np.logical_or.accumulate(sighted.any(axis=1), axis=0)
    rng = np.random.default_rng(0)
    recorder = HistoryRecorder(max_particles=particles)
    for step in range(len(dataset)):
        weights = rng.random(particles)
        k = int(dataset.observations["valid"][step].sum())
        rejected = np.zeros(k, dtype=bool)
        if step == MISIDENTIFIED_STEP:
            rejected[0] = True
        diagnostics = UpdateDiagnostics(
            nis=np.ones(k),
            rejected=rejected,
            new_landmark=np.zeros(k, dtype=bool),
            resampled=step == RESAMPLED_STEP,
            n_eff=12.5,
        )
        recorder.append(
            SlamEstimate(
                pose=truth[step] + OFFSET,
                pose_cov=np.diag([0.01, 0.04, 0.001]),
                landmark_ids=dataset.landmark_ids[seen[step]],
                landmarks=true_landmarks[seen[step]] + OFFSET[:2],
                landmark_covs=np.broadcast_to(
                    np.diag([0.02, 0.005]), (int(seen[step].sum()), 2, 2)
                ),
                particles=truth[step] + rng.normal(0.0, 0.02, (particles, 3)),
                weights=weights / weights.sum(),
            ),
            1e-4,
            diagnostics,
        )
    return recorder.finish()


def truncated(history: History, steps: int) -> History:
    """The first ``steps`` rows of a History."""
    fields = {
        key: value[:steps] if isinstance(value, np.ndarray) and key != "landmark_ids" else value
        for key, value in history.__dict__.items()
    }
    fields["diagnostics"] = history.diagnostics[:steps]
    return type(history)(**fields)


def save_recording(path: Path, log: Callable[[rr.RecordingStream], None]) -> Path:
    """Run ``log(recording)`` on a fresh recording saved to ``path``."""
    recording = rr.RecordingStream(APPLICATION_ID)
    recording.save(path, default_blueprint=default_blueprint())
    log(recording)
    recording.flush()
    recording.disconnect()
    return path


def read_rrd(path: Path) -> tuple[dict[str, list[dict]], set[str]]:
    """Rows per non-static entity (dicts of column name -> value, sorted by step) and the set
    of static entity paths."""
    rows: dict[str, list[dict]] = defaultdict(list)
    static: set[str] = set()
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static:
            static.add(chunk.entity_path)
            continue
        batch = chunk.to_record_batch()
        if "sim_time" in batch.schema.names:
            # durations in seconds: pyarrow refuses timedeltas of nanoseconds it cannot round
            seconds = batch.column("sim_time").cast(pa.int64()).to_numpy() * 1e-9
            batch = batch.set_column(
                batch.schema.get_field_index("sim_time"), "sim_time", pa.array(seconds)
            )
        rows[chunk.entity_path].extend(batch.to_pylist())
    for entity_rows in rows.values():
        entity_rows.sort(key=lambda row: row["step"])
    return dict(rows), static


def static_rows(path: Path) -> dict[str, list[dict]]:
    """Rows per static entity (dicts of column name -> value) of the recording at ``path``."""
    rows: dict[str, list[dict]] = defaultdict(list)
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.is_static:
            rows[chunk.entity_path].extend(chunk.to_record_batch().to_pylist())
    return dict(rows)


def rerun_parser() -> argparse.ArgumentParser:
    """A bare parser with Rerun's flags."""
    parser = argparse.ArgumentParser()
    add_rerun_args(parser)
    return parser
