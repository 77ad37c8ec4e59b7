"""The live Gymnasium wrapper: it logs an env loop and steps estimators beside it."""

from __future__ import annotations

import time

import gymnasium
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import estimators
from slam_env.evaluation import GroundTruth, evaluate
from slam_env.experiments.loop import collect
from slam_env.pilot import autopilot
from slam_env.se2 import integrate_odometry
from slam_env.viz.live import RerunLogger
from slam_env.viz.session import APPLICATION_ID
from tests.slam_env.viz.viz_helpers import read_rrd

ROW_ID = "rerun.controls.RowId"  # unique per row, whatever it holds


def test_the_wrapper_logs_a_live_loop_and_drives_estimators(tmp_path):
    recording = rr.RecordingStream(APPLICATION_ID)
    path = tmp_path / "live.rrd"
    recording.save(path)
    env = RerunLogger(
        gymnasium.make("slam_env/AiboField-v0", scenario="thesis_synthetic"),
        recording=recording,
        estimators={"ekf": estimators.make("ekf"), "fastslam2": estimators.make("fastslam2")},
        max_particles=25,
    )
    observation, info = env.reset(seed=3)
    pilot = autopilot(env)
    poses, odometry = [info["pose"].copy()], [observation["odometry"].copy()]
    pairs = [(dict(observation), dict(info))]
    for _ in range(40):
        observation, _, _, _, info = env.step(pilot(info))
        poses.append(info["pose"].copy())
        odometry.append(observation["odometry"].copy())
        pairs.append((dict(observation), dict(info)))
    env.close()
    recording.flush()
    recording.disconnect()

    rows, static = read_rrd(path)
    assert "/field/poles/top" in static
    origins = np.array([row["Arrows2D:origins"][0] for row in rows["/field/truth/head"]])
    np.testing.assert_allclose(origins, np.array(poses)[:, :2], atol=1e-6)
    reckoned = integrate_odometry(poses[0], np.array(odometry))
    logged = np.array([row["Arrows2D:origins"][0] for row in rows["/field/dead_reckoning/pose"]])
    np.testing.assert_allclose(logged, reckoned[:, :2], atol=1e-6)
    for name in ("ekf", "fastslam2"):
        assert [row["step"] for row in rows[f"/errors/position/{name}"]] == list(range(41))
        assert len(rows[f"/field/estimators/{name}/pose"]) == 41
    particles = rows["/field/estimators/fastslam2/particles"][-1]["Points2D:positions"]
    assert len(particles) == 25

    # the live errors are the evaluation's: the same EKF run offline, scored by evaluate
    offline = collect(estimators.make("ekf"), pairs, seed=3)
    truth = GroundTruth(np.array(poses), np.empty(0, dtype=np.int64), np.empty((0, 2)))
    evaluation = evaluate(offline, truth)
    for metric, expected in (
        ("position", evaluation.position_error),
        ("heading", evaluation.heading_error),
    ):
        logged = np.array([row["Scalars:scalars"][0] for row in rows[f"/errors/{metric}/ekf"]])
        np.testing.assert_allclose(logged, expected, rtol=1e-12, atol=1e-15)


def live_run(path, *, flush_interval, steps=30, pause_at=None):
    """A short gutmann loop with two estimators logged to ``path``; returns the wrapper's
    rows read back while the recording is still open at step ``pause_at`` (or None)."""
    recording = rr.RecordingStream(APPLICATION_ID)
    recording.save(path)
    env = RerunLogger(
        gymnasium.make("slam_env/AiboField-v0", scenario="gutmann"),
        recording=recording,
        estimators={
            "ekf": estimators.make("ekf"),
            "fastslam2": estimators.make("fastslam2", n_particles=20),
        },
        max_particles=10,
        flush_interval=flush_interval,
    )
    _, info = env.reset(seed=5)
    pilot = autopilot(env)
    for _ in range(steps):
        _, _, _, _, info = env.step(pilot(info))
    env.reset(seed=6)  # a second episode: the first one's last rows go out here
    for _ in range(5):
        _, _, _, _, info = env.step(pilot(info))
    env.close()
    recording.flush()
    recording.disconnect()
    return read_rrd(path)


def without_row_ids(rows: list[dict]) -> list[dict]:
    return [{key: value for key, value in row.items() if key != ROW_ID} for row in rows]


def test_buffered_rows_are_the_rows_sent_one_by_one(tmp_path):
    """Rows sent in batches of columns read back exactly as rows sent one at a time, in far
    fewer chunks."""
    one_by_one = live_run(tmp_path / "rows.rrd", flush_interval=0.0)
    batched = live_run(tmp_path / "batched.rrd", flush_interval=60.0)
    assert batched[1] == one_by_one[1]  # the same static entities
    assert batched[0].keys() == one_by_one[0].keys()
    for path, rows in one_by_one[0].items():
        assert without_row_ids(batched[0][path]) == without_row_ids(rows), path
    chunks = {
        name: sum(1 for chunk in RrdReader(str(tmp_path / name)).stream().to_chunks())
        for name in ("rows.rrd", "batched.rrd")
    }
    assert chunks["batched.rrd"] * 5 < chunks["rows.rrd"], chunks


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # read while still being written
def test_buffered_rows_go_out_within_the_interval_while_the_loop_pauses(tmp_path):
    """A row waits at most flush_interval in the buffer, also when no step follows it."""
    recording = rr.RecordingStream(APPLICATION_ID)
    recording.save(tmp_path / "live.rrd")
    env = RerunLogger(
        gymnasium.make("slam_env/AiboField-v0", scenario="thesis_synthetic"),
        recording=recording,
        flush_interval=0.05,
    )
    _, info = env.reset(seed=0)
    pilot = autopilot(env)
    for _ in range(3):
        _, _, _, _, info = env.step(pilot(info))
    deadline = time.monotonic() + 30.0
    rows: dict = {}
    while time.monotonic() < deadline:
        recording.flush()
        try:
            rows, _ = read_rrd(tmp_path / "live.rrd")
        except RuntimeError:  # caught mid-write: a frame's payload not all on disk yet
            rows = {}
        if len(rows.get("/field/truth/head", [])) == 4:
            break
        time.sleep(0.05)
    assert [row["step"] for row in rows["/field/truth/head"]] == [0, 1, 2, 3]
    env.close()
    recording.disconnect()
