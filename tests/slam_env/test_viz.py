"""Rerun logging: the geometry it draws, what a saved recording holds when read back, the CLI
plumbing, the live Gymnasium wrapper and the example script."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

import scenarios
from estimators import SlamEstimate
from estimators.base import UpdateDiagnostics
from slam_env import dataset as dataset_module
from slam_env import viz
from slam_env.dataset import Dataset
from slam_env.errors import VizError
from slam_env.evaluation import GroundTruth, HistoryRecorder, evaluate
from slam_env.se2 import (
    apply_to_poses,
    apply_to_positions,
    inverse_of_pose,
    relative_motion,
    wrap_angles,
)

REPO = Path(__file__).resolve().parents[2]
RERUN_CLI = Path(sys.executable).with_name("rerun")
STEPS = 60
SLOTS = 8
DT = 0.1
MISIDENTIFIED_STEP = 7
UNIDENTIFIED_STEP = 9
MARKER_STEP = 12
RESAMPLED_STEP = 5
OFFSET = np.array([0.05, -0.02, 0.01])  # the fake estimator's error, map frame


# ------------------------------------------------------------------------------ test data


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


def offset_history(dataset: Dataset, particles: int = 30):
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


@pytest.fixture(scope="module")
def dataset() -> Dataset:
    return synthetic_dataset()


@pytest.fixture(scope="module")
def history(dataset):
    return offset_history(dataset)


def save_recording(path: Path, log) -> Path:
    """Run ``log(recording)`` on a fresh recording saved to ``path``."""
    recording = rr.RecordingStream(viz.APPLICATION_ID)
    recording.save(path, default_blueprint=viz.default_blueprint())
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


@pytest.fixture(scope="module")
def recording_file(tmp_path_factory, dataset, history) -> Path:
    path = tmp_path_factory.mktemp("viz") / "run.rrd"
    return save_recording(path, lambda rec: viz.log_runs(dataset, {"fake": history}, recording=rec))


@pytest.fixture(scope="module")
def recorded(recording_file):
    return read_rrd(recording_file)


# ------------------------------------------------------------------------------ geometry


def test_covariance_ellipses_lie_at_the_requested_mahalanobis_distance():
    rng = np.random.default_rng(1)
    factors = rng.normal(size=(5, 2, 2))
    covariances = factors @ np.swapaxes(factors, 1, 2) + 1e-3 * np.eye(2)
    means = rng.normal(size=(5, 2))
    outlines = viz.covariance_ellipses(means, covariances, scale=2.0, points=40)
    assert outlines.shape == (5, 40, 2)
    offsets = outlines - means[:, None, :]
    distances = np.einsum("npi,nij,npj->np", offsets, np.linalg.inv(covariances), offsets)
    np.testing.assert_allclose(distances, 4.0, rtol=1e-9)
    np.testing.assert_allclose(outlines[:, 0], outlines[:, -1])


def test_a_rotated_covariance_ellipse_is_long_along_its_principal_axis():
    angle = np.deg2rad(30.0)
    axis = np.array([np.cos(angle), np.sin(angle)])
    covariance = 0.09 * np.outer(axis, axis) + 0.0001 * np.eye(2)
    outline = viz.covariance_ellipses(np.zeros((1, 2)), covariance[None])[0]
    farthest = outline[np.argmax(np.hypot(outline[:, 0], outline[:, 1]))]
    assert abs(abs(farthest @ axis) - 2 * np.sqrt(0.09 + 0.0001)) < 1e-3


def test_dead_reckoning_of_exact_odometry_is_the_truth(dataset):
    poses = dataset.infos["pose"]
    reckoned = viz.integrate_odometry(poses[0], dataset.observations["odometry"])
    np.testing.assert_allclose(reckoned, poses, atol=1e-9)


def test_robot_outline_and_camera_cone_are_placed_at_the_pose():
    poses = np.array([[1.0, 2.0, np.pi / 2]])
    outline = viz.robot_outlines(poses, length=0.3, width=0.1)[0]
    np.testing.assert_allclose(outline[2], [1.0, 2.0 + 0.15 + 0.05], atol=1e-12)  # the nose
    np.testing.assert_allclose(outline[0], outline[-1])
    cone = viz.fov_cones(poses[:, :2], np.array([0.0]), np.deg2rad(60.0), 2.0)[0]
    np.testing.assert_allclose(cone[0], [1.0, 2.0])
    np.testing.assert_allclose(cone[-1], [1.0, 2.0])
    arc = cone[1:-1] - [1.0, 2.0]
    np.testing.assert_allclose(np.hypot(arc[:, 0], arc[:, 1]), 2.0)
    np.testing.assert_allclose(np.arctan2(arc[[0, -1], 1], arc[[0, -1], 0]), np.deg2rad([-30, 30]))


def test_rays_are_classified_against_the_true_signature():
    classes = viz.ray_classes(np.array([3, 2, -1, 4]), np.array([3, 3, 1, -1]))
    assert list(classes) == ["correct", "misidentified", "unidentified", "unverified"]


def test_an_unknown_pole_colour_is_a_clear_error():
    layout = viz.FieldLayout.from_scenario(scenarios.load("gutmann"))
    bad = viz.FieldLayout(**{**layout.__dict__, "pole_colors": (("mauve", "blue"),) * 6})
    with pytest.raises(VizError, match="mauve"):
        viz.log_field(bad, recording=rr.RecordingStream("viz_test_unused"))


# ------------------------------------------------------------------------------ recording


def test_the_recording_holds_every_entity(recorded):
    rows, static = recorded
    assert {
        "/field/boundary",
        "/field/lines",
        "/field/poles/top",
        "/field/poles/bottom",
        "/field/marked_points",
    } <= static
    expected = (
        {
            "/field/truth/body",
            "/field/truth/head",
            "/field/truth/fov",
            "/field/truth/trail",
            "/field/observations/rays",
            "/field/dead_reckoning/pose",
            "/field/dead_reckoning/trail",
            "/events",
            "/events/fake",
            "/errors/nees/chi2_lower",
            "/errors/nees/chi2_upper",
        }
        | {
            f"/field/estimators/fake/{part}"
            for part in (
                "pose",
                "covariance",
                "trail",
                "particles",
                "landmarks",
                "landmark_covariances",
            )
        }
        | {f"/errors/{metric}/fake" for metric in ("position", "heading", "landmarks", "nees")}
    )
    assert expected <= set(rows)


def test_every_per_step_entity_has_a_row_per_step_on_both_timelines(recorded, dataset):
    rows, _ = recorded
    for path in (
        "/field/truth/body",
        "/field/observations/rays",
        "/field/dead_reckoning/pose",
        "/field/estimators/fake/pose",
        "/field/estimators/fake/particles",
        "/field/estimators/fake/landmarks",
        "/errors/position/fake",
    ):
        assert [row["step"] for row in rows[path]] == list(range(STEPS)), path
        times = np.array([row["sim_time"] for row in rows[path]])
        np.testing.assert_allclose(times, dataset.infos["time"], atol=1e-6)


def test_the_logged_true_pose_is_the_datasets(recorded, dataset):
    rows, _ = recorded
    poses = dataset.infos["pose"]
    head = rows["/field/truth/head"]
    origins = np.array([row["Arrows2D:origins"][0] for row in head])
    np.testing.assert_allclose(origins, poses[:, :2], atol=1e-6)
    ends = np.array([row["LineStrips2D:strips"][0][1] for row in rows["/field/truth/trail"]])
    np.testing.assert_allclose(ends, poses[:, :2], atol=1e-6)
    vectors = np.array([row["Arrows2D:vectors"][0] for row in head])
    directions = poses[:, 2] + dataset.observations["head_pan"][:, 0]
    np.testing.assert_allclose(
        np.arctan2(vectors[:, 1], vectors[:, 0]), wrap_angles(directions), atol=1e-6
    )


def test_rays_end_at_the_observed_poles_and_carry_their_class(recorded, dataset):
    rows, _ = recorded
    positions = dict(zip(dataset.landmark_ids, dataset.landmark_positions, strict=True))
    rays = rows["/field/observations/rays"]
    for step, row in enumerate(rays):
        valid = dataset.observations["valid"][step].astype(bool)
        truths = dataset.infos["true_signature"][step][valid]
        assert len(row["LineStrips2D:strips"]) == valid.sum()
        for strip, truth in zip(row["LineStrips2D:strips"], truths, strict=True):
            np.testing.assert_allclose(strip[1], positions[truth], atol=1e-5)

    def color_of(step):
        packed = rays[step]["LineStrips2D:colors"][0]
        return tuple(packed.to_bytes(4, "big")[:3])

    assert color_of(MISIDENTIFIED_STEP) == viz.RAY_COLORS["misidentified"]
    assert color_of(UNIDENTIFIED_STEP) == viz.RAY_COLORS["unidentified"]
    assert color_of(0) == viz.RAY_COLORS["correct"]


@pytest.mark.parametrize("compensated", [True, False])
def test_simulated_rays_end_at_the_poles_in_the_frame_the_detections_use(tmp_path, compensated):
    """Noise-free gutmann detections, ten camera frames per step while the robot turns: the
    rays must end at the poles whether the detections are expressed at the step's end
    (motion-compensated) or at their camera frame."""
    overrides = {
        "sensor.range_std_fraction": 0.0,
        "sensor.bearing_std_deg": 0.0,
        "sensor.misidentification_rate": 0.0,
        "sensor.motion_compensation": compensated,
        "max_episode_steps": 150,
    }
    recording = dataset_module.record(scenarios.load("gutmann").with_overrides(overrides), 1)
    assert recording.detections_at_step_end is compensated
    path = save_recording(
        tmp_path / "rays.rrd", lambda rec: viz.log_dataset(recording, recording=rec)
    )
    rows, _ = read_rrd(path)
    positions = dict(zip(recording.landmark_ids, recording.landmark_positions, strict=True))
    ends, poles = [], []
    for row in rows["/field/observations/rays"]:
        step = row["step"]
        valid = recording.observations["valid"][step].astype(bool)
        truths = recording.infos["true_signature"][step][valid]
        ends += [strip[1] for strip in row["LineStrips2D:strips"]]
        poles += [positions[truth] for truth in truths]
    assert len(ends) > 100
    # the compensation uses the commanded motion, which physics follows to a fraction of a mm
    np.testing.assert_allclose(np.array(ends), np.array(poles), atol=2e-3)


def test_estimates_are_drawn_on_the_field_and_errors_are_the_evaluations(
    recorded, dataset, history
):
    rows, _ = recorded
    field_from_map = dataset.infos["pose"][0]
    expected = apply_to_poses(field_from_map, history.poses)
    origins = np.array([row["Arrows2D:origins"][0] for row in rows["/field/estimators/fake/pose"]])
    np.testing.assert_allclose(origins, expected[:, :2], atol=1e-6)
    evaluation = evaluate(history, GroundTruth.from_dataset(dataset))
    errors = np.array([row["Scalars:scalars"][0] for row in rows["/errors/position/fake"]])
    np.testing.assert_allclose(errors, evaluation.position_error, rtol=1e-12)
    np.testing.assert_allclose(errors, np.hypot(*OFFSET[:2]), rtol=1e-9)
    nees_rows = rows["/errors/nees/fake"]
    finite = np.isfinite(evaluation.nees)
    assert [row["step"] for row in nees_rows] == list(np.flatnonzero(finite))
    landmarks = rows["/field/estimators/fake/landmarks"][-1]
    labels = [int(label) for label in landmarks["Points2D:labels"]]
    mapped = dict(zip(labels, landmarks["Points2D:positions"], strict=True))
    true = dict(zip(dataset.landmark_ids, dataset.landmark_positions, strict=True))
    for label, position in mapped.items():
        offset_in_field = apply_to_positions(np.r_[0.0, 0.0, field_from_map[2]], OFFSET[:2])
        np.testing.assert_allclose(position, true[label] + offset_in_field, atol=1e-5)


def test_particle_radii_grow_with_weight(recorded, history):
    rows, _ = recorded
    row = rows["/field/estimators/fake/particles"][3]
    radii = np.array(row["Points2D:radii"])
    weights = history.weights[3]
    assert len(radii) == len(weights)
    assert np.argmax(radii) == np.argmax(weights) and np.argmin(radii) == np.argmin(weights)
    assert np.all(np.diff(radii[np.argsort(weights)]) >= 0)


def test_events_tell_markers_resampling_and_gate_rejections(recorded):
    rows, _ = recorded
    markers = rows["/events"]
    assert [row["step"] for row in markers] == [MARKER_STEP]
    assert "M1" in markers[0]["TextLog:text"][0]
    texts = {
        row["step"]: (row["TextLog:text"][0], row["TextLog:level"][0])
        for row in rows["/events/fake"]
    }
    assert "resampled" in texts[RESAMPLED_STEP][0]
    assert (
        "gate rejected" in texts[MISIDENTIFIED_STEP][0] and texts[MISIDENTIFIED_STEP][1] == "WARN"
    )


def _arrow(batch) -> list:
    return batch.as_arrow_array().to_pylist()


def test_the_default_blueprint_shows_the_field_large_beside_errors_and_events(recorded):
    rows, static = recorded
    layout = viz.FieldLayout.from_scenario(scenarios.load("gutmann"))
    blueprint = viz.default_blueprint(layout, ["fake"])
    root = blueprint.root_container
    assert isinstance(root, rrb.Horizontal) and len(root.contents) == 2
    field, side = root.contents
    shares = dict(zip(("field", "side"), root.column_shares, strict=True))
    assert shares["field"] > shares["side"], "the field view takes the larger column"

    assert isinstance(field, rrb.Spatial2DView) and (field.origin, field.contents) == (
        "/",
        "/field/**",
    )
    assert {path for path in static | set(rows) if path.startswith("/field/")}, "nothing drawn"
    ((bounds,),) = [_arrow(field.properties["VisualBounds2D"].range)]
    half_length, half_width = layout.length / 2, layout.width / 2
    assert bounds["x_range"][0] < -half_length and bounds["x_range"][1] > half_length
    assert bounds["y_range"][0] < -half_width and bounds["y_range"][1] > half_width
    trails = {"field/truth/trail", "field/dead_reckoning/trail", "field/estimators/fake/trail"}
    assert set(field.visualizer_overrides) == trails
    assert {f"/{path}" for path in trails} <= set(rows), "the overrides name logged entities"
    for ranges in field.visualizer_overrides.values():
        assert {r["timeline"] for r in _arrow(ranges.ranges)} == {viz.STEP, viz.SIM_TIME}
        assert all(r["range"]["start"] is None for r in _arrow(ranges.ranges))  # from the start

    assert isinstance(side, rrb.Vertical)
    *plots, events = side.contents
    assert isinstance(events, rrb.TextLogView) and events.origin == "events"
    assert "/events" in rows
    tabs, *series = plots
    assert isinstance(tabs, rrb.Tabs)
    series = [*tabs.contents, *series]
    assert all(isinstance(view, rrb.TimeSeriesView) for view in series)
    origins = [view.origin for view in series]
    assert origins == ["errors/position", "errors/heading", "errors/landmarks", "errors/nees"]
    for origin in origins:
        assert f"/{origin}/fake" in rows, f"{origin} shows the logged series"
    for panel in (blueprint.blueprint_panel, blueprint.selection_panel, blueprint.time_panel):
        assert panel.state == "collapsed"

    without_estimators = viz.default_blueprint().root_container
    assert [type(view) for view in without_estimators.contents[1].contents] == [rrb.TextLogView]


def test_rerun_verifies_the_saved_file(recording_file, tmp_path):
    private = os.environ | {
        "XDG_CONFIG_HOME": str(tmp_path / "config"),
        "XDG_DATA_HOME": str(tmp_path / "data"),
    }
    for command in (["analytics", "disable"], ["rrd", "verify", str(recording_file)]):
        result = subprocess.run(
            [str(RERUN_CLI), *command], capture_output=True, text=True, timeout=120, env=private
        )
        assert result.returncode == 0, result.stderr
    assert "1 file verified without error" in result.stdout + result.stderr


def truncated(history, steps: int):
    """The first ``steps`` rows of a History."""
    fields = {
        key: value[:steps] if isinstance(value, np.ndarray) and key != "landmark_ids" else value
        for key, value in history.__dict__.items()
    }
    fields["diagnostics"] = history.diagnostics[:steps]
    return type(history)(**fields)


def test_a_shorter_run_is_logged_over_the_part_of_the_dataset_it_covered(
    tmp_path, dataset, history
):
    short = truncated(history, 20)
    path = save_recording(
        tmp_path / "short.rrd", lambda rec: viz.log_runs(dataset, {"fake": short}, recording=rec)
    )
    rows, _ = read_rrd(path)
    assert len(rows["/field/truth/body"]) == 20
    assert len(rows["/field/estimators/fake/pose"]) == 20


def test_a_run_longer_than_its_dataset_and_an_empty_name_are_refused(dataset, history):
    with pytest.raises(VizError, match="1 to 20 steps"):
        viz.log_history("x", synthetic_dataset(steps=20), history)
    with pytest.raises(VizError, match="non-empty"):
        viz.log_history("", dataset, history)


def test_labels_become_entity_names():
    assert viz.entity_name("fastslam2(n_particles=50)/x") == "fastslam2_n_particles_50__x"
    assert viz.entity_name("my.filter-2") == "my.filter-2"


# ------------------------------------------------------------------------------ CLI plumbing


def rerun_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser()
    viz.add_rerun_args(parser)
    return parser


def test_without_rerun_flags_the_session_does_nothing(tmp_path):
    args = rerun_parser().parse_args([])
    assert not viz.rerun_requested(args)
    with viz.rerun_session(args) as recording:
        assert recording is None
    assert list(tmp_path.iterdir()) == []


def test_save_writes_the_recording_atomically(tmp_path, dataset):
    target = tmp_path / "out.rrd"
    args = rerun_parser().parse_args(["--save", str(target)])
    assert viz.rerun_requested(args)
    with viz.rerun_session(args, blueprint=viz.default_blueprint()) as recording:
        viz.log_dataset(dataset, recording=recording)
        assert not target.exists()
    rows, static = read_rrd(target)
    assert "/field/poles/top" in static and len(rows["/field/truth/body"]) == STEPS

    failing = tmp_path / "failing.rrd"
    args = rerun_parser().parse_args(["--save", str(failing)])
    with pytest.raises(RuntimeError), viz.rerun_session(args):
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == [target]


def test_a_file_recording_holds_everything_once_closed(tmp_path, dataset):
    path = tmp_path / "file.rrd"
    with viz.file_recording(path) as recording:
        viz.log_dataset(dataset, recording=recording)
    rows, static = read_rrd(path)
    assert "/field/poles/top" in static and len(rows["/field/truth/body"]) == STEPS


def test_an_interrupted_file_recording_leaves_no_file(tmp_path, dataset):
    with pytest.raises(RuntimeError), viz.file_recording(tmp_path / "file.rrd") as recording:
        viz.log_dataset(dataset, recording=recording)
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_the_rerun_flags_follow_rerun_conventions():
    args = rerun_parser().parse_args(["--spawn"])
    assert args.spawn and viz.rerun_requested(args)
    args = rerun_parser().parse_args(["--connect", "--url", "rerun+http://127.0.0.1:9876/proxy"])
    assert args.connect and viz.rerun_requested(args)


def test_the_rerun_flags_are_exactly_those_of_rr_script_add_args():
    def described(parser: argparse.ArgumentParser) -> list[tuple]:
        return [
            (type(a), a.option_strings, a.dest, a.default, a.type, a.nargs, a.const, a.help)
            for a in parser._actions
            if a.option_strings != ["-h", "--help"]
        ]

    ours = described(rerun_parser())
    rerun_own = argparse.ArgumentParser()
    rr.script_add_args(rerun_own)
    rerun_own.add_argument(
        "--spawn", action="store_true", help="Start a native Rerun Viewer and log to it"
    )
    assert ours == described(rerun_own)


def test_building_the_command_line_imports_no_rerun():
    code = (
        "import sys\n"
        "from slam_env.cli import build_parser\n"
        "build_parser().parse_args(['compare', '--scenario', 'gutmann', '--save', 'x.rrd'])\n"
        "assert 'rerun' not in sys.modules and 'slam_env.viz' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


# ------------------------------------------------------------------------------ live wrapper


def test_the_wrapper_logs_a_live_loop_and_drives_estimators(tmp_path):
    import gymnasium

    import estimators
    import slam_env

    recording = rr.RecordingStream(viz.APPLICATION_ID)
    path = tmp_path / "live.rrd"
    recording.save(path)
    env = viz.RerunLogger(
        gymnasium.make("slam_env/AiboField-v0", scenario="thesis_synthetic"),
        recording=recording,
        estimators={"ekf": estimators.make("ekf"), "fastslam2": estimators.make("fastslam2")},
        max_particles=25,
    )
    observation, info = env.reset(seed=3)
    pilot = slam_env.autopilot(env)
    poses, odometry = [info["pose"].copy()], [observation["odometry"].copy()]
    for _ in range(40):
        observation, _, _, _, info = env.step(pilot(info))
        poses.append(info["pose"].copy())
        odometry.append(observation["odometry"].copy())
    env.close()
    recording.flush()
    recording.disconnect()

    rows, static = read_rrd(path)
    assert "/field/poles/top" in static
    origins = np.array([row["Arrows2D:origins"][0] for row in rows["/field/truth/head"]])
    np.testing.assert_allclose(origins, np.array(poses)[:, :2], atol=1e-6)
    reckoned = viz.integrate_odometry(poses[0], np.array(odometry))
    logged = np.array([row["Arrows2D:origins"][0] for row in rows["/field/dead_reckoning/pose"]])
    np.testing.assert_allclose(logged, reckoned[:, :2], atol=1e-6)
    for name in ("ekf", "fastslam2"):
        assert [row["step"] for row in rows[f"/errors/position/{name}"]] == list(range(41))
        assert len(rows[f"/field/estimators/{name}/pose"]) == 41
    particles = rows["/field/estimators/fastslam2/particles"][-1]["Points2D:positions"]
    assert len(particles) == 25


# ------------------------------------------------------------------------------ example


def test_the_inspection_example_saves_a_recording_and_says_how_to_open_it(tmp_path):
    target = tmp_path / "inspection.rrd"
    result = subprocess.run(
        [
            sys.executable,
            str(REPO / "examples" / "rerun_inspection.py"),
            "--steps",
            "60",
            "--save",
            str(target),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert f"rerun {target}" in result.stdout
    rows, _ = read_rrd(target)
    for name in ("odometry_mapper", "ekf", "fastslam2"):
        assert len(rows[f"/field/estimators/{name}/pose"]) == 61, name
