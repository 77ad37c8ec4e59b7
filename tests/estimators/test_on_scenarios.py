"""The estimators on the simulator's shipped scenarios (``thesis_synthetic`` whole, ``gutmann``
shortened to 2,500 of its 8,333 steps), with the scenarios' tuned parameters: every SLAM
estimator converges with robot and landmark errors well below dead reckoning's; with mirror-twin
misidentification switched on, ``gated`` association keeps the map near the clean one while
``known`` degrades. Errors are in the map frame (truth expressed relative to the first true
pose, thesis 2.1)."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

import estimators
import scenarios
from estimators import Measurements

dataset = pytest.importorskip("slam_env.dataset")

SLAM = ("ekf", "fastslam1", "fastslam2")
STEPS = {"thesis_synthetic": None, "gutmann": 2500}


@cache
def recording(name: str, misidentification: float | None = None):
    scenario = scenarios.load(name)
    overrides = {}
    if STEPS[name]:
        overrides["max_episode_steps"] = STEPS[name]
    if misidentification is not None:
        overrides["sensor.misidentification_rate"] = misidentification
    if overrides:
        scenario = scenario.with_overrides(overrides)
    data = dataset.record(scenario, 0)
    observations = data.observations
    measurements = [
        Measurements.from_observation({key: observations[key][t] for key in observations})
        for t in range(len(data))
    ]
    return scenario, observations["odometry"], measurements, data.infos["pose"], data


def in_map_frame(poses: np.ndarray, points: np.ndarray, origin: np.ndarray):
    """Field-frame poses (T, 3) and points (n, 2) in the frame of the pose ``origin``."""
    c, s = math.cos(origin[2]), math.sin(origin[2])
    to_map = np.array([[c, s], [-s, c]])
    return (poses[:, :2] - origin[:2]) @ to_map.T, (points - origin[:2]) @ to_map.T


def errors(name: str, scenario_name: str, misidentification=None, **overrides):
    """(mean robot error, mean landmark error) [m] of estimator ``name`` with the scenario's
    tuned parameters (plus ``overrides``)."""
    scenario, odometry, measurements, true_poses, data = recording(scenario_name, misidentification)
    estimator = estimators.make(name, **{**scenario.estimators.get(name, {}), **overrides})
    estimator.reset(seed=1)
    positions = []
    for t, step in enumerate(measurements):
        if t:
            estimator.predict(odometry[t])
        estimator.update(step)
        positions.append(estimator.estimate().pose[:2])
    truth, poles = in_map_frame(true_poses, data.landmark_positions, true_poses[0])
    robot = float(np.mean(np.linalg.norm(np.array(positions) - truth, axis=1)))
    final = estimator.estimate()
    if not len(final.landmark_ids):
        return robot, math.nan
    index = np.searchsorted(data.landmark_ids, final.landmark_ids)
    landmark = float(np.mean(np.linalg.norm(final.landmarks - poles[index], axis=1)))
    return robot, landmark


@pytest.mark.parametrize("scenario_name", list(STEPS))
@pytest.mark.parametrize("name", SLAM)
def test_converges_well_below_dead_reckoning(name, scenario_name):
    dead_robot, _ = errors("dead_reckoning", scenario_name)
    robot, landmark = errors(name, scenario_name)
    assert robot < 0.5 * dead_robot, (robot, dead_robot)
    assert landmark < 0.1, landmark


@pytest.mark.parametrize("name", SLAM)
def test_gated_association_withstands_misidentification(name):
    """thesis_synthetic with 10% of detections reporting the mirror-twin pole."""
    _, clean = errors(name, "thesis_synthetic")
    _, known = errors(name, "thesis_synthetic", 0.1, association="known")
    _, gated = errors(name, "thesis_synthetic", 0.1, association="gated")
    assert gated < 2.0 * clean + 0.05, (gated, clean)  # FastSLAM varies run to run
    assert known > 2.0 * gated, (known, gated)
