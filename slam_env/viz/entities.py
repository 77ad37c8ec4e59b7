"""One function per kind of entity: the static field, the truth, the observation rays, the dead
reckoning, an estimator's estimates and particles, the error series and the events. Each
``send_*`` sends T rows at once (a finished run, or one live row); each ``log_*_styles`` logs
the entity's never-changing style once, as static.

Entity tree (field frame, metres):

====================================================  ======================================
``field/boundary``, ``field/lines``                   field outline and centre line (static)
``field/poles/bottom``, ``field/poles/top``           the poles' two colour bands, labelled
``field/marked_points``                               the marked points of the route (static)
``field/truth/{body,head,fov,trail}``                 true pose, head direction, camera cone
``field/observations/rays``                           detections: correct, misidentified,
                                                      unidentified, unverified, clutter
                                                      (colours ``RAY_COLORS``)
``field/dead_reckoning/{pose,trail}``                 odometry integrated from the first pose
``field/estimators/<name>/{pose,covariance,trail}``   an estimator's pose, 2-sigma ellipse
``field/estimators/<name>/{particles,landmarks,       particles (radius by weight), landmark
landmark_covariances}``                               estimates and their 2-sigma ellipses
``errors/{position,heading,landmarks,nees}/<name>``   time series, one line per estimator
``events/marked_points``                              marked points reached (INFO)
``events/{new_landmarks,resampling,gate_rejections}/  an estimator's events, one entity per
<name>``                                              kind (INFO, DEBUG, DEBUG)
====================================================  ======================================
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from scenarios import Scenario
from slam_env.errors import VizError
from slam_env.evaluation import StepDiagnostics, chi2_band
from slam_env.rays import ray_palette
from slam_env.viz import columns, geometry, style
from slam_env.viz.columns import Recording, TimeIndex
from slam_env.viz.geometry import FieldEstimates
from slam_env.viz.layout import FieldLayout, as_layout

TRUTH = "field/truth"
RAYS = "field/observations/rays"
DEAD_RECKONING = "field/dead_reckoning"
ESTIMATORS = "field/estimators"
EVENTS = "events"
MARKED_POINTS = f"{EVENTS}/marked_points"
DEAD_RECKONING_ESTIMATOR = "dead_reckoning"
"""The built-in baseline: drawn like the dataset's dead reckoning, under everything else."""
METRICS = ("position", "heading", "landmarks", "nees")
"""The error series, ``errors/<metric>/<name>``."""
NEES_BAND = ("chi2_lower", "chi2_upper")
"""The bounds of the NEES's 95% band, ``errors/nees/<bound>``."""
DIAGNOSTIC_KEYS = ("resampled", "n_eff", "new_landmark", "rejected")
"""The fields of ``estimators.UpdateDiagnostics`` that become events."""
EVENT_KINDS = {
    "new_landmarks": ("INFO", "new_landmark", "new landmark from signature(s)"),
    "gate_rejections": ("DEBUG", "rejected", "validation gate rejected signature(s)"),
}
"""Per-measurement events, ``events/<kind>/<name>``: (level, diagnostics field, text)."""
RESAMPLING = "resampling"
"""The per-update event ``events/resampling/<name>`` (DEBUG)."""


def entity_name(label: str) -> str:
    """``label`` (an estimator's name or a run's label) as one entity path part: characters
    other than letters, digits, ``_``, ``-`` and ``.`` become ``_``."""
    name = re.sub(r"[^A-Za-z0-9_.\-]", "_", str(label))
    if not name:
        raise VizError("estimator name: expected a non-empty name")
    return name


def trail_paths(estimator_names: Sequence[str]) -> list[str]:
    """The trails of the truth, the dead reckoning and each named estimator (entity names)."""
    return [
        f"{TRUTH}/trail",
        f"{DEAD_RECKONING}/trail",
        *(f"{ESTIMATORS}/{name}/trail" for name in estimator_names),
    ]


# ------------------------------------------------------------------------------ field


