"""Simulating a recorded log: the scenario's robot, sensor and error models in the log's arena,
with the log's landmarks, driven by the log's recorded commands (``actions``) at its step
length for its duration (``slam-env generate --commands FILE.npz``, docs/simulator.md, "Command
replay").

The log's arena. The field is a rectangle centred on the origin (``scenarios.Field``), a log's
frame is not: the simulation's frame is the log's shifted by the centre of the bounding box of
the log's landmarks, its true path and the path its commands integrate to (which is where the
simulated robot drives: the simulator's truth is the commanded motion), and the field is that
box grown by :data:`ARENA_MARGIN` on every side, so that the replayed robot meets no wall. The
landmarks are marks (``solid = false``): the real robot drove around the real cylinders, and a
replay that left its real path by a few decimetres must not bump into them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np

import scenarios
from slam_env.dataset.format import Dataset
from slam_env.dataset.recording import record
from slam_env.errors import DatasetError
from slam_env.pilot import UNICYCLE_ACTION, CommandPilot
from slam_env.se2 import integrate_odometry

ARENA_MARGIN = 2.0
"""[m] The field's margin around the log's landmarks and paths."""
LOOP_MARGIN = 1.0
"""[m] The least distance from the scenario's pilot loop (unused by a replay, but validated)
to the field's edge; a loop that does not fit is shrunk to fit."""


def log_commands(log: Dataset) -> np.ndarray:
    """(T, 2) the log's recorded (forward [m/s], turn [rad/s]) commands, row 0 NaN (the reset
    pair). Raises :class:`DatasetError` for a log without commands or with sideways ones."""
    actions = np.asarray(log.actions, dtype=np.float64)
    commands = actions[:, UNICYCLE_ACTION] if actions.shape[1] == 3 else actions
    if len(log) < 2 or not np.isfinite(commands[1:]).all():
        raise DatasetError(
            f"{log.name}: --commands needs a log with recorded commands at every step "
            "(actions finite after the reset pair)"
        )
    if actions.shape[1] == 3 and np.any(actions[1:, 1] != 0.0):
        raise DatasetError(
            f"{log.name}: the commands move sideways, which a differential-drive robot cannot"
        )
    return commands


def log_frame(log: Dataset) -> tuple[np.ndarray, float, float]:
    """The log's arena: the centre (2,) [m] of the bounding box of its landmarks, true path and
    commanded path (in the log's frame), and the field's length and width [m] (the box and
    :data:`ARENA_MARGIN` on each side)."""
    poses = np.asarray(log.infos["pose"])
    start = _start_pose(log, poses)
    commanded = integrate_odometry(start, np.asarray(log.observations["odometry"])[1:])
    points = np.concatenate(
        (
            np.asarray(log.landmark_positions, dtype=np.float64),
            poses[:, :2],
            commanded[:, :2],
        )
    )
    points = points[np.isfinite(points).all(axis=1)]
    low, high = points.min(axis=0), points.max(axis=0)
    length, width = high - low + 2.0 * ARENA_MARGIN
    return 0.5 * (low + high), float(length), float(width)


