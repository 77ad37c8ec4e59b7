"""Finished runs logged and read back: every entity, a row per step on both timelines, the
estimates on the field with the caller's evaluation as their errors, shorter runs, refusals,
``rerun rrd verify``, and the inspection example end to end."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from slam_env.errors import VizError
from slam_env.evaluation import GroundTruth, evaluate
from slam_env.se2 import apply_to_poses, apply_to_positions
from slam_env.viz.recorded import log_history, log_runs
from tests.slam_env.viz.viz_helpers import (
    OFFSET,
    REPO,
    RERUN_CLI,
    STEPS,
    read_rrd,
    save_recording,
    synthetic_dataset,
    truncated,
)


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
            "/events/marked_points",
            "/events/resampling/fake",
            "/events/gate_rejections/fake",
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


def test_the_drawn_errors_are_the_callers_evaluation_not_one_made_here(tmp_path, dataset, history):
    """Aligned on the trajectory, the fake run's constant offset vanishes: the viewer must plot
    (and place the estimates by) the evaluation it is given."""
    aligned = evaluate(history, GroundTruth.from_dataset(dataset), alignment="trajectory")
    path = save_recording(
        tmp_path / "aligned.rrd",
        lambda rec: log_history("fake", dataset, history, evaluation=aligned, recording=rec),
    )
    rows, _ = read_rrd(path)
    errors = np.array([row["Scalars:scalars"][0] for row in rows["/errors/position/fake"]])
    np.testing.assert_allclose(errors, aligned.position_error[np.isfinite(aligned.position_error)])
    assert errors.max() < 1e-6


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


def test_a_shorter_run_is_logged_over_the_part_of_the_dataset_it_covered(
    tmp_path, dataset, history
):
    short = truncated(history, 20)
    evaluation = evaluate(short, GroundTruth.from_dataset(dataset, 20))
    path = save_recording(
        tmp_path / "short.rrd",
        lambda rec: log_runs(
            dataset, {"fake": short}, evaluations={"fake": evaluation}, recording=rec
        ),
    )
    rows, _ = read_rrd(path)
    assert len(rows["/field/truth/body"]) == 20
    assert len(rows["/field/estimators/fake/pose"]) == 20


def test_a_run_longer_than_its_dataset_and_an_empty_name_are_refused(dataset, history, evaluation):
    with pytest.raises(VizError, match="1 to 20 steps"):
        log_history("x", synthetic_dataset(steps=20), history, evaluation=evaluation)
    with pytest.raises(VizError, match="non-empty"):
        log_history("", dataset, history, evaluation=evaluation)


def test_a_missing_or_misfitting_evaluation_is_refused(dataset, history, evaluation):
    short = evaluate(truncated(history, 20), GroundTruth.from_dataset(dataset, 20))
    with pytest.raises(VizError, match="expected one of 60 steps"):
        log_history("x", dataset, history, evaluation=short)
    with pytest.raises(VizError, match=r"missing \['fake'\]"):
        log_runs(dataset, {"fake": history}, evaluations={"other": evaluation})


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
        env=os.environ | {"PYTHONPATH": str(REPO)},  # this checkout's code, not an installed one
    )
    assert result.returncode == 0, result.stderr
    assert f"rerun {target}" in result.stdout
    rows, _ = read_rrd(target)
    for name in ("odometry_mapper", "ekf", "fastslam2"):
        assert len(rows[f"/field/estimators/{name}/pose"]) == 61, name
