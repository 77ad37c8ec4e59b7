"""Importer of the UTIAS Multi-Robot Cooperative Localization and Mapping dataset (MRCLAM;
Leung, Halpern, Barfoot, Liu, IJRR 30(8), 2011): one robot of one MRCLAM directory becomes a
:class:`~slam_env.dataset.Dataset` of kind ``"mrclam"``.

What the importer does (docs/dataset.md has the full account):

- **Timeline.** Steps of ``dt`` seconds (default 0.1 s) from the robot's first odometry record
  ``t0`` to its last; the reset pair is at ``t0``, step k ends at ``t0 + k dt``.
- **Odometry.** The commanded velocities (v, omega, about 67 Hz) become motion through a
  command model measured against Vicon (``mrclam_models``: the robot's lag behind its commands,
  its speed per kind of motion, what it does across gaps in the records), are held until the
  next record and integrated exactly (unicycle arcs) to the step times; the observation's
  ``odometry`` is the motion between consecutive step times in the frame of the earlier one,
  its ``odometry_extra_variance`` the gaps' extra uncertainty. ``actions`` holds the mean
  modelled (v, 0, omega) over each step.
- **Measurements.** Barcodes are mapped to subjects through ``Barcodes.dat``; subjects 1-5
  are robots (their barcodes are excluded and counted), subjects 6-20 landmarks; barcodes that
  match no subject are dropped and reported per barcode in the metadata. A measurement at time
  t belongs to the step k with ``t0 + (k-1) dt < t <= t0 + k dt`` (t = t0: the reset pair);
  K is the largest number of measurements in a step (or ``max_detections``, the overflow
  counted). Signatures are the landmark subject ids (6-20). The camera's range error against
  the bearing (``mrclam_models.RangeBias``) is divided out of every range. Motion compensation
  (default): each measurement's range and bearing, made in the robot frame at its own time t, are
  re-expressed in the robot frame at its step's end, with the motion the integrated commands
  give between t and the step end (as the simulator does between a camera frame and the step
  end); ``motion_compensation=False`` keeps them as recorded. The camera is fixed, so
  ``head_pan`` and ``detection_pan`` are 0.
- **Ground truth.** Vicon poses linearly interpolated to the step times (heading on the
  circle) and to each measurement's own time (``detection_pose``; 0 in empty slots, as the
  env has it); NaN before the first and after the last Vicon sample (robot 1's stops at about
  772 s of 888 s) and inside Vicon gaps longer than ``max_gap``; a ground-truth file without
  a pose in the robot's time range gives ``ground_truth["pose"] = "none"``. Landmark positions from
  ``Landmark_Groundtruth.dat`` (their standard deviations in
  ``extras["landmark_position_std"]``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slam_env.dataset.format import Dataset
from slam_env.dataset.importers.common import (
    GAP_EXTRA,
    DetectionSlots,
    assemble_dataset,
    check_step_length,
    require_import_memory,
)
from slam_env.dataset.importers.kinematics import interpolate_poses
from slam_env.dataset.importers.mrclam_models import (
    CALIBRATED_COMMANDS,
    CALIBRATED_RANGE_BIAS,
    CommandIntegrator,
    CommandModel,
    RangeBias,
)
from slam_env.dataset.importers.tables import LogTable, read_table
from slam_env.errors import DatasetError, LogParseError
from slam_env.se2 import relative_motion

DEFAULT_DT = 0.1
"""[s] Step length: the camera delivers a frame about every 0.24 s, so a step holds at most
one frame's measurements in almost all cases, and a measurement is at most 0.1 s older than
the step end it is reported at (at the robots' 0.086 m/s and at most 0.57 rad/s, 9 mm and
0.057 rad, which the motion compensation takes out)."""
DEFAULT_MAX_GAP = 0.5
"""[s] Longest Vicon gap interpolated across (regular gaps are at most 0.33 s)."""
ROBOT_SUBJECTS = frozenset(range(1, 6))

MEASUREMENT_NOISE = {
    "range_noise": 0.0101,
    "range_bias_noise": 0.107,
    "min_range_noise": 0.0963,
    "bearing_noise": 0.0564,
}
"""``slam-env calibrate`` on MRCLAM 6 imported with the defaults (docs/calibration.md): the
white range noise (1.0% of the range around each landmark's bias), and over 100 detections of a
landmark (the mean number of earlier ones a detection has) the errors they share, 7.4 times
the white range noise and 4.4 times the white bearing noise (0.0128 rad)."""
MOTION_NOISE_AT_DEFAULT_DT = {"motion_noise": 0.456, "turn_noise": 0.426, "drift_noise": 0.677}
"""The same calibration of the odometry over windows of 100 steps of 0.1 s (the mean span since
the last detection is 84 steps), ``noise_reading="std"``; at another ``dt`` the coefficients
scale by sqrt(0.1 s / dt)."""

JCBB_NEW_LANDMARK_PROBABILITY = 0.9999
"""EKF-SLAM's ``jcbb_new_landmark_probability`` on MRCLAM: with ``ambiguity_margin`` 1, the
grid of ``examples/jcbb_grid.py`` on dataset 6, robots 1-5 (docs/estimators.md, "jcbb"), where
it ends every robot's map with at most 1 spurious and 1 missing landmark (the class default
0.99999, which keeps the simulated scenarios' figures, leaves 5 spurious on robot 3)."""

_TIME_TOLERANCE = 1e-9  # [s] a measurement this close to a step end belongs to that step


def import_mrclam(
    directory: str | os.PathLike[str],
    robot: int,
    *,
    dt: float = DEFAULT_DT,
    max_gap: float = DEFAULT_MAX_GAP,
    max_detections: int | None = None,
    motion_compensation: bool = True,
    commands: CommandModel = CALIBRATED_COMMANDS,
    range_bias: RangeBias = CALIBRATED_RANGE_BIAS,
    estimator_defaults: Mapping[str, Mapping[str, Any]] | None = None,
) -> Dataset:
    """Import robot ``robot`` (1-5) of the MRCLAM directory ``directory``.

    Args:
        directory: holds ``Barcodes.dat``, ``Landmark_Groundtruth.dat`` and
            ``Robot<N>_{Odometry,Measurement,Groundtruth}.dat``.
        robot: the robot number N.
        dt: [s] step length, > 0.
        max_gap: [s] Vicon gaps longer than this are not interpolated across (NaN truth).
        max_detections: cap on detection slots per step (None: as many as the busiest step
            needs); measurements beyond it are dropped and counted as ``overflow``.
        motion_compensation: re-express each measurement in the robot frame at the end of
            its step (the commanded motion since the measurement compensated); False: as
            recorded, in the robot frame at the measurement's own time.
        commands: how the logged commands become motion (the lag, the gaps in the records);
            ``mrclam_models.RAW_COMMANDS`` integrates them as logged.
        range_bias: the camera's range error against the bearing, taken out of every range;
            ``mrclam_models.NO_RANGE_BIAS`` keeps the ranges as recorded.
        estimator_defaults: the dataset's ``estimator_defaults`` (``[estimators.<name>]``
            tables, e.g. of ``slam-env calibrate``), instead of :func:`estimator_defaults`.

    Raises:
        DatasetError: a missing file or a bad argument; LogParseError (file, line) for a
            malformed or inconsistent line.
    """
    root = Path(directory)
    if not root.is_dir():
        raise DatasetError(f"{root}: not a directory (expected an MRCLAM dataset directory)")
    if isinstance(robot, bool) or not isinstance(robot, int | np.integer) or robot < 1:
        raise DatasetError(f"robot: expected a robot number 1-5, got {robot!r}")
    dt = check_step_length(dt)
    max_gap = check_step_length(max_gap, "max_gap")
    if max_detections is not None and (
        isinstance(max_detections, bool)
        or not isinstance(max_detections, int)
        or max_detections < 1
    ):
        raise DatasetError(
            f"max_detections: expected None or an integer >= 1, got {max_detections!r}"
        )
    if not isinstance(motion_compensation, bool):
        raise DatasetError(
            f"motion_compensation: expected True or False, got {motion_compensation!r}"
        )
    if not isinstance(commands, CommandModel):
        raise DatasetError(f"commands: expected a CommandModel, got {commands!r}")
    if not isinstance(range_bias, RangeBias):
        raise DatasetError(f"range_bias: expected a RangeBias, got {range_bias!r}")

    barcodes = read_table(root / "Barcodes.dat", ("subject", "barcode"), (0, 1))
    subject_of_barcode, landmark_subjects = _read_barcodes(barcodes)
    if int(robot) not in ROBOT_SUBJECTS or int(robot) not in subject_of_barcode.values():
        raise DatasetError(
            f"robot: expected a robot number 1-5 listed in {barcodes.path}, got {robot}"
        )
    landmark_table = read_table(
        root / "Landmark_Groundtruth.dat", ("subject", "x", "y", "x std", "y std"), (0,)
    )
    positions, position_std = _read_landmarks(landmark_table, landmark_subjects)
    odometry = read_table(root / f"Robot{robot}_Odometry.dat", ("time", "v", "omega"))
    measurements = read_table(
        root / f"Robot{robot}_Measurement.dat", ("time", "barcode", "range", "bearing"), (1,)
    )
    truth = read_table(root / f"Robot{robot}_Groundtruth.dat", ("time", "x", "y", "theta"))
    for table in (odometry, measurements, truth):
        table.check_non_decreasing(0, "time")
    if odometry.values.shape[0] < 2:
        raise LogParseError(odometry.path, None, "needs at least two odometry records")
    negative = np.flatnonzero(measurements.column(2) < 0)
    if negative.size:
        raise measurements.fail(int(negative[0]), "range is negative")

    start = odometry.values[0, 0]
    command_times = odometry.column(0) - start
    motion_steps = int(np.floor(command_times[-1] / dt + _TIME_TOLERANCE))
    what = f"robot {robot} of {root} at dt = {dt:g} s"
    require_import_memory(motion_steps + 1, max_detections or 1, what)
    step_times = np.arange(motion_steps + 1) * dt
    integrator = CommandIntegrator(command_times, odometry.column(1), odometry.column(2), commands)
    motion = integrator.motion(step_times)
    command_poses = motion.poses
    actions = np.full((step_times.shape[0], 3), np.nan)
    actions[1:, 0] = np.diff(motion.travelled) / dt
    actions[1:, 1] = 0.0
    actions[1:, 2] = np.diff(command_poses[:, 2]) / dt

    truth_times = truth.column(0) - start
    true_poses = interpolate_poses(truth_times, truth.values[:, 1:4], step_times, max_gap)

    binned = _bin_measurements(
        measurements, subject_of_barcode, landmark_subjects, start, dt, motion_steps
    )
    width = int(binned["slots"].max() + 1) if binned["slots"].size else 0
    overflow = 0
    if max_detections is not None:
        kept = binned["slots"] < max_detections
        overflow = int(np.count_nonzero(~kept))
        binned = {key: value[kept] for key, value in binned.items() if key != "counts"} | {
            "counts": binned["counts"]
        }
        width = max_detections
    require_import_memory(motion_steps + 1, width, what)
    slots = DetectionSlots(step_times.shape[0], width, binned["steps"], binned["slots"])
    ranges = range_bias.correct(binned["range"], binned["bearing"])
    bearings = binned["bearing"]
    if motion_compensation:
        # Measurements at their step's end stay as they are (bit for bit).
        early = binned["time"] < step_times[binned["steps"]]
        measured_from = integrator.poses(binned["time"][early])
        ranges, bearings = ranges.copy(), bearings.copy()
        ranges[early], bearings[early] = compensate_motion(
            ranges[early], bearings[early], measured_from, command_poses[binned["steps"][early]]
        )

    has_truth = np.isfinite(true_poses).all(axis=1)
    counts = binned["counts"] | {"overflow": overflow, "imported": int(binned["steps"].shape[0])}
    source = {
        "importer": "mrclam",
        "dataset": "UTIAS Multi-Robot Cooperative Localization and Mapping (MRCLAM)",
        "citation": "K. Y. K. Leung, Y. Halpern, T. D. Barfoot, H. H. T. Liu, IJRR 30(8), 2011",
        "directory": str(root),
        "robot": int(robot),
        "start_time_unix": float(start),
        "dt": dt,
        "max_gap": float(max_gap),
        "max_detections": max_detections,
        "motion_compensation": motion_compensation,
        "commands": commands.describe(),
        "range_bias": range_bias.describe(),
        "gaps": gap_statistics(integrator.gap_intervals, motion.gap, float(command_times[-1])),
        "odometry_records": int(odometry.values.shape[0]),
        "ground_truth_records": int(truth.values.shape[0]),
        "ground_truth_time_range": [float(truth_times[0]), float(truth_times[-1])]
        if truth_times.size
        else None,
        "steps_with_ground_truth": int(np.count_nonzero(has_truth)),
        "measurements": counts,
        "signatures": "landmark subject ids of Barcodes.dat",
        "files": {
            table.path.name: {"sha256": table.sha256, "records": int(table.values.shape[0])}
            for table in (barcodes, landmark_table, odometry, measurements, truth)
        },
    }
    return assemble_dataset(
        kind="mrclam",
        name=f"MRCLAM {root.name} robot {robot}",
        slots=slots,
        ranges=ranges,
        bearings=bearings,
        signatures=binned["subject"],
        detection_poses=interpolate_poses(
            truth_times, truth.values[:, 1:4], binned["time"], max_gap
        ),
        detection_pans=np.zeros(binned["time"].shape),
        odometry=relative_motion(command_poses),
        odometry_extra_variance=motion.extra_variance,
        head_pan=np.zeros((step_times.shape[0], 1)),
        poses=true_poses,
        times=step_times,
        markers=np.full(step_times.shape[0], -1, dtype=np.int64),
        actions=actions,
        landmark_ids=np.asarray(sorted(landmark_subjects), dtype=np.int64),
        landmark_positions=positions,
        dt=dt,
        ground_truth={
            # an empty or out-of-range Vicon file leaves no true pose to speak of
            "pose": "dense" if has_truth.any() else "none",
            "heading": bool(has_truth.any()),
            "landmarks": True,
            "detection_pose": bool(has_truth.any()),
            "time": "recorded",
        },
        estimator_defaults=defaults_for(dt)
        if estimator_defaults is None
        else {name: dict(table) for name, table in estimator_defaults.items()},
        source=source,
        extras={
            "measurement_time": slots.spread(binned["time"], np.nan),
            GAP_EXTRA: motion.gap,
            "landmark_position_std": position_std,
        },
        dropped_detections=overflow,
    )


def compensate_motion(
    ranges: np.ndarray, bearings: np.ndarray, seen_from: np.ndarray, reported_at: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Range-bearing measurements moved from the robot frame they were made in to another.

    Args:
        ranges, bearings: (N,) measured in the robot frame at the poses ``seen_from`` (N, 3).
        reported_at: (N, 3) the poses to express them at, in the same frame as ``seen_from``
            (here both from the integrated commands).

    Returns:
        (ranges (N,), bearings (N,)) of the same points seen from ``reported_at`` (bearings
        not wrapped).
    """
    x, y, theta = seen_from.T
    cos, sin = np.cos(theta), np.sin(theta)
    moved_x, moved_y = reported_at[:, 0] - x, reported_at[:, 1] - y
    # The motion in the measurement's robot frame, then the point relative to the new pose.
    forward = cos * moved_x + sin * moved_y
    left = -sin * moved_x + cos * moved_y
    seen_x = ranges * np.cos(bearings) - forward
    seen_y = ranges * np.sin(bearings) - left
    return np.hypot(seen_x, seen_y), np.arctan2(seen_y, seen_x) - (reported_at[:, 2] - theta)


def gap_statistics(intervals: np.ndarray, gap: np.ndarray, duration: float) -> dict[str, Any]:
    """The gaps in the odometry records, for ``source.gaps``.

    Args:
        intervals: (G,) the durations [s] of the gaps (record intervals longer than the
            command model's ``gap_interval``).
        gap: (T, 3) per step the held command's distance [m], turn [rad] and seconds in gaps.
        duration: [s] from the first odometry record to the last.
    """
    return {
        "count": int(intervals.size),
        "seconds": float(intervals.sum()),
        "fraction_of_time": float(intervals.sum() / duration) if duration > 0 else 0.0,
        "longest": float(intervals.max(initial=0.0)),
        "median": float(np.median(intervals)) if intervals.size else 0.0,
        "steps_with_gap": int(np.count_nonzero(gap[:, 2] > _TIME_TOLERANCE)),
        "held_distance": float(np.abs(gap[:, 0]).sum()),
        "held_turn": float(np.abs(gap[:, 1]).sum()),
    }


def defaults_for(dt: float) -> dict[str, dict[str, Any]]:
    """Parameters of the built-in filters suited to MRCLAM's own noise (not the AIBO's) at step
    length ``dt`` [s]: MEASUREMENT_NOISE and MOTION_NOISE_AT_DEFAULT_DT rescaled, and EKF-SLAM's
    JCBB_NEW_LANDMARK_PROBABILITY (the factor graphs read the EKF's table,
    ``experiments.parameters.data_defaults``)."""
    scale = math.sqrt(DEFAULT_DT / dt)
    motion = {name: value * scale for name, value in MOTION_NOISE_AT_DEFAULT_DT.items()}
    motion |= {"motion_model": "odometry", "noise_reading": "std"}
    slam = motion | MEASUREMENT_NOISE
    return {
        "dead_reckoning": motion,
        "ekf": slam | {"jcbb_new_landmark_probability": JCBB_NEW_LANDMARK_PROBABILITY},
        "fastslam1": dict(slam),
        "fastslam2": dict(slam),
    }


def _read_barcodes(table: LogTable) -> tuple[dict[int, int], list[int]]:
    """barcode -> subject, and the landmark subjects (sorted)."""
    subjects = table.column(0).astype(np.int64)
    codes = table.column(1).astype(np.int64)
    for values, name in ((subjects, "subject"), (codes, "barcode")):
        _, first, counts = np.unique(values, return_index=True, return_counts=True)
        if (counts > 1).any():
            duplicate = np.flatnonzero(values == values[first[counts > 1][0]])[1]
            raise table.fail(int(duplicate), f"{name} {values[duplicate]} is listed twice")
    if (subjects < 1).any():
        raise table.fail(int(np.flatnonzero(subjects < 1)[0]), "subjects are numbered from 1")
    landmarks = sorted(int(s) for s in subjects if s not in ROBOT_SUBJECTS)
    return dict(zip(codes.tolist(), subjects.tolist(), strict=True)), landmarks


def _read_landmarks(table: LogTable, subjects: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) positions and (n, 2) standard deviations in the order of ``subjects``, NaN for
    a landmark the file does not list."""
    index = {subject: i for i, subject in enumerate(subjects)}
    positions = np.full((len(subjects), 2), np.nan)
    std = np.full((len(subjects), 2), np.nan)
    seen: set[int] = set()
    for row, subject in enumerate(table.column(0).astype(np.int64).tolist()):
        if subject not in index:
            raise table.fail(row, f"subject {subject} is not a landmark of Barcodes.dat")
        if subject in seen:
            raise table.fail(row, f"subject {subject} is listed twice")
        seen.add(subject)
        positions[index[subject]] = table.values[row, 1:3]
        std[index[subject]] = table.values[row, 3:5]
    return positions, std


def _bin_measurements(
    table: LogTable,
    subject_of_barcode: dict[int, int],
    landmark_subjects: list[int],
    start: float,
    dt: float,
    motion_steps: int,
) -> dict[str, Any]:
    """The landmark measurements with their step and slot, and the counts of the rest."""
    times = table.column(0) - start
    codes = table.column(1).astype(np.int64)
    lookup = np.full(max(subject_of_barcode, default=0) + 1, -1, dtype=np.int64)
    lookup[list(subject_of_barcode)] = list(subject_of_barcode.values())
    in_table = (codes >= 0) & (codes < lookup.shape[0])
    subjects = np.where(in_table, lookup[np.clip(codes, 0, lookup.shape[0] - 1)], -1)
    is_landmark = np.isin(subjects, landmark_subjects)
    is_robot = np.isin(subjects, list(ROBOT_SUBJECTS))
    unknown = subjects == -1
    steps = np.ceil(times / dt - _TIME_TOLERANCE).astype(np.int64)
    before = is_landmark & (times < 0)
    after = is_landmark & (steps > motion_steps)
    keep = is_landmark & ~before & ~after

    def per_barcode(mask: np.ndarray) -> dict[str, int]:
        values, counts = np.unique(codes[mask], return_counts=True)
        return {str(v): int(c) for v, c in zip(values.tolist(), counts.tolist(), strict=True)}

    steps = steps[keep]
    # Measurements are in time order, so each step's are contiguous: slot = rank in its step.
    first = np.searchsorted(steps, steps, side="left")
    return {
        "steps": steps,
        "slots": np.arange(steps.shape[0]) - first,
        "time": times[keep],
        "subject": subjects[keep],
        "range": table.column(2)[keep],
        "bearing": table.column(3)[keep],
        "counts": {
            "total": int(codes.shape[0]),
            "landmark": int(np.count_nonzero(is_landmark)),
            "robot_barcodes": per_barcode(is_robot),
            "robot_barcodes_total": int(np.count_nonzero(is_robot)),
            "unknown_barcodes": per_barcode(unknown),
            "unknown_barcodes_total": int(np.count_nonzero(unknown)),
            "before_start": int(np.count_nonzero(before)),
            "after_end": int(np.count_nonzero(after)),
        },
    }
