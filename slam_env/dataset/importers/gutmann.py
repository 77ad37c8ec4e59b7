"""Importer of the Gutmann AIBO log (``dlog.dat`` and its ``dlog_*mark.dat`` cuts; Gutmann &
Fox, IROS 2002), the thesis' real dataset, as a :class:`~slam_env.dataset.Dataset` of kind
``"gutmann"``.

The format (as the UvA course reader reads it; no original file is available here):

- ``obs: <n> <x_mm> <y_mm> <theta_deg> <k> (<c1>:<c2> <dist_mm> <bearing_deg>) ...`` one line
  per motion step: a frame number n (no two lines share one), the cumulative odometry pose,
  and k detections, each the colour codes of the pole's two bands (0 green, 1 magenta,
  2 yellow, 3 blue), the distance and the bearing in the robot frame (the head angle already
  accounted for);
- ``mark ...`` when the operator touched the robot's head at a marked point.

Blank lines and comment lines (``#`` or ``%``) are skipped; any other line raises
:class:`~slam_env.errors.LogParseError` with the file and line number.

Conversions: mm -> m, degrees -> radians (bearings wrapped to (-pi, pi]); the cumulative
odometry becomes per-step odometry in the previous pose's frame; a colour pair that names no
pole is kept as an unidentified detection (signature -1) and counted.

Which pole a colour pair names is uncertain: the reader's landmark table (docs/field.md) does
not follow one band order (read as top:bottom it puts magenta on top of the middle pole of the
y = -1 side but at the bottom of the outer ones, while on the field the pink band is on the
same level along a side), and the sources differ on which side is which. ``mapping`` chooses
the reading, always giving the ``gutmann`` scenario's pole ids:

- ``"reader"`` (default): the pole at the position the reader's table gives the pair;
- ``"reader_flipped"``: the pole at that position mirrored in y;
- ``"colours"``: the pole whose (top, bottom) band colours are (c1, c2).

The log has no timestamps: ``time`` is the step index times the scenario's ``dt`` (nominal);
no head angles: ``head_pan`` and the detections' ``detection_pan`` are NaN. The only ground
truth is the marked points: at a marked step ``pose`` is the point's (x, y) with heading NaN,
NaN everywhere else; ``detection_pose`` is NaN in every occupied slot (0 in empty slots, as
the env has it).

A ``mark`` line does not say which point was reached; the i-th mark is taken to be the point
``mark_sequence[i % len(mark_sequence)]`` (indices into the scenario's ``field.marked_points``;
default: the scenario pilot's waypoint route, the figure-eight order the simulator walks, or
the points in their listed order where the pilot has no waypoint route). A mark belongs to
the step of the ``obs:`` line before it (the first step if none precedes it); a mark repeated
with no ``obs:`` line in between is counted once.
"""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import scenarios
from slam_env.dataset.format import Dataset
from slam_env.dataset.importers.common import DetectionSlots, assemble_dataset, check_step_length
from slam_env.errors import DatasetError, LogParseError
from slam_env.field import COLOR_CODES
from slam_env.files import read_input
from slam_env.se2 import relative_motion, wrap_angles

COLORS_BY_CODE = {code: color for color, code in COLOR_CODES.items()}
"""Colour code in the log -> band colour (0 green, 1 magenta, 2 yellow, 3 blue)."""
READER_LANDMARKS: dict[tuple[int, int], tuple[float, float]] = {
    (3, 1): (-1.5, -1.0),  # cyan:magenta
    (1, 3): (-1.5, 1.0),  # magenta:cyan
    (1, 0): (0.0, -1.0),  # magenta:green
    (0, 1): (0.0, 1.0),  # green:magenta
    (2, 1): (1.5, -1.0),  # yellow:magenta
    (1, 2): (1.5, 1.0),  # magenta:yellow
}
"""Colour pair (c1, c2) -> pole position [m] as the UvA course reader has it (its band order
and y sign are uncertain; see ``mapping``)."""
MAPPINGS = ("reader", "reader_flipped", "colours")
POSITION_TOLERANCE = 0.01  # [m] a reader position must match a scenario pole this closely

_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_OBS = re.compile(
    rf"obs:\s*(?P<n>[+-]?\d+)\s+(?P<x>{_NUMBER})\s+(?P<y>{_NUMBER})\s+(?P<theta>{_NUMBER})"
    rf"\s+(?P<k>\d+)(?P<groups>.*)"
)
_GROUP = re.compile(rf"\s*\(\s*(\d+)\s*:\s*(\d+)\s+({_NUMBER})\s+({_NUMBER})\s*\)")