def log_field(layout_or_scenario: FieldLayout | Scenario, *, recording: Recording = None) -> None:
    """Log the static field: outline, centre line, poles in their two colours with labels,
    marked points."""
    layout = as_layout(layout_or_scenario)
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
        rr.LineStrips2D(
            [outline], colors=style.FIELD_COLOR, radii=style.LINE, draw_order=style.FIELD_ORDER
        ),
        static=True,
        recording=recording,
    )
    rr.log(
        "field/lines",
        rr.LineStrips2D(
            [[[0.0, -half_width], [0.0, half_width]]],
            colors=style.FIELD_COLOR,
            radii=style.THIN_LINE,
            draw_order=style.FIELD_ORDER,
        ),
        static=True,
        recording=recording,
    )
    _log_poles(recording, layout)
    if len(layout.marked_points):
        rr.log(
            "field/marked_points",
            rr.Points2D(
                layout.marked_points,
                radii=style.POINT,
                colors=style.FIELD_COLOR,
                labels=[f"M{index}" for index in range(len(layout.marked_points))],
            ),
            static=True,
            recording=recording,
        )


def _log_poles(recording: Recording, layout: FieldLayout) -> None:
    """Each pole with a known position as two discs, bottom band under the smaller top one."""
    labels = [f"{pole_id}" for pole_id in layout.pole_ids]
    top = bottom = [style.FIELD_COLOR] * len(labels)
    if any(layout.pole_colors):  # uncoloured landmarks (None) in the field's colour
        bands = [colors or (None, None) for colors in layout.pole_colors]
        top = [style.FIELD_COLOR if t is None else style.pole_color(t) for t, _ in bands]
        bottom = [style.FIELD_COLOR if b is None else style.pole_color(b) for _, b in bands]
        labels = [
            label if t is None else f"{label} {t}/{b}"
            for label, (t, b) in zip(labels, bands, strict=True)
        ]
    known = np.isfinite(layout.pole_positions).all(axis=1)
    rr.log(
        "field/poles/bottom",
        rr.Points2D(
            layout.pole_positions[known],
            radii=layout.pole_radius[known],
            colors=np.asarray(bottom, dtype=np.uint8).reshape(-1, 3)[known],
            labels=[label for label, keep in zip(labels, known, strict=True) if keep],
            draw_order=style.POLE_ORDER,
        ),
        static=True,
        recording=recording,
    )
    rr.log(
        "field/poles/top",
        rr.Points2D(
            layout.pole_positions[known],
            radii=style.POLE_TOP_SCALE * layout.pole_radius[known],
            colors=np.asarray(top, dtype=np.uint8).reshape(-1, 3)[known],
            draw_order=style.POLE_TOP_ORDER,
        ),
        static=True,
        recording=recording,
    )


# ------------------------------------------------------------------------------ truth


def log_truth_styles(recording: Recording) -> None:
    """The true body, camera cone, trail and head arrow: teal, the cone translucent grey."""
    columns.log_line_style(
        recording, f"{TRUTH}/body", style.TRUTH_COLOR, style.LINE, style.TRUTH_ORDER
    )
    columns.log_line_style(recording, f"{TRUTH}/fov", style.FOV_COLOR, draw_order=style.FOV_ORDER)
    columns.log_line_style(
        recording, f"{TRUTH}/trail", style.TRUTH_COLOR, draw_order=style.TRUTH_ORDER
    )
    columns.log_style(
        recording, f"{TRUTH}/head", rr.Arrows2D, colors=[style.TRUTH_COLOR], radii=[style.LINE]
    )


def send_truth(
    recording: Recording,
    index: TimeIndex,
    layout: FieldLayout,
    poses: np.ndarray,
    previous: np.ndarray,
    head_pan: np.ndarray,
) -> None:
    """True pose rows: body, head direction, camera cone, trail; empty where the truth is NaN.

    Args:
        poses: (T, 3) true poses; previous: (T, 3) the poses before them (trail segments).
        head_pan: (T,) head pan angle [rad]; NaN counts as straight ahead.
    """
    known = np.isfinite(poses).all(axis=1)
    lengths = known.astype(np.int64)
    body = geometry.robot_outlines(poses[known], *layout.robot_size)
    columns.send_strips(recording, f"{TRUTH}/body", index, body, lengths)
    pan = np.nan_to_num(np.asarray(head_pan, dtype=np.float64).reshape(-1))
    directions = poses[known, 2] + pan[known]
    cones = geometry.fov_cones(poses[known, :2], directions, layout.field_of_view, layout.reach)
    columns.send_strips(recording, f"{TRUTH}/fov", index, cones, lengths)
    head = rr.Arrows2D.columns(
        origins=poses[known, :2], vectors=geometry.arrows(directions, style.HEAD_ARROW)
    )
    columns.send(recording, f"{TRUTH}/head", index, head.partition(lengths))
    _send_trail(recording, f"{TRUTH}/trail", index, poses, previous, known)


