"""Rerun logging of everything: the field, what the robot truly did, what it saw and what every
estimator believed, on the shared timelines ``step`` (sequence) and ``sim_time`` (duration).

The only module of the project that imports rerun. Entity tree (field frame, metres):

====================================================  ======================================
``field/boundary``, ``field/lines``                   field outline and centre line (static)
``field/poles/bottom``, ``field/poles/top``           the poles' two colour bands, labelled
``field/marked_points``                               the marked points of the route (static)
``field/truth/{body,head,fov,trail}``                 true pose, head direction, camera cone
``field/observations/rays``                           detections: correct, misidentified,
                                                      unidentified (colours :data:`RAY_COLORS`)
``field/dead_reckoning/{pose,trail}``                 odometry integrated from the first pose
``field/estimators/<name>/{pose,covariance,trail}``   an estimator's pose, 2-sigma ellipse
``field/estimators/<name>/{particles,landmarks,       particles (radius by weight), landmark
landmark_covariances}``                               estimates and their 2-sigma ellipses
``errors/{position,heading,landmarks,nees}/<name>``   time series, one line per estimator
``events``, ``events/<name>``                         marked points reached, resampling, gate
                                                      rejections, new landmarks (text log)
====================================================  ======================================

Estimates live in the estimator's map frame (the robot's pose at reset); they are drawn in the
field frame through the same transform the evaluation uses, so the drawing and the error plots
agree. Finished runs are sent as whole columns (``rr.send_columns``); the live
:class:`RerunLogger` sends the same columns one row at a time.

Two ways in:

- :class:`RerunLogger`, a Gymnasium wrapper that logs any env loop (and, optionally, drives
  estimators alongside it);
- the CLI convention of Rerun's examples: :func:`add_rerun_args` on a parser
  (``--save FILE.rrd``, ``--spawn``, ``--connect``, ``--serve``, ...) and :func:`rerun_session`
  around the work, which does nothing at all when no Rerun flag was given. Inside it,
  :func:`log_dataset`, :func:`log_history` and :func:`log_runs` log finished work.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import re
import sys
import zlib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from estimators import Measurements
from slam_env import files
from slam_env.cli.arguments import add_rerun_args as add_rerun_args  # viz.add_rerun_args
from slam_env.cli.arguments import rerun_requested
from slam_env.errors import VizError
from slam_env.evaluation import GroundTruth, chi2_band, evaluate, pose_nees, strided_particles
from slam_env.field import COLOR_RGB, FieldGeometry
from slam_env.se2 import (
    apply_to_poses,
    apply_to_positions,
    integrate_odometry,
    inverse_of_pose,
    rotation,
    wrap_angles,
)

APPLICATION_ID = "slam_env"
SIGMA_SCALE = 2.0
"""Covariance ellipses are drawn at Mahalanobis distance 2 (2 sigma along each principal axis)."""

STEP = "step"
SIM_TIME = "sim_time"

POLE_COLORS: dict[str, tuple[int, int, int]] = {
    **COLOR_RGB,
    "pink": COLOR_RGB["magenta"],
    **dict.fromkeys(("skyblue", "sky-blue", "sky_blue", "cyan"), COLOR_RGB["blue"]),
}
"""Display colours of the poles' band names (``slam_env.field.COLOR_RGB``, and common other
names of those colours for layouts made by hand)."""

RAY_COLORS = {
    "correct": (100, 200, 100),
    "misidentified": (255, 0, 0),
    "unidentified": (150, 150, 150),
    "unverified": (190, 150, 0),
}
"""Observation rays: signature equals the true one, differs from it, is -1, or the truth is
unknown (real logs)."""

ESTIMATOR_COLORS = {
    "ekf": (255, 140, 0),
    "fastslam1": (220, 50, 90),
    "fastslam2": (150, 100, 255),
    "dead_reckoning": (100, 100, 100),
}
_OTHER_ESTIMATOR_COLORS = ((0, 170, 120), (190, 120, 60), (130, 130, 0), (255, 110, 150))
TRUTH_COLOR = (0, 150, 170)
DEAD_RECKONING_COLOR = (130, 130, 130)
FIELD_COLOR = (185, 185, 185)
"""All colours read on the viewer's dark and light themes alike."""

_ELLIPSE_POINTS = 25
_CONE_ARC_POINTS = 9
_PARTICLE_RADIUS = (0.006, 0.03)  # [m] lightest and heaviest particle of a step
_ROBOT_BODY = (0.30, 0.15)  # [m] body length and width where no scenario says (ERS-210)
_HEAD_ARROW = 0.25  # [m]
_DEFAULT_FOV = np.deg2rad(57.6)  # ERS-210 camera, horizontal (DESIGN.md)
_DEFAULT_REACH = 1.0  # [m] drawn length of the camera cone where no range limit is known


def estimator_color(name: str) -> tuple[int, int, int]:
    """The colour an estimator is drawn in, the same in every recording."""
    if name in ESTIMATOR_COLORS:
        return ESTIMATOR_COLORS[name]
    return _OTHER_ESTIMATOR_COLORS[zlib.crc32(name.encode()) % len(_OTHER_ESTIMATOR_COLORS)]


# --------------------------------------------------------------------------------------------
# Geometry (pure numpy)


def covariance_ellipses(
    means: np.ndarray,
    covariances: np.ndarray,
    *,
    scale: float = SIGMA_SCALE,
    points: int = _ELLIPSE_POINTS,
) -> np.ndarray:
    """Closed outlines of the ``scale``-sigma ellipses of 2-D Gaussians, rotated with their
    principal axes (Rerun's ``Ellipses2D`` is axis-aligned, hence line strips).

    Args:
        means: (N, 2) centres [m].
        covariances: (N, 2, 2) covariances [m^2]; symmetrised, negative eigenvalues clipped.
        scale: Mahalanobis radius of the outline.
        points: points per outline; the last equals the first.

    Returns:
        (N, points, 2) outline points ``p`` with ``(p - m)^T Sigma^-1 (p - m) = scale^2``.
    """
    means = np.asarray(means, dtype=np.float64)
    covariances = np.asarray(covariances, dtype=np.float64)
    a, c = covariances[:, 0, 0], covariances[:, 1, 1]
    b = 0.5 * (covariances[:, 0, 1] + covariances[:, 1, 0])
    # Closed-form eigen-decomposition of the symmetric 2x2 matrices (much faster than eigh).
    mid, radius = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    major = scale * np.sqrt(np.clip(mid + radius, 0.0, None))
    minor = scale * np.sqrt(np.clip(mid - radius, 0.0, None))
    tilt = 0.5 * np.arctan2(2.0 * b, a - c)
    cos, sin = np.cos(tilt), np.sin(tilt)
    # Columns: the principal axes scaled to the semi-axes, so that axes @ unit circle = outline.
    axes = np.stack(
        [np.stack([cos * major, -sin * minor], axis=-1), np.stack([sin * major, cos * minor], -1)],
        axis=-2,
    )
    angles = np.linspace(0.0, 2.0 * np.pi, points)
    circle = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    return means[:, None, :] + circle @ np.swapaxes(axes, -1, -2)


