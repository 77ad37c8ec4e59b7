"""Recorded datasets against the live env: the replay is indistinguishable from the simulator,
an estimator gives the same estimate on both, and the same seed gives the same file."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import estimators
import scenarios
import slam_env
import slam_env.cli
from slam_env.dataset import load, record
from slam_env.errors import DatasetError, ResourceLimitError
from slam_env.experiments import drive
from tests.slam_env.dataset.dataset_helpers import assert_same_dataset

STEPS = 150


def short(name: str) -> scenarios.Scenario:
    return scenarios.load(name).with_overrides({"max_episode_steps": STEPS})


def live_pairs(scenario, seed):
    """The live env's (observation, info) pairs under the autopilot, lazily."""
    env = gymnasium.make(slam_env.ENV_ID, scenario=scenario)
    try:
        pilot = slam_env.autopilot(env)
        observation, info = env.reset(seed=seed)
        yield observation, info
        while True:
            observation, _, terminated, truncated, info = env.step(pilot(info))
            yield observation, info
            if terminated or truncated:
                return
    finally:
        env.close()


@pytest.fixture(scope="module", params=scenarios.names())
def recorded(request):
    scenario = short(request.param)
    return scenario, record(scenario, 5)


def test_replay_is_the_live_stream(recorded):
    scenario, ds = recorded
    env = gymnasium.make(slam_env.ENV_ID, scenario=scenario)
    space = env.observation_space
    env.close()
    live = list(live_pairs(scenario, 5))
    replay = list(ds.steps())
    assert len(replay) == len(live) == len(ds) == STEPS + 1
    for index, ((obs, info), (live_obs, live_info)) in enumerate(zip(replay, live, strict=True)):
        assert space.contains(obs), index
        assert list(obs) == list(live_obs) and list(info) == list(live_info)
        for key, value in live_obs.items():
            assert obs[key].dtype == value.dtype and obs[key].shape == value.shape
            assert obs[key].tobytes() == value.tobytes(), (index, key)
        for key, value in live_info.items():
            assert type(info[key]) is type(value), (index, key)
            np.testing.assert_array_equal(info[key], value)


def test_contents(recorded):
    scenario, ds = recorded
    assert ds.kind == "simulated" and ds.seed == 5 and ds.dt == scenario.dt
    assert ds.scenario == scenario
    assert ds.max_detections == scenario.sensor.max_detections
    landmarks = scenario.field.all_landmarks
    np.testing.assert_array_equal(ds.landmark_ids, [p.id for p in landmarks])
    np.testing.assert_array_equal(ds.landmark_positions, [p.position for p in landmarks])
    width = 2 if scenario.robot.kind == "differential" else 3
    assert ds.actions.shape == (STEPS + 1, width) and np.isnan(ds.actions[0]).all()
    assert np.isfinite(ds.actions[1:]).all()
    assert ds.estimator_defaults == scenario.estimators
    assert ds.ground_truth["pose"] == "dense" and ds.ground_truth["landmarks"] is True
    assert ds.metadata["software"]["gymnasium"] == gymnasium.__version__


def test_round_trip_rebuilds_the_scenario(recorded, tmp_path):
    scenario, ds = recorded
    loaded = load(ds.save(tmp_path / "recorded.npz"))
    assert_same_dataset(ds, loaded)
    assert loaded.scenario == scenario