def _send_trail(
    recording: Recording,
    path: str,
    index: TimeIndex,
    poses: np.ndarray,
    previous: np.ndarray,
    known: np.ndarray,
) -> None:
    """A segment per row from the previous pose to this one, where both are known."""
    trail = known & np.isfinite(previous).all(axis=1)
    segments = geometry.segments(poses[trail, :2], previous[trail, :2])
    columns.send_strips(recording, path, index, segments, trail.astype(np.int64))


# ------------------------------------------------------------------------------ rays


def log_ray_style(recording: Recording) -> None:
    """The rays' width and default colour (each ray carries its class's colour)."""
    columns.log_line_style(recording, RAYS, style.RAY_COLORS["correct"], style.LINE)


def send_rays(
    recording: Recording,
    index: TimeIndex,
    observations: Mapping[str, np.ndarray],
    infos: Mapping[str, np.ndarray],
    *,
    at_step_end: bool,
) -> None:
    """Observation rows: a ray per valid detection from the camera (the true pose at its
    frame) to where the measured range and bearing put the pole, measured from the step's
    end pose when the detections are expressed there (``at_step_end``), else from the frame's
    pose; none where those poses are unknown.

    Args:
        observations: T rows of the env's observation keys (``valid``, ``range``, ``bearing``,
            ``signature``: (T, K)).
        infos: T rows of its info keys (``pose`` (T, 3), ``detection_pose`` (T, K, 3),
            ``true_signature`` (T, K)).
    """
    detection_pose = np.asarray(infos["detection_pose"], dtype=np.float64)
    if at_step_end:
        step_pose = np.asarray(infos["pose"], dtype=np.float64)[:, None, :]
        reference = np.broadcast_to(step_pose, detection_pose.shape)
    else:
        reference = detection_pose
    drawn, rays = geometry.observation_rays(
        np.asarray(observations["valid"]).astype(bool),
        detection_pose,
        reference,
        np.asarray(observations["range"], dtype=np.float64),
        np.asarray(observations["bearing"], dtype=np.float64),
    )
    codes = geometry.ray_codes(
        np.asarray(observations["signature"])[drawn], np.asarray(infos["true_signature"])[drawn]
    )
    colors = ray_palette()[codes]
    columns.send_strips(recording, RAYS, index, rays, drawn.sum(axis=1), colors=colors)


# ------------------------------------------------------------------------------ pose tracks


def log_pose_track_styles(
    recording: Recording, path: str, color: Sequence[int], draw_order: float
) -> None:
    """The pose arrow and trail of an estimate (dead reckoning or an estimator) at ``path``."""
    columns.log_style(
        recording, f"{path}/pose", rr.Arrows2D, colors=[color], radii=[style.POSE_ARROW]
    )
    columns.log_line_style(recording, f"{path}/trail", color, draw_order=draw_order)


def send_pose_track(
    recording: Recording, path: str, index: TimeIndex, poses: np.ndarray, previous: np.ndarray
) -> None:
    """Pose arrow and trail rows of an estimate: poses (T, 3), the poses before them (T, 3)."""
    known = np.isfinite(poses).all(axis=1)
    pose = rr.Arrows2D.columns(
        origins=poses[known, :2], vectors=geometry.arrows(poses[known, 2], style.HEAD_ARROW)
    )
    columns.send(recording, f"{path}/pose", index, pose.partition(known.astype(np.int64)))
    _send_trail(recording, f"{path}/trail", index, poses, previous, known)


def log_dead_reckoning_styles(recording: Recording) -> None:
    """The dead reckoning's light grey, drawn under the estimates and the truth."""
    log_pose_track_styles(
        recording, DEAD_RECKONING, style.DEAD_RECKONING_COLOR, style.DEAD_RECKONING_ORDER
    )


