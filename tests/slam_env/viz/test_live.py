"""The live Gymnasium wrapper: it logs an env loop and steps estimators beside it."""

from __future__ import annotations

import gymnasium
import numpy as np
import rerun as rr

import estimators
from slam_env.evaluation import GroundTruth, evaluate
from slam_env.experiments.loop import collect
from slam_env.pilot import autopilot
from slam_env.se2 import integrate_odometry
from slam_env.viz.live import RerunLogger
from slam_env.viz.session import APPLICATION_ID
from tests.slam_env.viz.viz_helpers import read_rrd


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
