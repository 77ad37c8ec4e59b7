"""What each kind of entity draws, read back from saved recordings: the field, the truth, the
observation rays, particles, events, entity names."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

import scenarios
from scenarios.worlds import landmark_field
from slam_env import dataset as dataset_module
from slam_env.dataset import record
from slam_env.errors import VizError
from slam_env.se2 import wrap_angles
from slam_env.viz.entities import entity_name, log_field
from slam_env.viz.layout import FieldLayout
from slam_env.viz.recorded import log_dataset
from slam_env.viz.style import FIELD_COLOR, RAY_COLORS
from tests.slam_env.viz.viz_helpers import (
    MARKER_STEP,
    MISIDENTIFIED_STEP,
    RESAMPLED_STEP,
    UNIDENTIFIED_STEP,
    read_rrd,
    save_recording,
    static_rows,
)

EVENT_PATHS = [f"{kind}/fake" for kind in ("resampling", "new_landmarks", "gate_rejections")]


def test_an_unknown_pole_colour_is_a_clear_error():
    layout = FieldLayout.from_scenario(scenarios.load("gutmann"))
    bad = FieldLayout(**{**layout.__dict__, "pole_colors": (("mauve", "blue"),) * 6})
    with pytest.raises(VizError, match="mauve"):
        log_field(bad, recording=rr.RecordingStream("viz_test_unused"))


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

    assert color_of(MISIDENTIFIED_STEP) == RAY_COLORS["misidentified"]
    assert color_of(UNIDENTIFIED_STEP) == RAY_COLORS["unidentified"]
    assert color_of(0) == RAY_COLORS["correct"]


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
    path = save_recording(tmp_path / "rays.rrd", lambda rec: log_dataset(recording, recording=rec))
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


def test_particle_radii_grow_with_weight(recorded, history):
    rows, _ = recorded
    row = rows["/field/estimators/fake/particles"][3]
    radii = np.array(row["Points2D:radii"])
    weights = history.weights[3]
    assert len(radii) == len(weights)
    assert np.argmax(radii) == np.argmax(weights) and np.argmin(radii) == np.argmin(weights)
    assert np.all(np.diff(radii[np.argsort(weights)]) >= 0)


def test_events_tell_markers_resampling_and_gate_rejections_one_entity_per_kind(recorded):
    """Events can be shown or hidden by kind; only marked points and new landmarks are INFO:
    a gated filter rejects outliers all the time, which is no warning."""
    rows, _ = recorded

    def events(kind: str) -> dict[int, tuple[str, str]]:
        return {
            row["step"]: (row["TextLog:text"][0], row["TextLog:level"][0])
            for row in rows[f"/events/{kind}"]
        }

    markers = events("marked_points")
    assert list(markers) == [MARKER_STEP]
    assert "M1" in markers[MARKER_STEP][0] and markers[MARKER_STEP][1] == "INFO"
    resampling = events("resampling/fake")
    assert list(resampling) == [RESAMPLED_STEP] and resampling[RESAMPLED_STEP][1] == "DEBUG"
    assert "resampled" in resampling[RESAMPLED_STEP][0]
    rejections = events("gate_rejections/fake")
    assert list(rejections) == [MISIDENTIFIED_STEP]
    assert "gate rejected" in rejections[MISIDENTIFIED_STEP][0]
    assert rejections[MISIDENTIFIED_STEP][1] == "DEBUG"
    assert {path for path in rows if path.startswith("/events")} <= {
        f"/events/{kind}" for kind in ("marked_points", *EVENT_PATHS)
    }


def test_labels_become_entity_names():
    assert entity_name("fastslam2(n_particles=50)/x") == "fastslam2_n_particles_50__x"
    assert entity_name("my.filter-2") == "my.filter-2"


def test_uncoloured_landmarks_are_drawn_in_the_field_colour_beside_coloured_poles(tmp_path):
    points = {"ids": [10, 11], "positions": [[0.5, 0.5], [-0.5, 0.5]]}
    scenario = scenarios.load("thesis_synthetic").with_overrides({"field.landmarks": points})
    layout = FieldLayout.from_scenario(scenario)
    path = save_recording(tmp_path / "field.rrd", lambda rec: log_field(layout, recording=rec))
    bottom = static_rows(path)["/field/poles/bottom"][0]
    assert bottom["Points2D:labels"][:1] == ["0 blue/magenta"]
    assert bottom["Points2D:labels"][6:] == ["10", "11"]
    packed = int.from_bytes(bytes([*FIELD_COLOR, 255]), "big")
    assert bottom["Points2D:colors"][6:] == [packed, packed]


def test_a_field_of_a_thousand_landmarks_is_logged(tmp_path):
    scenario = landmark_field(scenarios.load("thesis_synthetic"), 1000).with_overrides(
        {"max_episode_steps": 40}
    )
    recorded = record(scenario, 0)
    path = save_recording(tmp_path / "large.rrd", lambda rec: log_dataset(recorded, recording=rec))
    bottom = static_rows(path)["/field/poles/bottom"][0]
    assert len(bottom["Points2D:positions"]) == 1000
    np.testing.assert_allclose(bottom["Points2D:positions"], recorded.landmark_positions)
    rows, _ = read_rrd(path)
    assert len(rows["/field/truth/head"]) == 41
