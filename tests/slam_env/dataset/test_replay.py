"""Command replay (``slam_env.dataset.replay``): without noise and contact the replayed motion
follows the log's own odometry integration to 1 mm, on a synthetic command file (always) and
on a prefix of a real MRCLAM log (where the shared recording is present); the same seed gives
the same bytes; bad logs are refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import scenarios
from slam_env.dataset import Dataset, import_mrclam
from slam_env.dataset.replay import log_frame, log_scenario, replay, with_log_truth
from slam_env.errors import DatasetError
from slam_env.pilot import CommandPilot
from slam_env.se2 import integrate_odometry, wrap_angles
from tests.slam_env.dataset.dataset_helpers import SHARED_MRCLAM, command_log

NOISE_OFF = {
    "odometry.translation_std_fraction": 0.0,
    "odometry.rotation_std_fraction": 0.0,
    "odometry.rotation_std_per_meter": 0.0,
}
STEPS = 300


def without_error_models(name: str = "mrclam") -> scenarios.Scenario:
    scenario = scenarios.load(name)
    odometry = dataclasses.replace(
        scenario.odometry, scale=None, correlated=None, heading_bias=None, gaps=None
    )
    return scenarios.loads(scenarios.dumps(dataclasses.replace(scenario, odometry=odometry)))


def replay_error(log: Dataset, steps: int) -> float:
    """[m] The largest distance between the noise-free replay's true path and the log's
    odometry integrated from its first true pose, over ``steps`` steps."""
    overrides = NOISE_OFF | {"max_episode_steps": steps}
    simulated = replay(without_error_models(), log, 0, overrides=overrides)
    centre = np.asarray(simulated.source["arena_centre"])
    start = np.asarray(log.infos["pose"][0])
    expected = integrate_odometry(start, np.asarray(log.observations["odometry"])[1 : steps + 1])
    walked = np.asarray(simulated.infos["pose"])[1:].copy()
    walked[:, :2] += centre
    assert np.abs(wrap_angles(walked[:, 2] - expected[:, 2])).max() < 0.02
    return float(np.hypot(*(walked[:, :2] - expected[:, :2]).T).max())


def test_replay_follows_synthetic_commands_to_a_millimetre():
    log = command_log()
    assert replay_error(log, STEPS) < 1e-3


@pytest.mark.parametrize("substeps", [1, 3, 4, 10])
def test_command_pilot_makes_the_lagged_body_walk_the_recording(substeps):
    # The body walks (c_(k-1) + (substeps - 1) c_k) / substeps over step k, from c_0 = 0.
    rng = np.random.default_rng(substeps)
    recorded = np.vstack((np.full(2, np.nan), rng.uniform(-0.1, 0.1, (40, 2))))
    pilot = CommandPilot(recorded, substeps)
    sent = np.array([pilot({"time": 0.1 * k}) for k in range(1, 41)])
    previous = np.vstack((np.zeros(2), sent[:-1]))
    walked = (previous + (substeps - 1) * sent) / substeps
    expected = recorded[2:] if substeps == 1 else recorded[1:]
    np.testing.assert_allclose(walked[1:] if substeps == 1 else walked, expected, atol=1e-12)
    # The recursion is bounded: |c| <= substeps / (substeps - 2) max |u| (a geometric series).
    assert np.abs(sent).max() <= 0.1 * (1.0 if substeps == 1 else substeps / (substeps - 2))
    with pytest.raises(IndexError):
        pilot({"time": 4.1})
    assert pilot({"time": 0.0}) == pytest.approx(sent[0])


@pytest.mark.skipif(not SHARED_MRCLAM.is_dir(), reason=f"{SHARED_MRCLAM} is not present")
def test_replay_follows_a_real_log_prefix_to_a_millimetre():
    log = import_mrclam(SHARED_MRCLAM, 2)
    assert replay_error(log, 600) < 1e-3


def test_replay_is_deterministic_and_uses_the_log_arena():
    log = command_log(60)
    first = replay("mrclam", log, 3)
    second = replay("mrclam", log, 3)
    assert first.arrays().keys() == second.arrays().keys()
    for key, value in first.arrays().items():
        np.testing.assert_array_equal(value, second.arrays()[key], err_msg=key)
    assert len(first) == len(log)
    assert first.source["pilot"] == "commands"
    centre, length, width = log_frame(log)
    scenario = log_scenario("mrclam", log)
    assert (scenario.field.length, scenario.field.width) == (length, width)
    np.testing.assert_allclose(
        first.landmark_positions + centre, log.landmark_positions, atol=1e-12
    )


def test_a_replay_scored_on_the_log_steps_with_truth_loses_its_truth_where_the_log_has_none():
    log = command_log(60)
    simulated = replay("mrclam", log, 0)
    assert with_log_truth(simulated, log) is simulated  # the log's truth is whole
    arrays = dict(log.arrays())
    poses = np.array(arrays["infos/pose"])
    poses[40:52] = np.nan
    arrays["infos/pose"] = poses
    gappy = Dataset(arrays, log.metadata)
    masked = with_log_truth(simulated, gappy)
    lost = ~np.isfinite(np.asarray(masked.infos["pose"])).all(axis=1)
    np.testing.assert_array_equal(np.flatnonzero(lost), np.arange(40, 52))
    kept = np.asarray(masked.infos["pose"])[~lost]
    np.testing.assert_array_equal(kept, np.asarray(simulated.infos["pose"])[~lost])
    for key, value in simulated.arrays().items():
        if key != "infos/pose":
            np.testing.assert_array_equal(masked.arrays()[key], value, err_msg=key)


def test_replay_refuses_a_legged_scenario_and_logs_without_commands():
    log = command_log(20)
    with pytest.raises(DatasetError, match="differential"):
        log_scenario("gutmann", log)
    no_commands = Dataset.from_episode(
        kind="simulated",
        observations=dict(log.observations),
        infos=dict(log.infos),
        actions=np.full(log.actions.shape, np.nan),
        landmark_ids=log.landmark_ids,
        landmark_positions=log.landmark_positions,
        dt=log.dt,
        ground_truth=log.ground_truth,
        name="no commands",
        info_types=log.metadata["info_types"],
    )
    with pytest.raises(DatasetError, match="recorded commands"):
        replay("mrclam", no_commands, 0)