def robot_outlines(poses: np.ndarray, length: float, width: float) -> np.ndarray:
    """(T, 6, 2) the robot's body as a closed strip pointed at the front, for poses (T, 3)."""
    half_length, half_width = 0.5 * length, 0.5 * width
    body = np.array(
        [
            [-half_length, half_width],
            [half_length, half_width],
            [half_length + half_width, 0.0],
            [half_length, -half_width],
            [-half_length, -half_width],
            [-half_length, half_width],
        ]
    )
    return _place(body[None], poses[:, None, :2], poses[:, 2])


def fov_cones(
    positions: np.ndarray, directions: np.ndarray, field_of_view: float, reach: float
) -> np.ndarray:
    """(T, arc + 2, 2) the camera's field of view as a closed strip: apex, arc, apex.

    Args:
        positions: (T, 2) apex [m]; directions: (T,) viewing direction [rad], field frame.
    """
    offsets = np.linspace(-0.5 * field_of_view, 0.5 * field_of_view, _CONE_ARC_POINTS)
    angles = directions[:, None] + offsets
    arc = positions[:, None, :] + reach * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    apex = positions[:, None, :]
    return np.concatenate([apex, arc, apex], axis=1)


def ray_classes(signatures: np.ndarray, true_signatures: np.ndarray) -> np.ndarray:
    """Class names (keys of :data:`RAY_COLORS`) of detections with reported and true signatures
    of the same shape; a true signature of -1 on a detection means the truth is unknown."""
    return np.array(_RAY_CLASSES)[_ray_codes(signatures, true_signatures)]


_RAY_CLASSES = ("unidentified", "unverified", "correct", "misidentified")


def _ray_codes(signatures: np.ndarray, true_signatures: np.ndarray) -> np.ndarray:
    """Indices into ``_RAY_CLASSES``."""
    conditions = [signatures < 0, true_signatures < 0, signatures == true_signatures]
    return np.select(conditions, [0, 1, 2], 3)