def send_dead_reckoning(
    recording: Recording, index: TimeIndex, poses: np.ndarray, previous: np.ndarray
) -> None:
    """The integrated odometry's rows (see :func:`send_pose_track`)."""
    send_pose_track(recording, DEAD_RECKONING, index, poses, previous)


# ------------------------------------------------------------------------------ estimates


def log_estimator_styles(recording: Recording, name: str) -> None:
    """An estimator's colour on every entity of it, and its time series' names; the
    dead-reckoning baseline's track is drawn like the dataset's dead reckoning."""
    path = f"{ESTIMATORS}/{name}"
    color = style.estimator_color(name)
    if name == DEAD_RECKONING_ESTIMATOR:
        log_pose_track_styles(
            recording, path, style.DEAD_RECKONING_COLOR, style.DEAD_RECKONING_ORDER
        )
    else:
        log_pose_track_styles(recording, path, color, style.ESTIMATE_ORDER)
    columns.log_line_style(recording, f"{path}/covariance", color)
    columns.log_line_style(recording, f"{path}/landmark_covariances", color)
    columns.log_style(
        recording, f"{path}/landmarks", rr.Points2D, colors=[color], radii=[style.POINT]
    )
    columns.log_style(
        recording, f"{path}/particles", rr.Points2D, colors=[(*color, style.PARTICLE_ALPHA)]
    )
    for metric in METRICS:
        rr.log(
            f"errors/{metric}/{name}",
            rr.SeriesLines(colors=color, names=name, widths=style.SERIES_WIDTH),
            static=True,
            recording=recording,
        )


def send_estimates(
    recording: Recording,
    index: TimeIndex,
    name: str,
    estimates: FieldEstimates,
    previous: np.ndarray,
) -> None:
    """An estimator's rows: pose, 2-sigma ellipse, trail, particles, landmarks and their
    ellipses, all in the field frame; ``previous`` (T, 3) the poses before them."""
    path = f"{ESTIMATORS}/{name}"
    poses = estimates.poses
    send_pose_track(recording, path, index, poses, previous)
    covariant = np.isfinite(poses[:, :2]).all(axis=1) & np.isfinite(estimates.pose_covs).all(
        axis=(1, 2)
    )
    columns.send_strips(
        recording,
        f"{path}/covariance",
        index,
        geometry.covariance_ellipses(poses[covariant, :2], estimates.pose_covs[covariant]),
        covariant.astype(np.int64),
    )
    if estimates.particles is not None:
        send_particles(recording, f"{path}/particles", index, estimates)
    in_map = np.isfinite(estimates.landmarks).all(axis=2)
    labels = np.broadcast_to(estimates.landmark_ids.astype(str), in_map.shape)[in_map]
    landmarks = rr.Points2D.columns(positions=estimates.landmarks[in_map], labels=labels)
    columns.send(recording, f"{path}/landmarks", index, landmarks.partition(in_map.sum(axis=1)))
    covariant = in_map & np.isfinite(estimates.landmark_covs).all(axis=(2, 3))
    columns.send_strips(
        recording,
        f"{path}/landmark_covariances",
        index,
        geometry.covariance_ellipses(
            estimates.landmarks[covariant], estimates.landmark_covs[covariant]
        ),
        covariant.sum(axis=1),
    )


def send_particles(
    recording: Recording, path: str, index: TimeIndex, estimates: FieldEstimates
) -> None:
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
    smallest, largest = style.PARTICLE_RADIUS
    radii = (smallest + (largest - smallest) * relative)[present].astype(np.float32)
    points = rr.Points2D.columns(positions=particles[present][:, :2], radii=radii)
    columns.send(recording, path, index, points.partition(present.sum(axis=1)))


# ------------------------------------------------------------------------------ errors


def send_errors(
    recording: Recording,
    index: TimeIndex,
    name: str,
    position_error: np.ndarray,
    heading_error: np.ndarray,
    landmark_error: np.ndarray,
    nees: np.ndarray,
) -> None:
    """An estimator's error series, each (T,) [m, rad, m, -]; NaN rows are left out."""
    for metric, values in zip(
        METRICS, (position_error, heading_error, landmark_error, nees), strict=True
    ):
        columns.send_series(recording, f"errors/{metric}/{name}", index, values)