def log_scenario(
    scenario: str | os.PathLike[str] | scenarios.Scenario, log: Dataset
) -> scenarios.Scenario:
    """``scenario`` in the arena of ``log`` (module docstring): its field, the log's landmarks
    (ids and positions, shifted), the robot at the log's first true pose, the log's step length
    and number of steps, the pilot's loop inside the field; everything else is the scenario's.
    """
    chosen = scenarios.resolve(scenario, error=DatasetError)
    if chosen.robot.kind != "differential":
        raise DatasetError(
            f"scenario {chosen.name!r}: replaying recorded commands needs robot.kind = "
            f'"differential", got {chosen.robot.kind!r}'
        )
    log_commands(log)
    centre, length, width = log_frame(log)
    ids = np.asarray(log.landmark_ids)
    positions = np.asarray(log.landmark_positions, dtype=np.float64)
    known = np.isfinite(positions).all(axis=1)
    if not known.any():
        raise DatasetError(f"{log.name}: the log has no landmark positions to simulate it with")
    start = _start_pose(log, np.asarray(log.infos["pose"]))
    overrides = {
        "dt": float(log.dt),
        "max_episode_steps": len(log) - 1,
        "field.length": length,
        "field.width": width,
        "field.marked_points": [],
        "field.poles": [],
        "field.landmarks": {
            "ids": ids[known].tolist(),
            "positions": (positions[known] - centre).tolist(),
            "radius": chosen.field.all_landmarks[0].radius,
            "solid": False,
        },
        "robot.start_position": (start[:2] - centre).tolist(),
        "robot.start_heading_deg": float(np.degrees(start[2])),
    }
    loop = chosen.pilot.loop
    if loop is not None:  # unused by a replay, but it must lie inside the field
        half_length = min(loop.half_length, 0.5 * length - LOOP_MARGIN)
        half_width = min(loop.half_width, 0.5 * width - LOOP_MARGIN)
        overrides["pilot.loop.center"] = [0.0, 0.0]
        overrides["pilot.loop.half_length"] = half_length
        overrides["pilot.loop.half_width"] = half_width
        overrides["pilot.loop.corner_radius"] = min(loop.corner_radius, half_length, half_width)
    return chosen.with_overrides(overrides)


def replay(
    scenario: str | os.PathLike[str] | scenarios.Scenario,
    log: Dataset,
    seed: int,
    *,
    overrides: Mapping[str, Any] | None = None,
    progress: bool | None = False,
) -> Dataset:
    """Simulate ``log`` with ``scenario`` (:func:`log_scenario`, then ``overrides``: e.g.
    ``max_episode_steps`` for a prefix) driven by the log's commands; the same seed gives a
    bit-identical dataset. Its ``source`` names the log (``commands_from``, its name, and
    ``arena_centre``: where the simulation's origin lies in the log's frame [m])."""
    chosen = log_scenario(scenario, log)
    if overrides:
        chosen = chosen.with_overrides(overrides)
    commands = log_commands(log)
    centre, _, _ = log_frame(log)
    return record(
        chosen,
        seed,
        progress=progress,
        pilot=lambda env: CommandPilot(commands, chosen.physics.substeps),
        provenance={
            "pilot": "commands",
            "commands_from": str(log.name),
            "arena_centre": centre.tolist(),
        },
    )


def with_log_truth(simulation: Dataset, log: Dataset) -> Dataset:
    """``simulation`` (a :func:`replay` of ``log``) with its true poses left out (NaN) at the
    steps where ``log`` has none (a real log loses its truth where the motion capture lost the
    robot: MRCLAM 6 robot 1 its last 1,281 steps), so that a figure over the steps with a true
    pose covers the same stretch of the run on both (the transfer test)."""
    poses = np.array(simulation.infos["pose"], dtype=np.float64)
    logged = np.asarray(log.infos["pose"], dtype=np.float64)
    steps = min(poses.shape[0], logged.shape[0])
    missing = np.zeros(poses.shape[0], dtype=bool)
    missing[:steps] = ~np.isfinite(logged[:steps]).all(axis=1)
    if not missing.any():
        return simulation
    poses[missing] = np.nan
    arrays = dict(simulation.arrays())
    arrays["infos/pose"] = poses
    return Dataset(
        arrays,
        simulation.metadata,
        origin=f"{simulation.name} on the steps with truth in {log.name}",
        scenario=simulation.scenario,
    )


def _start_pose(log: Dataset, poses: np.ndarray) -> np.ndarray:
    """The log's first true pose (3,), where the replay starts."""
    known = np.flatnonzero(np.isfinite(poses).all(axis=1))
    if known.size == 0:
        raise DatasetError(f"{log.name}: the log has no true pose to start the replay from")
    if known[0] != 0:
        raise DatasetError(
            f"{log.name}: the log's truth starts at step {int(known[0])}, not at the reset "
            "pair; a replay starts at the first pose"
        )
    return poses[0].astype(np.float64)