def _place(shape: np.ndarray, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """Body-frame points (1 or T, P, 2) rotated by ``headings`` (T,) and moved to ``positions``
    (T, 1, 2)."""
    cos, sin = np.cos(headings)[:, None], np.sin(headings)[:, None]
    x, y = shape[..., 0], shape[..., 1]
    return positions + np.stack([cos * x - sin * y, sin * x + cos * y], axis=-1)


def _segments(positions: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """(T, 2, 2) trail segments from the previous position to the current one."""
    return np.stack([previous, positions], axis=1)


def _rotate_covariances(covariances: np.ndarray, phi: float) -> np.ndarray:
    """(..., 2, 2) covariances of positions rotated by ``phi``: R Sigma R^T."""
    turn = rotation(phi)
    return turn @ covariances @ turn.T


# --------------------------------------------------------------------------------------------
# Scenario geometry as drawn


@dataclasses.dataclass(frozen=True)
class FieldLayout:
    """What the viewer needs to know about a field (lengths in m, angles in rad).

    ``pole_colors`` are (top, bottom) band names (keys of :data:`POLE_COLORS`), empty for
    uncoloured poles; ``reach`` is the drawn length of the camera cone (the sensor's range, at
    most half the field's length so that the cone stays readable); ``robot_size`` is the body's
    (length, width).
    """

    length: float
    width: float
    pole_ids: np.ndarray
    pole_positions: np.ndarray
    pole_colors: tuple[tuple[str, str], ...]
    pole_radius: np.ndarray
    marked_points: np.ndarray
    field_of_view: float = _DEFAULT_FOV
    reach: float = _DEFAULT_REACH
    robot_size: tuple[float, float] = _ROBOT_BODY

    @classmethod
    def from_scenario(cls, scenario: Any) -> FieldLayout:
        field, geometry = scenario.field, FieldGeometry(scenario)
        return cls(
            length=float(field.length),
            width=float(field.width),
            pole_ids=geometry.pole_ids,
            pole_positions=geometry.pole_positions,
            pole_colors=geometry.pole_colors,
            pole_radius=geometry.pole_radii,
            marked_points=geometry.marked_points,
            field_of_view=float(scenario.sensor.fov),
            reach=float(min(scenario.sensor.max_range, 0.5 * field.length)),
            robot_size=(float(scenario.robot.length), float(scenario.robot.width)),
        )

    @classmethod
    def from_landmarks(cls, ids: np.ndarray, positions: np.ndarray) -> FieldLayout:
        """A field known only by its landmarks (a real log without scenario): the smallest
        rectangle centred on the origin that holds them all, uncoloured poles."""
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        known = positions[np.isfinite(positions).all(axis=1)]
        extent = 2.0 * np.abs(known).max(axis=0) if known.size else np.array([1.0, 1.0])
        return cls(
            length=float(extent[0]),
            width=float(extent[1]),
            pole_ids=np.asarray(ids, dtype=np.int64),
            pole_positions=positions,
            pole_colors=(),
            pole_radius=np.full(len(positions), 0.05),
            marked_points=np.empty((0, 2)),
        )


def _pole_color(name: str) -> tuple[int, int, int]:
    key = name.strip().lower().replace(" ", "")
    if key not in POLE_COLORS:
        raise VizError(f"pole colour {name!r}: expected one of {sorted(POLE_COLORS)}")
    return POLE_COLORS[key]


# --------------------------------------------------------------------------------------------
# Blueprint


def _trail_paths(estimator_names: Sequence[str]) -> list[str]:
    return [
        "field/truth/trail",
        "field/dead_reckoning/trail",
        *(f"field/estimators/{name}/trail" for name in estimator_names),
    ]


def default_blueprint(
    layout: FieldLayout | None = None, estimator_names: Sequence[str] = ()
) -> rrb.Blueprint:
    """The field view large on the left; on the right the event log, below the error and
    NEES plots if there are estimators.

    Trails of the truth, the dead reckoning and of each named estimator show their whole history
    up to the time cursor; everything else shows its state at the cursor.
    """
    everything_until_cursor = rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                timeline,
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            )
            for timeline in (STEP, SIM_TIME)
        ]
    )
    bounds = None
    if layout is not None:
        margin = 0.15 * max(layout.length, layout.width)
        bounds = rrb.VisualBounds2D(
            x_range=(-0.5 * layout.length - margin, 0.5 * layout.length + margin),
            y_range=(-0.5 * layout.width - margin, 0.5 * layout.width + margin),
        )
    field_view = rrb.Spatial2DView(
        origin="/",
        contents="/field/**",
        name="Field",
        visual_bounds=bounds,
        overrides={path: everything_until_cursor for path in _trail_paths(estimator_names)},
    )
    side: list[Any] = []
    if estimator_names:
        side = [
            rrb.Tabs(
                _series_view("errors/position", "Position error [m]"),
                _series_view("errors/heading", "Heading error [rad]"),
            ),
            _series_view("errors/landmarks", "Landmark error [m]"),
            _series_view("errors/nees", "Pose NEES"),
        ]
    return rrb.Blueprint(
        rrb.Horizontal(
            field_view,
            rrb.Vertical(*side, rrb.TextLogView(origin="events", name="Events")),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


def _series_view(origin: str, name: str) -> rrb.TimeSeriesView:
    """A time series over the whole run (not the viewer's default window around the cursor),
    its time axis linked with the other plots'."""
    whole_run = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
    )
    return rrb.TimeSeriesView(
        origin=origin, name=name, axis_x=rrb.TimeAxis(view_range=whole_run, link="LinkToGlobal")
    )


# --------------------------------------------------------------------------------------------
# Sending columns


@dataclasses.dataclass(frozen=True)
class _Index:
    """The time columns of T rows: steps (T,) int64, times (T,) [s] or None if unknown."""

    steps: np.ndarray
    times: np.ndarray | None

    @classmethod
    def of(cls, steps: np.ndarray, times: np.ndarray | None) -> _Index:
        steps = np.asarray(steps, dtype=np.int64)
        if times is not None:
            times = np.asarray(times, dtype=np.float64)
            if not np.isfinite(times).all():
                times = None
        return cls(steps, times)

    def columns(self, rows: np.ndarray | None = None) -> list[rr.TimeColumn]:
        steps = self.steps if rows is None else self.steps[rows]
        columns = [rr.TimeColumn(STEP, sequence=steps)]
        if self.times is not None:
            times = self.times if rows is None else self.times[rows]
            columns.append(rr.TimeColumn(SIM_TIME, duration=times))
        return columns

    def __len__(self) -> int:
        return int(self.steps.shape[0])


def _send(recording, path: str, index: _Index, columns, rows: np.ndarray | None = None) -> None:
    rr.send_columns(
        path, indexes=index.columns(rows), columns=columns, recording=recording, strict=True
    )


_STRIP_TYPE = rr.components.LineStrip2DBatch(np.zeros((1, 2, 2))).as_arrow_array().type


def _strip_array(strips: np.ndarray) -> pa.Array:
    """(N, P, 2) strips of P points as Rerun's arrow type, built in one go (Rerun's own
    conversion walks the strips in Python)."""
    count, points = strips.shape[:2]
    values = pa.array(np.ascontiguousarray(strips, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(values, type=_STRIP_TYPE.value_type)
    offsets = pa.array(np.arange(count + 1, dtype=np.int32) * points)
    return pa.ListArray.from_arrays(offsets, inner, type=_STRIP_TYPE)


def _send_strips(
    recording,
    path: str,
    index: _Index,
    strips: np.ndarray,
    lengths: np.ndarray | None = None,
    *,
    colors: np.ndarray | None = None,
) -> None:
    """One row per index entry; row t holds ``lengths[t]`` strips (one each if None) taken in
    order from ``strips`` (N, P, 2); ``colors`` (N, 3 or 4) per strip, else the entity's
    static style."""
    lengths = np.ones(len(index), dtype=np.int64) if lengths is None else lengths
    columns = rr.LineStrips2D.columns(strips=_strip_array(strips), colors=colors)
    _send(recording, path, index, columns.partition(lengths))


def _log_style(recording, path: str, archetype: Any, **fields: Any) -> None:
    """Components that never change (colour, radius, draw order), logged once as static."""
    rr.log(path, archetype.from_fields(**fields), static=True, recording=recording)


def _log_line_style(
    recording, path: str, color: Sequence[int], radius: float = -1.0, draw_order: float = 30.0
) -> None:
    """A line entity's colour, width (negative radius: screen points) and draw order (higher
    is drawn on top)."""
    _log_style(
        recording, path, rr.LineStrips2D, colors=[color], radii=[radius], draw_order=draw_order
    )


def _send_series(recording, path: str, index: _Index, values: np.ndarray) -> None:
    """A scalar time series; non-finite values (no truth at that step) are left out."""
    values = np.asarray(values, dtype=np.float64)
    rows = np.flatnonzero(np.isfinite(values))
    if rows.size:
        _send(recording, path, index, rr.Scalars.columns(scalars=values[rows]), rows)


def _send_events(
    recording, path: str, index: _Index, rows: Sequence[int], texts: Sequence[str], level: str
) -> None:
    if len(rows):
        rows = np.asarray(rows, dtype=np.intp)
        columns = rr.TextLog.columns(text=list(texts), level=[level] * len(texts))
        _send(recording, path, index, columns, rows)


# --------------------------------------------------------------------------------------------
# What is logged


def log_field(layout_or_scenario: Any, *, recording: rr.RecordingStream | None = None) -> None:
    """Log the static field: outline, centre line, poles in their two colours with labels,
    marked points. Accepts a :class:`FieldLayout` or a ``scenarios.Scenario``."""
    layout = _layout(layout_or_scenario)
    # Rerun's 2D views draw y downwards (rerun-io/rerun#1387); mirroring the field's root
    # shows y up, as in the thesis' figures, while every entity keeps field coordinates.
    rr.log("field", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True, recording=recording)
    half_length, half_width = 0.5 * layout.length, 0.5 * layout.width
    outline = [
        [-half_length, -half_width],
        [half_length, -half_width],
        [half_length, half_width],
        [-half_length, half_width],
        [-half_length, -half_width],
    ]
    rr.log(
        "field/boundary",
        rr.LineStrips2D([outline], colors=FIELD_COLOR, radii=-1.5, draw_order=5.0),
        static=True,
        recording=recording,
    )
    rr.log(
        "field/lines",
        rr.LineStrips2D(
            [[[0.0, -half_width], [0.0, half_width]]],
            colors=FIELD_COLOR,
            radii=-1.0,
            draw_order=5.0,
        ),
        static=True,
        recording=recording,
    )
    labels = [f"{pole_id}" for pole_id in layout.pole_ids]
    if layout.pole_colors:
        top = [_pole_color(colors[0]) for colors in layout.pole_colors]
        bottom = [_pole_color(colors[1]) for colors in layout.pole_colors]
        labels = [
            f"{pole_id} {colors[0]}/{colors[1]}"
            for pole_id, colors in zip(layout.pole_ids, layout.pole_colors, strict=True)
        ]
    else:
        top = bottom = [FIELD_COLOR] * len(labels)
    known = np.isfinite(layout.pole_positions).all(axis=1)
    rr.log(
        "field/poles/bottom",
        rr.Points2D(
            layout.pole_positions[known],
            radii=layout.pole_radius[known],
            colors=np.asarray(bottom, dtype=np.uint8).reshape(-1, 3)[known],
            labels=[label for label, keep in zip(labels, known, strict=True) if keep],
            draw_order=40.0,
        ),
        static=True,
        recording=recording,
    )
    rr.log(
        "field/poles/top",
        rr.Points2D(
            layout.pole_positions[known],
            radii=0.55 * layout.pole_radius[known],
            colors=np.asarray(top, dtype=np.uint8).reshape(-1, 3)[known],
            draw_order=41.0,
        ),
        static=True,
        recording=recording,
    )
    if len(layout.marked_points):
        rr.log(
            "field/marked_points",
            rr.Points2D(
                layout.marked_points,
                radii=-4.0,
                colors=FIELD_COLOR,
                labels=[f"M{index}" for index in range(len(layout.marked_points))],
            ),
            static=True,
            recording=recording,
        )


def _layout(layout_or_scenario: Any) -> FieldLayout:
    if isinstance(layout_or_scenario, FieldLayout):
        return layout_or_scenario
    return FieldLayout.from_scenario(layout_or_scenario)


def dataset_layout(dataset: Any) -> FieldLayout:
    """The field of a dataset: its scenario's, or one made from its true landmarks."""
    if dataset.scenario is not None:
        return FieldLayout.from_scenario(dataset.scenario)
    return FieldLayout.from_landmarks(dataset.landmark_ids, dataset.landmark_positions)


def _send_truth(
    recording,
    index: _Index,
    layout: FieldLayout,
    poses: np.ndarray,
    previous: np.ndarray,
    head_pan: np.ndarray,
) -> None:
    """True pose rows: body, head direction, camera cone, trail; empty where the truth is NaN."""
    known = np.isfinite(poses).all(axis=1)
    lengths = known.astype(np.int64)
    body = robot_outlines(poses[known], *layout.robot_size)
    _send_strips(recording, "field/truth/body", index, body, lengths)
    pan = np.nan_to_num(np.asarray(head_pan, dtype=np.float64).reshape(-1))
    directions = poses[known, 2] + pan[known]
    cones = fov_cones(poses[known, :2], directions, layout.field_of_view, layout.reach)
    _send_strips(recording, "field/truth/fov", index, cones, lengths)
    arrows = _HEAD_ARROW * np.stack([np.cos(directions), np.sin(directions)], axis=-1)
    columns = rr.Arrows2D.columns(origins=poses[known, :2], vectors=arrows)
    _send(recording, "field/truth/head", index, columns.partition(lengths))
    trail = known & np.isfinite(previous).all(axis=1)
    segments = _segments(poses[trail, :2], previous[trail, :2])
    _send_strips(recording, "field/truth/trail", index, segments, trail.astype(np.int64))


def _log_truth_styles(recording) -> None:
    _log_line_style(recording, "field/truth/body", TRUTH_COLOR, -1.5, _TRUTH_ON_TOP)
    _log_line_style(recording, "field/truth/fov", (128, 128, 128, 150), draw_order=10.0)
    _log_line_style(recording, "field/truth/trail", TRUTH_COLOR, draw_order=_TRUTH_ON_TOP)
    _log_style(recording, "field/truth/head", rr.Arrows2D, colors=[TRUTH_COLOR], radii=[-1.5])
    _log_line_style(recording, "field/observations/rays", RAY_COLORS["correct"], -1.5)
    _log_pose_track_styles(recording, "field/dead_reckoning", DEAD_RECKONING_COLOR, 20.0)


def _send_rays(recording, index: _Index, observations, infos, *, at_step_end: bool) -> None:
    """Observation rows: a ray per valid detection from the camera (the true pose at its
    frame) to where the measured range and bearing put the pole, measured from the step's
    end pose when the detections are expressed there (``at_step_end``), else from the frame's
    pose; none where those poses are unknown."""
    valid = np.asarray(observations["valid"]).astype(bool)
    detection_pose = np.asarray(infos["detection_pose"], dtype=np.float64)
    if at_step_end:
        step_pose = np.asarray(infos["pose"], dtype=np.float64)[:, None, :]
        reference = np.broadcast_to(step_pose, detection_pose.shape)
    else:
        reference = detection_pose
    drawn = valid & np.isfinite(detection_pose).all(axis=-1) & np.isfinite(reference).all(axis=-1)
    origins, reference = detection_pose[drawn], reference[drawn]
    angles = reference[:, 2] + np.asarray(observations["bearing"], dtype=np.float64)[drawn]
    ranges = np.asarray(observations["range"], dtype=np.float64)[drawn]
    ends = reference[:, :2] + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    codes = _ray_codes(
        np.asarray(observations["signature"])[drawn], np.asarray(infos["true_signature"])[drawn]
    )
    palette = np.array([RAY_COLORS[name] for name in _RAY_CLASSES], dtype=np.uint8)
    _send_strips(
        recording,
        "field/observations/rays",
        index,
        _segments(ends, origins[:, :2]),
        drawn.sum(axis=1),
        colors=palette[codes],
    )


def _send_pose_track(
    recording, path: str, index: _Index, poses: np.ndarray, previous: np.ndarray
) -> None:
    """Pose arrow and trail rows of an estimate (dead reckoning or an estimator)."""
    known = np.isfinite(poses).all(axis=1)
    vectors = _HEAD_ARROW * np.stack([np.cos(poses[known, 2]), np.sin(poses[known, 2])], axis=-1)
    columns = rr.Arrows2D.columns(origins=poses[known, :2], vectors=vectors)
    _send(recording, f"{path}/pose", index, columns.partition(known.astype(np.int64)))
    trail = known & np.isfinite(previous).all(axis=1)
    segments = _segments(poses[trail, :2], previous[trail, :2])
    _send_strips(recording, f"{path}/trail", index, segments, trail.astype(np.int64))


_TRUTH_ON_TOP = 35.0  # above the estimates (30) and the dead reckoning (20)


def _log_pose_track_styles(
    recording, path: str, color: Sequence[int], draw_order: float = 30.0
) -> None:
    _log_style(recording, f"{path}/pose", rr.Arrows2D, colors=[color], radii=[-2.0])
    _log_line_style(recording, f"{path}/trail", color, draw_order=draw_order)


@dataclasses.dataclass(frozen=True)
class _FieldEstimates:
    """Estimates of T rows moved into the field frame (see :func:`_to_field`)."""

    poses: np.ndarray  # (T, 3)
    pose_covs: np.ndarray  # (T, 2, 2) position part
    landmark_ids: np.ndarray  # (n,)
    landmarks: np.ndarray  # (T, n, 2), NaN where not in the map
    landmark_covs: np.ndarray  # (T, n, 2, 2)
    particles: np.ndarray | None  # (T, k, 3), NaN-padded
    weights: np.ndarray | None  # (T, k)


def _to_field(field_from_map: np.ndarray, history: Any) -> _FieldEstimates:
    """``history``'s arrays (a History, or one row of it) moved by the transform (3,)."""
    phi = float(field_from_map[2])
    poses = apply_to_poses(field_from_map, np.asarray(history.poses, dtype=np.float64))
    pose_covs = np.asarray(history.pose_covs, dtype=np.float64)[:, :2, :2]
    landmarks = np.asarray(history.landmarks, dtype=np.float64)
    particles = getattr(history, "particles", None)
    if particles is not None:
        particles = apply_to_poses(field_from_map, np.asarray(particles, dtype=np.float64))
    weights = getattr(history, "weights", None)
    return _FieldEstimates(
        poses=poses,
        pose_covs=_rotate_covariances(pose_covs, phi),
        landmark_ids=np.asarray(history.landmark_ids, dtype=np.int64),
        landmarks=apply_to_positions(field_from_map, landmarks),
        landmark_covs=_rotate_covariances(np.asarray(history.landmark_covs, dtype=np.float64), phi),
        particles=particles,
        weights=None if weights is None else np.asarray(weights, dtype=np.float64),
    )


def _send_estimates(
    recording, index: _Index, name: str, estimates: _FieldEstimates, previous: np.ndarray
) -> None:
    """An estimator's rows: pose, 2-sigma ellipse, trail, particles, landmarks and their
    ellipses, all in the field frame."""
    path = f"field/estimators/{name}"
    poses = estimates.poses
    _send_pose_track(recording, path, index, poses, previous)
    covariant = np.isfinite(poses[:, :2]).all(axis=1) & np.isfinite(estimates.pose_covs).all(
        axis=(1, 2)
    )
    _send_strips(
        recording,
        f"{path}/covariance",
        index,
        covariance_ellipses(poses[covariant, :2], estimates.pose_covs[covariant]),
        covariant.astype(np.int64),
    )
    if estimates.particles is not None:
        _send_particles(recording, f"{path}/particles", index, estimates)
    in_map = np.isfinite(estimates.landmarks).all(axis=2)
    labels = np.broadcast_to(estimates.landmark_ids.astype(str), in_map.shape)[in_map]
    columns = rr.Points2D.columns(positions=estimates.landmarks[in_map], labels=labels)
    _send(recording, f"{path}/landmarks", index, columns.partition(in_map.sum(axis=1)))
    covariant = in_map & np.isfinite(estimates.landmark_covs).all(axis=(2, 3))
    _send_strips(
        recording,
        f"{path}/landmark_covariances",
        index,
        covariance_ellipses(estimates.landmarks[covariant], estimates.landmark_covs[covariant]),
        covariant.sum(axis=1),
    )


def _log_estimator_styles(recording, name: str) -> None:
    """An estimator's colour on every entity of it, and its time series' names."""
    path = f"field/estimators/{name}"
    color = estimator_color(name)
    _log_pose_track_styles(recording, path, color)
    _log_line_style(recording, f"{path}/covariance", color)
    _log_line_style(recording, f"{path}/landmark_covariances", color)
    _log_style(recording, f"{path}/landmarks", rr.Points2D, colors=[color], radii=[-4.0])
    _log_style(recording, f"{path}/particles", rr.Points2D, colors=[(*color, 150)])
    for metric in _METRICS:
        rr.log(
            f"errors/{metric}/{name}",
            rr.SeriesLines(colors=color, names=name, widths=1.5),
            static=True,
            recording=recording,
        )


_METRICS = ("position", "heading", "landmarks", "nees")


def _send_particles(recording, path: str, index: _Index, estimates) -> None:
    """Particle positions, the radius growing with the weight from the lightest to the
    heaviest particle of each step (square-root scale, so that area follows weight)."""
    particles = estimates.particles
    present = np.isfinite(particles).all(axis=2)
    weights = estimates.weights
    if weights is None:
        weights = np.where(present, 1.0, np.nan)
    weights = np.where(present & np.isfinite(weights), weights, 0.0)
    heaviest = weights.max(axis=1, keepdims=True)
    relative = np.sqrt(np.divide(weights, heaviest, out=np.ones_like(weights), where=heaviest > 0))
    smallest, largest = _PARTICLE_RADIUS
    radii = (smallest + (largest - smallest) * relative)[present].astype(np.float32)
    _send(
        recording,
        path,
        index,
        rr.Points2D.columns(positions=particles[present][:, :2], radii=radii).partition(
            present.sum(axis=1)
        ),
    )


def _send_errors(
    recording,
    index: _Index,
    name: str,
    position_error: np.ndarray,
    heading_error: np.ndarray,
    landmark_error: np.ndarray,
    nees: np.ndarray,
) -> None:
    for metric, values in zip(
        _METRICS, (position_error, heading_error, landmark_error, nees), strict=True
    ):
        _send_series(recording, f"errors/{metric}/{name}", index, values)


_NEES_BAND = ("chi2_lower", "chi2_upper")


def _log_nees_band_styles(recording) -> None:
    for label in _NEES_BAND:
        rr.log(
            f"errors/nees/{label}",
            rr.SeriesLines(colors=(120, 120, 120), names=f"95% band ({label[5:]})", widths=1.0),
            static=True,
            recording=recording,
        )


def _send_nees_band(recording, index: _Index, rows: np.ndarray) -> None:
    """The 95% band of a consistent filter's single-run pose NEES (chi-square, 3 dof) as two
    flat lines through the given rows."""
    for label, value in zip(_NEES_BAND, chi2_band(3), strict=True):
        scalars = np.full(len(rows), value)
        _send(recording, f"errors/nees/{label}", index, rr.Scalars.columns(scalars=scalars), rows)


def _diagnostic_events(
    diagnostics: Sequence[Any] | None, signatures: Sequence[np.ndarray]
) -> dict[str, tuple[np.ndarray, list[str]]]:
    """Per text log level, the rows and texts of the events in per-step ``UpdateDiagnostics``
    (objects or mappings with its fields; None at steps without): resampling (DEBUG), new
    landmarks (INFO), gate rejections (WARN). ``signatures[t]`` are the step's measured
    signatures in the order the estimator got them."""
    present = [row for row, item in enumerate(diagnostics or ()) if item is not None]
    if not present:
        return {}
    items = [diagnostics[row] for row in present]
    if isinstance(items[0], Mapping):
        values = {key: [item.get(key) for item in items] for key in _DIAGNOSTIC_KEYS}
    else:
        values = {key: [getattr(item, key, None) for item in items] for key in _DIAGNOSTIC_KEYS}
    rows = np.asarray(present, dtype=np.intp)
    resampled = np.array([bool(flag) for flag in values["resampled"]])
    resampling_texts = [
        "particles resampled" + ("" if n_eff is None else f" (N_eff {float(n_eff):.1f} before)")
        for n_eff, flag in zip(values["n_eff"], resampled, strict=True)
        if flag
    ]
    events = {"DEBUG": (rows[resampled], resampling_texts)}
    for level, key, what in (
        ("INFO", "new_landmark", "new landmark from signature(s)"),
        ("WARN", "rejected", "validation gate rejected signature(s)"),
    ):
        flags = [np.zeros(0, dtype=bool) if f is None else np.asarray(f, bool) for f in values[key]]
        lengths = np.array([flag.size for flag in flags])
        flagged = np.concatenate(flags) if flags else np.zeros(0, dtype=bool)
        which = np.unique(np.repeat(np.arange(len(flags)), lengths)[flagged])
        texts = [f"{what} {_listed(signatures[rows[i]], flags[i])}" for i in which]
        events[level] = (rows[which], texts)
    return events


_DIAGNOSTIC_KEYS = ("resampled", "n_eff", "new_landmark", "rejected")


def _listed(signatures: np.ndarray, chosen: np.ndarray) -> str:
    if signatures.shape != chosen.shape:
        return f"({int(chosen.sum())} of the step's measurements)"
    return ", ".join(str(int(value)) for value in signatures[chosen])


def _send_estimator_events(recording, index: _Index, name: str, diagnostics, signatures):
    events = _diagnostic_events(diagnostics, signatures)
    for level, (rows, texts) in events.items():
        _send_events(recording, f"events/{name}", index, rows, texts, level)


def _marker_texts(markers: np.ndarray, layout: FieldLayout):
    rows = np.flatnonzero(np.asarray(markers) >= 0)
    texts = []
    for row in rows:
        marker = int(markers[row])
        where = ""
        if marker < len(layout.marked_points):
            x, y = layout.marked_points[marker]
            where = f" at ({x:.2f}, {y:.2f}) m"
        texts.append(f"marked point M{marker} reached{where}")
    return rows, texts


def _measured_signatures(observations: Mapping[str, np.ndarray]) -> list[np.ndarray]:
    """Per step, the signatures of the valid slots in slot order: the order of
    ``Measurements.from_observation`` and so of an estimator's diagnostics."""
    valid = np.asarray(observations["valid"]).astype(bool)
    signatures = np.asarray(observations["signature"])
    return [row[mask] for row, mask in zip(signatures, valid, strict=True)]


@dataclasses.dataclass(frozen=True)
class _Episode:
    """The first T pairs of a dataset, as arrays (the part a run covered)."""

    observations: Mapping[str, np.ndarray]
    infos: Mapping[str, np.ndarray]
    layout: FieldLayout
    index: _Index
    truth: GroundTruth
    detections_at_step_end: bool

    @classmethod
    def of(cls, dataset: Any, steps: int | None = None) -> _Episode:
        steps = len(dataset) if steps is None else steps
        if not 0 < steps <= len(dataset):
            raise VizError(
                f"steps: expected 1 to {len(dataset)} (the dataset's length), got {steps}"
            )
        infos = {key: np.asarray(value)[:steps] for key, value in dataset.infos.items()}
        return cls(
            observations={key: np.asarray(v)[:steps] for key, v in dataset.observations.items()},
            infos=infos,
            layout=dataset_layout(dataset),
            index=_Index.of(np.arange(steps), infos["time"]),
            truth=GroundTruth.from_dataset(dataset, steps),
            detections_at_step_end=dataset.detections_at_step_end,
        )


def _start_pose(poses: np.ndarray) -> np.ndarray:
    """Where dead reckoning starts: the true first pose, or the field origin if unknown."""
    first = np.asarray(poses[0], dtype=np.float64)
    return first if np.isfinite(first).all() else np.zeros(3)


def entity_name(label: str) -> str:
    """``label`` (an estimator's name or a run's label) as one entity path part: characters
    other than letters, digits, ``_``, ``-`` and ``.`` become ``_``."""
    name = re.sub(r"[^A-Za-z0-9_.\-]", "_", str(label))
    if not name:
        raise VizError("estimator name: expected a non-empty name")
    return name


def send_default_blueprint(
    dataset: Any,
    estimator_names: Sequence[str] = (),
    *,
    recording: rr.RecordingStream | None = None,
) -> None:
    """Make :func:`default_blueprint` for ``dataset``'s field and these estimators the
    recording's active and default blueprint."""
    names = [entity_name(name) for name in estimator_names]
    rr.send_blueprint(default_blueprint(dataset_layout(dataset), names), recording=recording)


def log_dataset(
    dataset: Any,
    *,
    steps: int | None = None,
    recording: rr.RecordingStream | None = None,
    send_blueprint: bool = False,
) -> None:
    """Log a whole dataset: the static field, the true pose, head and camera cone, the
    observation rays, the dead-reckoning path and the marked points reached.

    Args:
        dataset: a ``slam_env.dataset.Dataset``.
        steps: log only its first ``steps`` pairs (default: all).
        recording: where to log; None is Rerun's current recording.
        send_blueprint: also send :func:`default_blueprint` (see :func:`send_default_blueprint`).
    """
    episode = _Episode.of(dataset, steps)
    if send_blueprint:
        send_default_blueprint(dataset, recording=recording)
    _log_episode(recording, episode)


def _log_episode(recording, episode: _Episode) -> None:
    layout, index = episode.layout, episode.index
    observations, infos = episode.observations, episode.infos
    log_field(layout, recording=recording)
    _log_truth_styles(recording)
    poses = np.asarray(infos["pose"], dtype=np.float64)
    _send_truth(recording, index, layout, poses, _previous(poses), observations["head_pan"][:, 0])
    _send_rays(recording, index, observations, infos, at_step_end=episode.detections_at_step_end)
    reckoned = integrate_odometry(_start_pose(poses), observations["odometry"])
    _send_pose_track(recording, "field/dead_reckoning", index, reckoned, _previous(reckoned))
    rows, texts = _marker_texts(infos["marker"], layout)
    _send_events(recording, "events", index, rows, texts, "INFO")


def _log_nees_band(recording, index: _Index) -> None:
    _log_nees_band_styles(recording)
    _send_nees_band(recording, index, np.array([0, len(index) - 1]))


def _previous(values: np.ndarray) -> np.ndarray:
    """Each row's predecessor; the first row is its own."""
    return np.concatenate([values[:1], values[:-1]])


def log_history(
    name: str,
    dataset: Any,
    history: Any,
    *,
    evaluation: Any = None,
    recording: rr.RecordingStream | None = None,
) -> None:
    """Log one estimator's run over ``dataset``: pose, covariance ellipse, trail, particles,
    landmarks with ellipses (field frame), errors and NEES (time series), events.

    Args:
        name: the estimator's name (``field/estimators/<name>``, ...; see :func:`entity_name`).
        dataset: the ``Dataset`` it ran on; a history of T rows covers its first T pairs.
        history: its ``slam_env.experiments.History`` (map frame).
        evaluation: its ``slam_env.evaluation.Evaluation``; if None, evaluated here against
            the dataset's truth with the default options (no alignment, identity matching).
            Its transform puts the estimates onto the field.
        recording: where to log; None is Rerun's current recording.
    """
    episode = _history_episode(name, dataset, history)
    _log_nees_band(recording, episode.index)
    _log_history(recording, entity_name(name), episode, history, evaluation)


def _history_episode(name: str, dataset: Any, history: Any) -> _Episode:
    if not 0 < len(history) <= len(dataset):
        raise VizError(
            f"history of {name!r}: expected 1 to {len(dataset)} steps (the dataset's length), "
            f"got {len(history)}"
        )
    return _Episode.of(dataset, len(history))


def _log_history(recording, name: str, episode: _Episode, history: Any, evaluation: Any) -> None:
    if evaluation is None:
        evaluation = _evaluate(history, episode.truth)
    index = episode.index
    estimates = _to_field(inverse_of_pose(evaluation.transform), history)
    _send_estimates(recording, index, name, estimates, _previous(estimates.poses))
    _log_estimator_styles(recording, name)
    _send_errors(
        recording,
        index,
        name,
        evaluation.position_error,
        evaluation.heading_error,
        evaluation.landmark_error_per_step,
        evaluation.nees,
    )
    _send_estimator_events(
        recording,
        index,
        name,
        getattr(history, "diagnostics", None),
        _measured_signatures(episode.observations),
    )


def log_runs(
    dataset: Any,
    histories: Mapping[str, Any],
    *,
    evaluations: Mapping[str, Any] | None = None,
    recording: rr.RecordingStream | None = None,
    send_blueprint: bool = False,
) -> None:
    """Several estimators' runs over the same data: the dataset (as far as the runs went) and
    every history, named by its key (see :func:`log_history`; ``evaluations`` by the same
    keys, evaluated here where missing)."""
    if not histories:
        raise VizError("histories: expected at least one run to log")
    lengths = {len(history) for history in histories.values()}
    if len(lengths) != 1:
        raise VizError(f"histories: expected runs of one length, got lengths {sorted(lengths)}")
    episodes = {name: _history_episode(name, dataset, h) for name, h in histories.items()}
    if send_blueprint:
        send_default_blueprint(dataset, list(histories), recording=recording)
    _log_episode(recording, next(iter(episodes.values())))
    _log_nees_band(recording, next(iter(episodes.values())).index)
    for name, history in histories.items():
        evaluation = None if evaluations is None else evaluations.get(name)
        _log_history(recording, entity_name(name), episodes[name], history, evaluation)


def _evaluate(history: Any, truth: GroundTruth, **options: Any) -> Any:
    """``evaluate`` without the NIS, which the viewer does not draw (it is the costly part)."""
    if dataclasses.is_dataclass(history) and getattr(history, "diagnostics", None) is not None:
        history = dataclasses.replace(history, diagnostics=None)
    return evaluate(history, truth, **options)


def log_comparison(
    comparison: Any,
    *,
    recording: rr.RecordingStream | None = None,
) -> None:
    """Log what ``slam_env.experiments.montecarlo.monte_carlo(..., histories=True)`` kept: the
    first seed's dataset and every configuration's history, drawn with the evaluation its run
    was scored with, with the default blueprint for them."""
    if comparison.dataset is None or not comparison.histories:
        raise VizError("comparison: expected one made with histories=True (nothing to log)")
    log_runs(
        comparison.dataset,
        comparison.histories,
        evaluations=comparison.evaluations,
        recording=recording,
        send_blueprint=True,
    )


# --------------------------------------------------------------------------------------------
# Command line: Rerun's own convention (the flags, ``add_rerun_args`` and ``rerun_requested``,
# live in slam_env.cli.arguments so that building a parser imports no rerun)


@contextlib.contextmanager
def rerun_session(
    args: argparse.Namespace,
    *,
    blueprint: rrb.Blueprint | None = None,
) -> Iterator[rr.RecordingStream | None]:
    """Around a command's work: ``rr.script_setup`` / ``rr.script_teardown`` for the flags of
    :func:`add_rerun_args`, yielding the recording; yields None and does nothing at all when
    no Rerun flag was given.

    ``--save`` writes atomically (a temporary file renamed when the work succeeded);
    ``--stdout`` moves the command's own printing to stderr so that stdout carries only the
    Rerun stream (``slam-env ... --stdout | rerun -``).
    """
    if not rerun_requested(args):
        yield None
        return
    setup = argparse.Namespace(**vars(args))
    with contextlib.ExitStack() as stack:
        if args.save:
            setup.save = str(stack.enter_context(files.atomic_path(args.save)))
        if args.stdout:
            stack.enter_context(contextlib.redirect_stdout(sys.stderr))
        recording = rr.script_setup(setup, APPLICATION_ID, default_blueprint=blueprint)
        stack.callback(recording.disconnect)
        yield recording
        recording.flush()
        rr.script_teardown(setup)  # with --serve: keeps serving until Ctrl-C


@contextlib.contextmanager
def file_recording(path: str | Path) -> Iterator[rr.RecordingStream]:
    """A recording that saves to the ``.rrd`` file ``path``, flushed and closed at the end (for
    code that logs without a command line, such as the benchmarks; commands use
    :func:`rerun_session`).

    The recording streams into a temporary file beside ``path``, renamed to ``path`` when the
    block succeeds; on an exception it is removed and ``path`` is left untouched.
    """
    with files.atomic_path(path) as temporary:
        recording = rr.RecordingStream(APPLICATION_ID)
        recording.save(temporary)
        try:
            yield recording
            recording.flush()
        finally:
            recording.disconnect()


# --------------------------------------------------------------------------------------------
# Live: a Gymnasium wrapper


class RerunLogger(gymnasium.Wrapper):
    """Logs every ``reset`` and ``step`` of a ``slam_env/AiboField-v0`` env to Rerun as it
    happens: the field (once), true pose, head and camera cone, observation rays; with
    ``estimators``, it also drives them on the observations (the experiments' loop: ``reset``
    then ``update`` on the reset observation, ``predict`` then ``update`` on every step) and
    logs their estimates, errors, NEES and events.

    Args:
        env: the env (or a wrapper of it); its ``unwrapped.scenario`` gives the field.
        recording: where to log; None is Rerun's current recording.
        estimators: name -> estimator (any object with the estimator protocol's methods).
        max_particles: particles drawn per estimator and step (evenly strided subset).
        send_blueprint: send :func:`default_blueprint` for these estimators at the first reset.

    Example::

        rec = rr.RecordingStream("slam_env"); rec.save("live.rrd")
        env = RerunLogger(gymnasium.make("slam_env/AiboField-v0", scenario="gutmann"),
                          recording=rec, estimators={"ekf": estimators.make("ekf")})
        obs, info = env.reset(seed=1)
        pilot = slam_env.autopilot(env)
        for _ in range(500):
            obs, reward, terminated, truncated, info = env.step(pilot(info))
    """

    def __init__(
        self,
        env: gymnasium.Env,
        *,
        recording: rr.RecordingStream | None = None,
        estimators: Mapping[str, Any] | None = None,
        max_particles: int = 200,
        send_blueprint: bool = True,
    ) -> None:
        super().__init__(env)
        if max_particles < 0:
            raise VizError(f"max_particles: expected an integer >= 0, got {max_particles}")
        self._recording = recording
        self._estimators = {entity_name(name): value for name, value in (estimators or {}).items()}
        self._max_particles = int(max_particles)
        self._send_blueprint = send_blueprint
        self._layout = FieldLayout.from_scenario(env.unwrapped.scenario)
        self._detections_at_step_end = env.unwrapped.scenario.sensor.motion_compensation
        self._field_logged = False
        self._step = 0
        self._previous_pose = np.full(3, np.nan)
        self._reckoned = np.full(3, np.nan)
        self._previous_estimates: dict[str, np.ndarray] = {}
        self._map_from_field = np.zeros(3)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        if not self._field_logged:
            if self._send_blueprint:
                rr.send_blueprint(
                    default_blueprint(self._layout, list(self._estimators)),
                    recording=self._recording,
                )
            log_field(self._layout, recording=self._recording)
            _log_truth_styles(self._recording)
            _log_nees_band_styles(self._recording)
            for name in self._estimators:
                _log_estimator_styles(self._recording, name)
            self._field_logged = True
        self._step = 0
        pose = np.asarray(info["pose"], dtype=np.float64)
        self._previous_pose = pose
        self._reckoned = pose
        self._map_from_field = inverse_of_pose(pose)
        self._previous_estimates = {}
        for estimator in self._estimators.values():
            estimator.reset(seed=seed)
        self._log_row(observation, info, predict=False)
        return observation, info

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._step += 1
        self._log_row(observation, info, predict=True)
        return observation, reward, terminated, truncated, info

    def _log_row(self, observation, info, *, predict: bool) -> None:
        recording = self._recording
        index = _Index.of(np.array([self._step]), np.array([float(info["time"])]))
        pose = np.asarray(info["pose"], dtype=np.float64)
        head_pan = np.asarray(observation["head_pan"], dtype=np.float64).reshape(1)
        _send_truth(recording, index, self._layout, pose[None], self._previous_pose[None], head_pan)
        self._previous_pose = pose
        odometry = np.asarray(observation["odometry"], dtype=np.float64)[None]
        reckoned = integrate_odometry(self._reckoned, odometry)
        _send_pose_track(recording, "field/dead_reckoning", index, reckoned, self._reckoned[None])
        self._reckoned = reckoned[0]
        _send_rays(
            recording,
            index,
            {key: np.asarray(value)[None] for key, value in observation.items()},
            {
                key: np.asarray(info[key])[None]
                for key in ("pose", "detection_pose", "true_signature")
            },
            at_step_end=self._detections_at_step_end,
        )
        marker = int(info["marker"])
        if marker >= 0:
            rows, texts = _marker_texts(np.array([marker]), self._layout)
            _send_events(recording, "events", index, rows, texts, "INFO")
        if self._estimators:
            measurements = Measurements.from_observation(observation)
            true_pose = apply_to_poses(self._map_from_field, pose)
            for name, estimator in self._estimators.items():
                self._drive(name, estimator, observation, measurements, true_pose, index, predict)
            _send_nees_band(recording, index, np.array([0]))

    def _drive(self, name, estimator, observation, measurements, true_pose, index, predict):
        if predict:
            estimator.predict(observation["odometry"])
        estimator.update(measurements)
        estimate = estimator.estimate()
        diagnose = getattr(estimator, "diagnostics", None)
        diagnostics = diagnose() if callable(diagnose) else None
        row = _EstimateRow.of(estimate, self._max_particles)
        estimates = _to_field(inverse_of_pose(self._map_from_field), row)
        previous = self._previous_estimates.get(name, estimates.poses[0])
        _send_estimates(self._recording, index, name, estimates, previous[None])
        self._previous_estimates[name] = estimates.poses[0]
        error = row.poses[0] - true_pose
        _send_errors(
            self._recording,
            index,
            name,
            np.array([np.hypot(error[0], error[1])]),
            wrap_angles(error[2:3]),
            np.array([np.nan]),
            pose_nees(row.poses, row.pose_covs, true_pose[None]),
        )
        _send_estimator_events(
            self._recording, index, name, [diagnostics], [measurements.signatures]
        )


@dataclasses.dataclass(frozen=True)
class _EstimateRow:
    """One ``SlamEstimate`` shaped like a one-row History."""

    poses: np.ndarray
    pose_covs: np.ndarray
    landmark_ids: np.ndarray
    landmarks: np.ndarray
    landmark_covs: np.ndarray
    particles: np.ndarray | None
    weights: np.ndarray | None

    @classmethod
    def of(cls, estimate: Any, max_particles: int) -> _EstimateRow:
        particles, weights = strided_particles(estimate, max_particles)
        return cls(
            poses=np.asarray(estimate.pose, dtype=np.float64)[None],
            pose_covs=np.asarray(estimate.pose_cov, dtype=np.float64)[None],
            landmark_ids=np.asarray(estimate.landmark_ids, dtype=np.int64),
            landmarks=np.asarray(estimate.landmarks, dtype=np.float64).reshape(1, -1, 2),
            landmark_covs=np.asarray(estimate.landmark_covs, dtype=np.float64).reshape(1, -1, 2, 2),
            particles=None if particles is None else particles[None],
            weights=None if weights is None else weights[None],
        )
