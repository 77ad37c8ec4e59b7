"""The Gymnasium environment: API conformance, registration, determinism, bad input and the
scenarios' statistics."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import scenarios
import slam_env
from slam_env.env import AiboFieldEnv
from slam_env.errors import EnvArgumentError, InvalidActionError, SlamEnvError
from tests.slam_env.sim_episodes import episode


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("name", scenarios.names())
def test_check_env_passes_without_warnings(name, render_mode):
    env = gym.make(slam_env.ENV_ID, scenario=name, render_mode=render_mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(warning.message) for warning in caught] == []


@pytest.mark.parametrize("name", scenarios.names())
def test_make_applies_the_scenarios_own_time_limit(name):
    scenario = scenarios.load(name)
    env = gym.make(slam_env.ENV_ID, scenario=name)
    assert env.spec.max_episode_steps == scenario.max_episode_steps
    assert isinstance(env.unwrapped, AiboFieldEnv)
    short = gym.make(slam_env.ENV_ID, scenario=name, overrides={"max_episode_steps": 3})
    short.reset(seed=0)
    flags = [short.step(np.zeros(short.action_space.shape))[3] for _ in range(3)]
    assert flags == [False, False, True]
    assert short.spec.max_episode_steps == 3


def test_scenario_argument_takes_names_paths_and_scenarios(tmp_path):
    scenario = scenarios.load("thesis_synthetic")
    path = tmp_path / "mine.toml"
    path.write_text(scenario.text)
    for argument in ("thesis_synthetic", path, str(path), scenario):
        env = gym.make(slam_env.ENV_ID, scenario=argument)
        assert env.unwrapped.scenario == scenario
    changed = gym.make(
        slam_env.ENV_ID, scenario=scenario, overrides={"sensor.misidentification_rate": 0.3}
    )
    assert changed.unwrapped.scenario.sensor.misidentification_rate == 0.3
    assert gym.make(slam_env.ENV_ID).unwrapped.scenario.name == "gutmann"
    with pytest.raises(scenarios.ScenarioError, match="unknown scenario"):
        gym.make(slam_env.ENV_ID, scenario="atlantis")
    with pytest.raises(scenarios.ScenarioError, match=r"sensor\.fov_deg"):
        gym.make(slam_env.ENV_ID, overrides={"sensor.fov_deg": 0.0})
    with pytest.raises(scenarios.ScenarioError, match=r"sensor\.motion_compensation"):
        gym.make(slam_env.ENV_ID, overrides={"sensor.motion_compensation": "yes"})
    plain = gym.make(slam_env.ENV_ID, overrides={"sensor.motion_compensation": False})
    assert plain.unwrapped.scenario.sensor.motion_compensation is False
    assert "motion_compensation = false" in plain.unwrapped.scenario.text
    with pytest.raises(EnvArgumentError, match="scenario: expected"):
        AiboFieldEnv(scenario=42)
    with pytest.raises(EnvArgumentError, match="render_mode"):
        AiboFieldEnv(render_mode="human")


@pytest.mark.parametrize("name", scenarios.names())
def test_observation_and_info_follow_the_contract(name):
    env = gym.make(slam_env.ENV_ID, scenario=name)
    capacity = scenarios.load(name).sensor.max_detections
    observation, info = env.reset(seed=0)
    pilot = slam_env.autopilot(env)
    for step in range(50):
        assert observation in env.observation_space
        assert observation["odometry"].shape == (3,) and observation["head_pan"].shape == (1,)
        for key, dtype in (
            ("range", np.float64),
            ("bearing", np.float64),
            ("signature", np.int64),
            ("valid", np.int8),
        ):
            assert observation[key].shape == (capacity,) and observation[key].dtype == dtype
        assert set(info) - set(ERROR_MODEL_INFO) == {
            "pose",
            "time",
            "marker",
            "true_signature",
            "detection_pose",
            "detection_pan",
            "detection_time",
            "dropped_detections",
        }
        assert info["dropped_detections"] == 0, "the shipped K holds every detection"
        assert info["pose"].shape == (3,) and -math.pi < info["pose"][2] <= math.pi
        assert info["detection_pose"].shape == (capacity, 3)
        assert info["detection_pan"].shape == info["detection_time"].shape == (capacity,)
        frames = info["detection_time"][observation["valid"] == 1]
        assert np.all((frames > info["time"] - env.unwrapped.scenario.dt) | (step == 0))
        assert np.all(frames <= info["time"] + 1e-12)
        assert info["time"] == pytest.approx(step * env.unwrapped.scenario.dt)
        assert isinstance(info["marker"], int)
        observation, reward, terminated, truncated, info = env.step(pilot(info))
        assert reward == 0.0 and terminated is False and truncated is False


def _stream(name: str, seed: int, steps: int = 300):
    env = gym.make(slam_env.ENV_ID, scenario=name)
    pilot = slam_env.autopilot(env)
    observation, info = env.reset(seed=seed)
    stream = [observation]
    for _ in range(steps):
        observation, _, _, _, info = env.step(pilot(info))
        stream.append(observation)
    return {key: np.stack([obs[key] for obs in stream]) for key in stream[0]}


@pytest.mark.parametrize("name", scenarios.names())
def test_same_seed_gives_bit_identical_streams_and_other_seeds_differ(name):
    first, again, other = _stream(name, 11), _stream(name, 11), _stream(name, 12)
    for key in first:
        assert first[key].tobytes() == again[key].tobytes(), key
    assert first["odometry"].tobytes() != other["odometry"].tobytes()
    assert first["range"].tobytes() != other["range"].tobytes()


def test_a_reused_env_reproduces_a_fresh_one():
    env = AiboFieldEnv("gutmann")
    env.reset(seed=5)
    for _ in range(200):
        env.step(np.array((0.2, 0.1, 1.0)))  # into a wall: contacts
    fresh = AiboFieldEnv("gutmann")
    actions = np.random.default_rng(0).uniform(-1, 1, (100, 3)) * [0.2, 0.1, 1.0]
    for candidate in (env, fresh):
        observation, _ = candidate.reset(seed=9)
        candidate.stream = [observation["range"].copy()]
        for action in actions:
            observation, *_ = candidate.step(action)
            candidate.stream.append(np.concatenate([observation["range"], observation["odometry"]]))
    for a, b in zip(env.stream, fresh.stream, strict=True):
        assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec(mode):
    envs = gym.make_vec(
        slam_env.ENV_ID, num_envs=2, vectorization_mode=mode, scenario="thesis_synthetic"
    )
    try:
        observations, infos = envs.reset(seed=[1, 2])
        capacity = scenarios.load("thesis_synthetic").sensor.max_detections
        assert observations["range"].shape == (2, capacity)
        assert infos["pose"].shape == (2, 3)
        for _ in range(5):
            observations, rewards, terminated, _, infos = envs.step(envs.action_space.sample())
        assert observations["odometry"].shape == (2, 3)
        assert rewards.tolist() == [0.0, 0.0] and not terminated.any()
        assert not np.array_equal(observations["odometry"][0], observations["odometry"][1])
    finally:
        envs.close()


BAD_ACTIONS = {
    "wrong shape": np.zeros(2),
    "matrix": np.zeros((1, 3)),
    "NaN": np.array((0.0, np.nan, 0.0)),
    "infinite": np.array((np.inf, 0.0, 0.0)),
    "too fast forward": np.array((0.3, 0.0, 0.0)),
    "too fast turn": np.array((0.0, 0.0, -1.5)),
    "not numbers": "forward",
    "None": None,
    "complex": np.array((0.1, 0.0, 0.0), dtype=complex),
    "object": np.array((0.1, 0.0, 0.0), dtype=object),
    "a list holding text": [0.1, 0.0, "left"],
    "a list holding a complex number": [0.1, 0.0, 1j],
}


@pytest.mark.parametrize("case", sorted(BAD_ACTIONS))
def test_bad_actions_raise_invalid_action_error(case):
    env = gym.make(slam_env.ENV_ID, scenario="thesis_synthetic")
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="action: expected") as error:
        env.step(BAD_ACTIONS[case])
    assert isinstance(error.value, SlamEnvError) and isinstance(error.value, ValueError)


def test_actions_at_the_bounds_are_accepted_in_any_float_type():
    env = AiboFieldEnv("thesis_synthetic")
    env.reset(seed=0)
    high = env.action_space.high
    for action in (high.astype(np.float32), -high.astype(np.float32), list(high), (0, 0, 0)):
        env.step(action)
    sample = env.action_space.sample()
    assert sample in env.action_space
    env.step(sample)


def test_close_releases_the_world_and_reset_builds_it_again():
    env = AiboFieldEnv("thesis_synthetic", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(3))
    env.close()
    env.close()  # twice is fine
    with pytest.raises(EnvArgumentError, match="reset"):
        env.step(np.zeros(3))
    with pytest.raises(EnvArgumentError, match="closed"):
        env.render()
    again = env.reset(seed=0)
    fresh = AiboFieldEnv("thesis_synthetic").reset(seed=0)
    np.testing.assert_array_equal(again[1]["pose"], fresh[1]["pose"])
    assert env.render().ndim == 3


def test_detections_beyond_the_slots_are_counted_in_the_info():
    env = AiboFieldEnv("gutmann", overrides={"sensor.max_detections": 1})
    observation, info = env.reset(seed=0)
    pilot = slam_env.autopilot(env)
    dropped = kept = 0
    for _ in range(200):
        observation, _, _, _, info = env.step(pilot(info))
        assert isinstance(info["dropped_detections"], int)
        dropped += info["dropped_detections"]
        kept += int(observation["valid"].sum())
    assert dropped > kept > 0, "gutmann sees several poles a step"


def test_reset_options_and_call_order_are_checked():
    env = AiboFieldEnv("thesis_synthetic")
    with pytest.raises(EnvArgumentError, match="reset"):
        env.step(np.zeros(3))
    with pytest.raises(EnvArgumentError, match="takes no options"):
        env.reset(options={"pose": (0, 0, 0)})
    env.reset(options={})


STATISTICS = {
    # name: (minutes, steps, observations, tolerance)
    "gutmann": (58.0, 8333, 48636, 0.15),
    "thesis_synthetic": (None, 4000, 1355, 0.10),
}


@pytest.mark.parametrize("name", sorted(STATISTICS))
def test_scenario_reproduces_the_datasets_statistics(name):
    minutes, steps, observations, tolerance = STATISTICS[name]
    recorded = episode(name)
    assert bool(recorded["truncated"])
    assert len(recorded["action"]) == steps
    counted = int(recorded["obs/valid"].sum())
    duration = float(recorded["info/time"][-1]) / 60.0
    print(f"{name}: {duration:.1f} min, {steps} steps, {counted} observations")
    assert abs(counted - observations) <= tolerance * observations
    # The shipped values are tuned far closer than the required tolerance.
    assert abs(counted - observations) <= 0.05 * observations
    if minutes is not None:
        assert abs(duration - minutes) <= 0.02 * minutes


ALL_ERROR_MODELS = {
    "sensor.range_bias": {"std": 0.05},
    "sensor.correlated_bearing": {"correlation_time": 2.0, "std_deg": 1.0},
    "sensor.outliers": {"rate": 0.1, "range_std_fraction": 0.3, "bearing_std_deg": 10.0},
    "sensor.clutter": {"rate": 0.2},
    "sensor.detection_falloff": {"shape": "linear", "start": 1.0, "end": 3.0},
    "odometry.scale": {"turning": [1.0, 1.0, 1.3]},
    "odometry.correlated": {"correlation_time": 5.0, "std": [0.002, 0.001, 0.01]},
    "odometry.heading_bias": {"per_meter_mean": 0.05, "per_meter_std": 0.01},
    "odometry.gaps": {"rate": 0.05, "mode": "command", "mean_length": 3.0},
}
ERROR_MODEL_INFO = {
    "detection_range_bias": ((8,), np.float64),
    "detection_outlier": ((8,), np.int8),
    "detection_bearing_drift": ((8,), np.float64),
    "odometry_motion_kind": ((), int),
    "odometry_correlated": ((3,), np.float64),
    "odometry_heading_bias": ((), float),
    "odometry_gap": ((), bool),
    "odometry_ungapped": ((3,), np.float64),
    "odometry_gap_fraction": ((2,), np.float64),
}


def test_error_models_pass_check_env_and_add_their_info_keys_only_when_on():
    scenario = scenarios.load("thesis_synthetic").with_overrides(ALL_ERROR_MODELS)
    env = gym.make(slam_env.ENV_ID, scenario=scenario, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(warning.message) for warning in caught] == []
    pilot = slam_env.autopilot(env)
    _, info = env.reset(seed=0)
    for _ in range(50):
        observation, _, _, _, info = env.step(pilot(info))
        assert observation in env.observation_space
    for key, (shape, kind) in ERROR_MODEL_INFO.items():
        assert np.shape(info[key]) == shape, key
        assert isinstance(info[key], np.ndarray) if shape else isinstance(info[key], kind), key
    _, plain = gym.make(slam_env.ENV_ID, scenario="thesis_synthetic").reset(seed=0)
    assert not set(plain) & set(ERROR_MODEL_INFO)
    for key, table in ALL_ERROR_MODELS.items():
        one = gym.make(slam_env.ENV_ID, scenario="thesis_synthetic", overrides={key: table})
        _, info = one.reset(seed=0)
        added = set(info) - set(plain)
        assert added <= set(ERROR_MODEL_INFO), key


def test_a_differential_drive_robot_has_no_sideways_action():
    for name in scenarios.names():
        env = gym.make(slam_env.ENV_ID, scenario=name, overrides={"robot.kind": "differential"})
        assert env.action_space.shape == (2,)  # forward, turn
        np.testing.assert_array_equal(
            env.action_space.high, [env.unwrapped.scenario.gait.max_forward, 1.0]
        )
        steps = episode(name, 0, 400, (("robot.kind", "differential"),))
        assert steps["action"].shape == (400, 2)
        # Unicycle motion: the true sideways motion (in the step's start frame) is the
        # forward motion's arc alone, about forward * turned / 2.
        poses = steps["info/pose"]
        delta = np.diff(poses[:, :2], axis=0)
        cos, sin = np.cos(poses[:-1, 2]), np.sin(poses[:-1, 2])
        forward = cos * delta[:, 0] + sin * delta[:, 1]
        sideways = -sin * delta[:, 0] + cos * delta[:, 1]
        turned = np.diff(poses[:, 2])
        assert np.all(np.abs(sideways) <= np.abs(forward) * (np.abs(turned) + 1e-3) + 1e-9)
        env.reset(seed=0)
        with pytest.raises(InvalidActionError, match=r"2 real numbers \(forward m/s, turn"):
            env.step(np.array((0.0, 0.01, 0.0)))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        assert [str(warning.message) for warning in caught] == []