def import_gutmann(
    path: str | os.PathLike[str],
    *,
    scenario: str | os.PathLike[str] | scenarios.Scenario = "gutmann",
    mark_sequence: Sequence[int] | None = None,
    mapping: str = "reader",
    dt: float | None = None,
) -> Dataset:
    """Import a Gutmann AIBO log.

    Args:
        path: the log file.
        scenario: the scenario (name, path or ``scenarios.Scenario``) whose field the log was
            recorded on; its poles give the signatures, its marked points the ground truth.
        mark_sequence: indices into ``field.marked_points``, the order in which the marks
            visit them (cycled); default: the scenario pilot's waypoint route.
        mapping: how a colour pair names a pole: ``"reader"``, ``"reader_flipped"`` or
            ``"colours"`` (module docstring).
        dt: [s] nominal step length (default: the scenario's ``dt``).

    Raises:
        LogParseError: a malformed line (file and line number), or a log without ``obs:``.
        DatasetError: the file is missing, or an argument does not fit the scenario.
    """
    log = Path(path)
    field_scenario = scenarios.resolve(scenario, error=DatasetError)
    field = field_scenario.field
    step_length = check_step_length(field_scenario.dt if dt is None else dt)
    points = np.asarray(field.marked_points, dtype=np.float64).reshape(-1, 2)
    if mark_sequence is not None:
        sequence = list(mark_sequence)
    elif field_scenario.pilot.waypoints is not None:
        sequence = list(field_scenario.pilot.waypoints.route)
    else:
        sequence = list(range(points.shape[0]))
    if not sequence or any(
        isinstance(i, bool) or not isinstance(i, int | np.integer) or not 0 <= i < len(points)
        for i in sequence
    ):
        raise DatasetError(
            f"mark_sequence: expected indices 0..{len(points) - 1} of the scenario's "
            f"{len(points)} marked points, got {sequence!r}"
        )
    signature_of = _signatures(field.poles, mapping)

    data = read_input(log, "log file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise LogParseError(log, data.count(b"\n", 0, error.start) + 1, "not text") from None
    parsed = _parse(log, text)
    if not parsed["frames"]:
        raise LogParseError(log, None, "no 'obs:' lines: not a Gutmann AIBO log")

    steps = len(parsed["frames"])
    detections = [detection for frame in parsed["detections"] for detection in frame]
    slots = DetectionSlots.in_order([len(frame) for frame in parsed["detections"]])
    signatures = np.array([signature_of.get(pair, -1) for pair, _, _ in detections], np.int64)
    unidentified: dict[str, int] = {}
    for (pair, _, _), signature in zip(detections, signatures, strict=True):
        if signature < 0:
            key = f"{pair[0]}:{pair[1]}"
            unidentified[key] = unidentified.get(key, 0) + 1

    cumulative = np.asarray(parsed["poses"])
    odometry_poses = np.column_stack((cumulative[:, :2], np.unwrap(cumulative[:, 2])))
    poses = np.full((steps, 3), np.nan)
    markers = np.full(steps, -1, dtype=np.int64)
    for ordinal, mark_step in enumerate(parsed["marks"]):
        point = sequence[ordinal % len(sequence)]
        markers[mark_step] = point
        poses[mark_step, :2] = points[point]

    ids = np.asarray(sorted(p.id for p in field.poles), dtype=np.int64)
    position_of = {p.id: p.position for p in field.poles}
    source = {
        "importer": "gutmann",
        "dataset": "Gutmann AIBO log (Gutmann & Fox, IROS 2002)",
        "file": {"name": log.name, "sha256": hashlib.sha256(data).hexdigest()},
        "lines": parsed["lines"],
        "obs_lines": steps,
        "detections": len(detections),
        "unidentified_colour_pairs": unidentified,
        "marks": len(parsed["marks"]),
        "repeated_marks": parsed["repeated_marks"],
        "mark_sequence": sequence,
        "mapping": mapping,
        "colour_codes": {str(code): name for code, name in COLORS_BY_CODE.items()},
        "pole_of_colour_pair": {f"{a}:{b}": s for (a, b), s in sorted(signature_of.items())},
        "scenario": field_scenario.name,
    }
    return assemble_dataset(
        kind="gutmann",
        name=f"Gutmann AIBO log {log.name}",
        slots=slots,
        ranges=[distance for _, distance, _ in detections],
        bearings=[bearing for _, _, bearing in detections],
        signatures=signatures,
        detection_poses=np.full((len(detections), 3), np.nan),
        detection_pans=np.full(len(detections), np.nan),
        odometry=relative_motion(odometry_poses),
        head_pan=np.full((steps, 1), np.nan),
        poses=poses,
        times=np.arange(steps) * step_length,
        markers=markers,
        actions=np.full((steps, 3), np.nan),
        landmark_ids=ids,
        landmark_positions=np.asarray([position_of[i] for i in ids.tolist()], dtype=np.float64),
        dt=step_length,
        ground_truth={
            "pose": "sparse",
            "heading": False,
            "landmarks": True,
            "detection_pose": False,
            "time": "nominal",
        },
        scenario=field_scenario,
        estimator_defaults=field_scenario.estimators,
        source=source,
        extras={
            "frame": np.asarray(parsed["frames"], dtype=np.int64),
            "odometry_pose": np.column_stack((cumulative[:, :2], wrap_angles(cumulative[:, 2]))),
        },
    )


def _signatures(poles: Sequence[scenarios.Pole], mapping: str) -> dict[tuple[int, int], int]:
    """Colour pair -> pole id under ``mapping`` (see the module docstring)."""
    if mapping not in MAPPINGS:
        raise DatasetError(f"mapping: expected one of {', '.join(MAPPINGS)}, got {mapping!r}")
    if mapping == "colours":
        return {
            tuple(COLOR_CODES[color] for color in p.colors): int(p.id)
            for p in poles
            if p.colors is not None  # an uncoloured landmark has no colour pair
        }
    positions = np.asarray([p.position for p in poles], dtype=np.float64).reshape(-1, 2)
    result = {}
    for pair, (x, y) in READER_LANDMARKS.items():
        target = np.array([x, -y if mapping == "reader_flipped" else y])
        distance = np.hypot(*(positions - target).T) if len(poles) else np.array([np.inf])
        nearest = int(np.argmin(distance))
        if distance[nearest] > POSITION_TOLERANCE:
            raise DatasetError(
                f"the scenario has no pole at ({target[0]:g}, {target[1]:g}) m, where the "
                f"Gutmann log's landmark table puts colour pair {pair[0]}:{pair[1]}"
            )
        result[pair] = int(poles[nearest].id)
    return result


def _parse(log: Path, text: str) -> dict[str, Any]:
    frames: list[int] = []
    poses: list[tuple[float, float, float]] = []
    detections: list[list[tuple[tuple[int, int], float, float]]] = []
    marks: list[int] = []
    repeated = 0
    frame_lines: dict[int, int] = {}  # frame number -> the line that gave it
    lines = text.split("\n")
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith(("#", "%")):
            continue
        if line == "mark" or line.startswith(("mark ", "mark\t")):
            step = max(len(frames) - 1, 0)
            if marks and marks[-1] == step:
                repeated += 1
            else:
                marks.append(step)
            continue
        match = _OBS.fullmatch(line)
        if match is None:
            if line.startswith("obs:"):
                raise LogParseError(
                    log,
                    number,
                    "malformed 'obs:' line: expected 'obs: <n> <x_mm> <y_mm> <theta_deg> <k>' "
                    f"then k groups '(<c1>:<c2> <dist_mm> <bearing_deg>)', got {line!r}",
                )
            raise LogParseError(
                log,
                number,
                f"expected an 'obs: ...' or 'mark' line, a comment or a blank line, got {line!r}",
            )
        frame = int(match["n"])
        if frame in frame_lines:
            raise LogParseError(
                log,
                number,
                f"frame number {frame} repeats that of line {frame_lines[frame]}: each 'obs:' "
                "line is a frame of its own",
            )
        frame_lines[frame] = number
        pose = _finite(log, number, ("x", "y", "theta"), (match["x"], match["y"], match["theta"]))
        frames.append(frame)
        poses.append((pose[0] / 1000.0, pose[1] / 1000.0, np.radians(pose[2])))
        detections.append(_groups(log, number, int(match["k"]), match["groups"]))
    return {
        "frames": frames,
        "poses": poses,
        "detections": detections,
        "marks": marks,
        "repeated_marks": repeated,
        "lines": len(lines) - (1 if text.endswith("\n") else 0),
    }


def _groups(
    log: Path, number: int, count: int, text: str
) -> list[tuple[tuple[int, int], float, float]]:
    groups = []
    position = 0
    while position < len(text.rstrip()):
        match = _GROUP.match(text, position)
        if match is None:
            raise LogParseError(
                log,
                number,
                f"detection group {len(groups) + 1}: expected '(<c1>:<c2> <dist_mm> "
                f"<bearing_deg>)', got {text[position:].strip()!r}",
            )
        c1, c2 = int(match[1]), int(match[2])
        for code in (c1, c2):
            if code not in COLORS_BY_CODE:
                raise LogParseError(
                    log,
                    number,
                    f"detection group {len(groups) + 1}: colour code {code} is not one of "
                    + ", ".join(f"{c} {name}" for c, name in COLORS_BY_CODE.items()),
                )
        where = f"detection group {len(groups) + 1} "
        distance_mm, bearing_deg = _finite(
            log, number, (where + "distance", where + "bearing"), (match[3], match[4])
        )
        distance = distance_mm / 1000.0
        if distance < 0:
            raise LogParseError(
                log,
                number,
                f"detection group {len(groups) + 1}: distance {match[3]} mm is negative",
            )
        groups.append(((c1, c2), distance, np.radians(bearing_deg)))
        position = match.end()
    if len(groups) != count:
        raise LogParseError(
            log, number, f"the line announces k={count} detections but holds {len(groups)}"
        )
    return groups


def _finite(log: Path, number: int, names: Sequence[str], texts: Sequence[str]) -> list[float]:
    values = [float(text) for text in texts]
    for name, text, value in zip(names, texts, values, strict=True):
        if not np.isfinite(value):
            raise LogParseError(log, number, f"{name} {text} is not a finite number")
    return values