@pytest.mark.parametrize("name", ["ekf", "fastslam2"])
def test_estimate_on_replay_equals_live_run(recorded, name):
    scenario, ds = recorded
    params = {**scenario.estimators.get(name, {})}
    if "n_particles" in estimators.parameters(name):
        params["n_particles"] = 20
    on_replay = list(drive(estimators.make(name, **params), ds.steps(), seed=11))
    on_live = list(drive(estimators.make(name, **params), live_pairs(scenario, 5), seed=11))
    assert len(on_replay) == len(on_live) == len(ds)
    for index in (0, len(ds) // 2, len(ds) - 1):
        replayed, live = on_replay[index], on_live[index]
        np.testing.assert_array_equal(replayed.pose, live.pose)
        np.testing.assert_array_equal(replayed.pose_cov, live.pose_cov)
        np.testing.assert_array_equal(replayed.landmark_ids, live.landmark_ids)
        np.testing.assert_array_equal(replayed.landmarks, live.landmarks)
    assert on_replay[-1].landmark_ids.size > 0  # the run saw poles: the test compares maps


def test_same_seed_same_file_different_seed_differs(tmp_path):
    scenario = short("thesis_synthetic")
    first = record(scenario, 21)
    second = record(scenario, 21)
    assert_same_dataset(first, second)
    assert (
        first.save(tmp_path / "a.npz").read_bytes() == second.save(tmp_path / "b.npz").read_bytes()
    )
    other = record(scenario, 22)
    assert not np.array_equal(first.observations["odometry"], other.observations["odometry"])


def test_by_name_with_progress(capsys):
    ds = record(
        scenarios.load("thesis_synthetic").with_overrides({"max_episode_steps": 3}),
        0,
        progress=True,
    )
    assert len(ds) == 4
    assert "step" in capsys.readouterr().err


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_bad_seed(seed):
    with pytest.raises(DatasetError, match="seed: expected an integer"):
        record("thesis_synthetic", seed)


def test_bad_scenario_argument():
    with pytest.raises(DatasetError, match="scenario: expected"):
        record(42, 0)
    with pytest.raises(scenarios.ScenarioError):
        record("no_such_scenario", 0)


def test_a_recording_too_large_for_the_machine_is_refused_before_the_env_is_made(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("the env was made before the memory was checked")

    monkeypatch.setattr("slam_env.dataset.recording.gymnasium.make", forbidden)
    huge = scenarios.load("gutmann").with_overrides({"max_episode_steps": 10**12})
    with pytest.raises(ResourceLimitError) as caught:
        record(huge, 0)
    message = str(caught.value)
    assert message.startswith(
        "recording 1,000,000,000,000 steps of scenario 'gutmann' with 32 detection slots "
        "needs about 11,028 TB of memory, more than the "
    )
    assert message.endswith("; lower max_episode_steps or sensor.max_detections")
    monkeypatch.setenv("SLAM_ENV_MEMORY_LIMIT", "100K")
    with pytest.raises(ResourceLimitError, match="SLAM_ENV_MEMORY_LIMIT=100K"):
        record(short("thesis_synthetic"), 0)


def test_detections_beyond_the_slots_are_counted_in_the_info_and_the_metadata(capsys, tmp_path):
    scenario = short("gutmann").with_overrides({"sensor.max_detections": 1})
    recorded = record(scenario, 0)
    per_step = recorded.infos["dropped_detections"]
    assert per_step.shape == (STEPS + 1,) and per_step.sum() > 0
    assert recorded.dropped_detections == int(per_step.sum())
    assert recorded.metadata["counts"]["dropped_detections"] == int(per_step.sum())
    assert f"{int(per_step.sum()):,} more dropped" in recorded.describe()
    full = record(short("gutmann"), 0)
    assert full.dropped_detections == 0 and "dropped" not in full.describe()
    # every detection is either in a slot or counted: the full K keeps what K = 1 dropped
    assert (
        recorded.metadata["counts"]["detections"] + recorded.dropped_detections
        == (full.metadata["counts"]["detections"])
    )

    output = tmp_path / "k1.npz"
    arguments = ["generate", "--scenario", "gutmann", "--seed", "0", "--output", str(output)]
    arguments += ["--set", f"max_episode_steps={STEPS}", "--set", "sensor.max_detections=1"]
    assert slam_env.cli.main(arguments) == 0
    note = capsys.readouterr().out.splitlines()[-1]
    assert note.startswith(f"note: {recorded.dropped_detections:,} detections were dropped")
    assert "sensor.max_detections = 1" in note


def test_a_shipped_scenario_is_embedded_by_name_a_file_by_its_path(tmp_path):
    recorded = record(short("thesis_synthetic"), 0)
    assert recorded.metadata["scenario"]["source"] == "thesis_synthetic (with overrides)"
    plain = scenarios.load("thesis_synthetic")
    assert plain.source == "thesis_synthetic", "not this checkout's path of the file"
    copy = tmp_path / "mine.toml"
    copy.write_text(scenarios.load("thesis_synthetic").text.replace("4000", "2", 1))
    assert record(copy, 0).metadata["scenario"]["source"] == str(copy)


def test_error_models_truth_is_recorded_and_declared_only_where_they_are_on(tmp_path):
    models = {
        "sensor.clutter": {"rate": 0.3, "identified_fraction": 0.5},
        "sensor.outliers": {"rate": 0.1, "range_std_fraction": 0.3, "bearing_std_deg": 5.0},
        "odometry.gaps": {"rate": 0.5, "mode": "lost", "mean_length": 2.0},
        "robot.kind": "differential",
    }
    scenario = short("thesis_synthetic").with_overrides(models)
    ds = record(scenario, 2)
    ds.save(tmp_path / "models.npz")
    ds = load(tmp_path / "models.npz")
    declared = {key for key, value in ds.ground_truth.items() if value == "simulated"}
    assert {"detection_outlier", "odometry_gap", "odometry_ungapped"} <= declared
    assert not {"detection_range_bias", "odometry_motion_kind", "odometry_correlated"} & set(
        ds.ground_truth
    )
    assert (ds.infos["true_signature"] == -2).sum() > 20  # clutter, kept as -2
    assert ds.actions.shape == (STEPS + 1, 2)  # a differential robot: (forward, turn)
    replay = list(ds.steps())
    live = list(live_pairs(scenario, 2))
    for (obs, info), (live_obs, live_info) in zip(replay, live, strict=True):
        assert info["odometry_gap"] == live_info["odometry_gap"]
        np.testing.assert_array_equal(obs["odometry"], live_obs["odometry"])
    plain = record(short("thesis_synthetic"), 2)
    assert set(plain.ground_truth) == {
        "pose",
        "heading",
        "landmarks",
        "detection_pose",
        "true_signature",
        "time",
    }