def log_nees_band_styles(recording: Recording) -> None:
    """The NEES band's two grey lines, one legend entry for both."""
    for bound in NEES_BAND:
        rr.log(
            f"errors/nees/{bound}",
            rr.SeriesLines(
                colors=style.NEES_BAND_COLOR,
                names="95% band",
                widths=style.NEES_BAND_WIDTH,
            ),
            static=True,
            recording=recording,
        )


def send_nees_band(recording: Recording, index: TimeIndex, rows: np.ndarray) -> None:
    """The 95% band of a consistent filter's single-run pose NEES (chi-square, 3 dof) as two
    flat lines through the given rows of ``index``."""
    for bound, value in zip(NEES_BAND, chi2_band(3), strict=True):
        scalars = np.full(len(rows), value)
        columns.send(
            recording, f"errors/nees/{bound}", index, rr.Scalars.columns(scalars=scalars), rows
        )


# ------------------------------------------------------------------------------ events


def send_markers(
    recording: Recording, index: TimeIndex, markers: np.ndarray, layout: FieldLayout
) -> None:
    """An INFO event at each row whose marker (T,) (index of a marked point, -1 for none) was
    reached."""
    rows = np.flatnonzero(np.asarray(markers) >= 0)
    texts = []
    for row in rows:
        marker = int(markers[row])
        where = ""
        if marker < len(layout.marked_points):
            x, y = layout.marked_points[marker]
            where = f" at ({x:.2f}, {y:.2f}) m"
        texts.append(f"marked point M{marker} reached{where}")
    columns.send_events(recording, MARKED_POINTS, index, rows, texts, "INFO")


def send_estimator_events(
    recording: Recording,
    index: TimeIndex,
    name: str,
    diagnostics: Sequence[StepDiagnostics | None] | None,
    signatures: Sequence[np.ndarray],
) -> None:
    """An estimator's events (:func:`diagnostic_events`), one entity per kind:
    ``events/<kind>/<name>``."""
    for kind, (level, rows, texts) in diagnostic_events(diagnostics, signatures).items():
        columns.send_events(recording, f"{EVENTS}/{kind}/{name}", index, rows, texts, level)


def diagnostic_events(
    diagnostics: Sequence[StepDiagnostics | None] | None, signatures: Sequence[np.ndarray]
) -> dict[str, tuple[str, np.ndarray, list[str]]]:
    """Per kind of event, its text log level and the rows and texts of the events in
    per-step diagnostics (objects or mappings with the fields of
    ``estimators.UpdateDiagnostics``; None at steps without): resampling (DEBUG), new
    landmarks (INFO), gate rejections (DEBUG: a gated filter rejects outliers all the time).
    ``signatures[t]`` are the step's measured signatures in the order the estimator got
    them."""
    present = [row for row, item in enumerate(diagnostics or ()) if item is not None]
    if not present:
        return {}
    items = [diagnostics[row] for row in present]
    if isinstance(items[0], Mapping):
        values = {key: [item.get(key) for item in items] for key in DIAGNOSTIC_KEYS}
    else:
        values = {key: [getattr(item, key, None) for item in items] for key in DIAGNOSTIC_KEYS}
    rows = np.asarray(present, dtype=np.intp)
    resampled = np.array([bool(flag) for flag in values["resampled"]])
    resampling_texts = [
        "particles resampled" + ("" if n_eff is None else f" (N_eff {float(n_eff):.1f} before)")
        for n_eff, flag in zip(values["n_eff"], resampled, strict=True)
        if flag
    ]
    events = {RESAMPLING: ("DEBUG", rows[resampled], resampling_texts)}
    for kind, (level, key, what) in EVENT_KINDS.items():
        flags = [np.zeros(0, dtype=bool) if f is None else np.asarray(f, bool) for f in values[key]]
        lengths = np.array([flag.size for flag in flags])
        flagged = np.concatenate(flags) if flags else np.zeros(0, dtype=bool)
        which = np.unique(np.repeat(np.arange(len(flags)), lengths)[flagged])
        texts = [f"{what} {_listed(signatures[rows[i]], flags[i])}" for i in which]
        events[kind] = (level, rows[which], texts)
    return events


def _listed(signatures: np.ndarray, chosen: np.ndarray) -> str:
    if signatures.shape != chosen.shape:
        return f"({int(chosen.sum())} of the step's measurements)"
    return ", ".join(str(int(value)) for value in signatures[chosen])
