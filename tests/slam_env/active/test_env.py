"""The active task as a Gymnasium env: API conformance for every control and observation mode,
registration, actions and their limits, the estimator inside resetting with every episode
(autoreset, vector envs), determinism and bad arguments."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import FlattenObservation

import slam_env
from slam_env.active.config import CONTROLS, OBSERVATIONS, REWARD_TERMS
from slam_env.active.env import AiboActiveEnv
from slam_env.errors import EnvArgumentError, InvalidActionError

SHORT = {"max_episode_steps": 40}
PAN_LIMIT = math.radians(89.6)


@pytest.mark.parametrize("observation", OBSERVATIONS)
@pytest.mark.parametrize("control", CONTROLS)
def test_check_env_passes_without_warnings(control, observation):
    env = gym.make(
        slam_env.ACTIVE_ENV_ID,
        scenario="thesis_synthetic",
        control=control,
        observation=observation,
        render_mode="rgb_array",
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(warning.message) for warning in caught] == []


@pytest.mark.parametrize("observation", ["raw", "belief"])
def test_check_env_passes_with_privileged_truth(observation):
    env = gym.make(
        slam_env.ACTIVE_ENV_ID, scenario="gutmann", observation=observation, privileged=True
    ).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(warning.message) for warning in caught] == []
    observation, info = env.reset(seed=0)
    for _ in range(30):
        observation, *_, info = env.step(env.action_space.sample())
    truth = observation["truth"]
    assert truth[-3] == pytest.approx(info["estimated_pose"][0] - _map_pose(env, info)[0], abs=1e-6)
    assert math.hypot(*truth[-3:-1]) == pytest.approx(info["position_error"], rel=1e-5)


def _map_pose(env: AiboActiveEnv, info: dict) -> np.ndarray:
    from slam_env.se2 import apply_to_poses

    return apply_to_poses(env._to_map, info["pose"][None])[0]


def test_registered_with_each_scenarios_time_limit():
    env = gym.make(slam_env.ACTIVE_ENV_ID, scenario="thesis_synthetic")
    assert isinstance(env.unwrapped, AiboActiveEnv)
    assert env.spec.max_episode_steps == 4000
    short = gym.make(
        slam_env.ACTIVE_ENV_ID, scenario="thesis_synthetic", overrides={"max_episode_steps": 3}
    )
    short.reset(seed=0)
    assert [short.step(short.action_space.sample())[3] for _ in range(3)] == [False, False, True]


def test_every_reward_term_is_reported_every_step_and_weighted_into_the_reward():
    weights = {
        "position_gain": 1e4,
        "map_gain": 2e3,
        "pose_logdet_gain": 0.5,
        "entropy_gain": 0.25,
        "position_error": -10.0,
        "new_landmarks": 1.0,
        "head_travel": -0.1,
        "gait_effort": -0.01,
    }
    env = AiboActiveEnv("thesis_synthetic", control="both", reward=weights)
    _, info = env.reset(seed=1)
    assert sorted(info["reward_terms"]) == sorted(REWARD_TERMS)
    for _ in range(60):
        _, reward, _, _, info = env.step(env.action_space.sample())
        terms = info["reward_terms"]
        assert sorted(terms) == sorted(REWARD_TERMS)
        assert reward == pytest.approx(sum(weights[t] * terms[t] for t in REWARD_TERMS))
        assert terms["position_error"] == info["position_error"]


def test_head_actions_point_the_head_within_its_limits():
    env = AiboActiveEnv("gutmann", control="head")
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    previous = env.pan
    for _ in range(100):
        action = rng.uniform(-1, 1, 1).astype(np.float32)
        _, _, _, _, info = env.step(action)
        assert info["pan_target"] == pytest.approx(float(action[0]) * PAN_LIMIT)
        valid = env.world_observation["valid"] == 1
        for pan in [*info["detection_pan"][valid], env.pan]:
            assert abs(pan) <= PAN_LIMIT
        # within a 0.42 s step the head slews at most 3.011 rad/s toward the target
        assert abs(env.pan - previous) <= 3.011 * 0.42 + 1e-12
        distance = abs(info["pan_target"] - previous)
        assert abs(env.pan - previous) == pytest.approx(min(distance, 3.011 * 0.42))
        previous = env.pan
    grid = AiboActiveEnv("thesis_synthetic", control="head_grid", pan_grid=5)
    grid.reset(seed=0)
    for index in range(5):
        assert grid.step(index)[4]["pan_target"] == pytest.approx(
            np.linspace(-1, 1, 5)[index] * PAN_LIMIT
        )


def test_gait_control_is_aibo_field_with_the_estimator_alongside():
    active = AiboActiveEnv("thesis_synthetic", control="gait", observation="raw")
    field = gym.make(slam_env.ENV_ID, scenario="thesis_synthetic").unwrapped
    observation, info = active.reset(seed=9)
    expected, expected_info = field.reset(seed=9)
    limits = np.array(active.gait_limits)
    rng = np.random.default_rng(0)
    for _ in range(50):
        for key in expected:
            np.testing.assert_array_equal(observation[key], expected[key])
        np.testing.assert_array_equal(info["pose"], expected_info["pose"])
        action = rng.uniform(-1, 1, 3).astype(np.float32)
        observation, *_, info = active.step(action)
        expected, *_, expected_info = field.step(action.astype(np.float64) * limits)


def test_bad_actions_and_arguments_raise_clear_errors():
    env = AiboActiveEnv("thesis_synthetic")
    with pytest.raises(EnvArgumentError, match="reset"):
        env.step(np.zeros(1, np.float32))
    env.reset(seed=0)
    for action in (np.array([1.5]), np.array([np.nan]), np.zeros(2), "left"):
        with pytest.raises(InvalidActionError, match="action"):
            env.step(action)
    grid = AiboActiveEnv("thesis_synthetic", control="head_grid")
    grid.reset(seed=0)
    with pytest.raises(InvalidActionError, match="integer"):
        grid.step(19)
    for options, match in (
        ({"control": "legs"}, "control"),
        ({"observation": "pixels"}, "observation"),
        ({"estimator": "kalman"}, "estimator"),
        ({"reward": {"happiness": 1.0}}, "happiness"),
        ({"reward": {"position_gain": math.inf}}, "position_gain"),
        ({"pan_grid": 1}, "pan_grid"),
        ({"observation": "belief_vector", "privileged": True}, "privileged"),
        ({"divergence": -1.0}, "divergence"),
        ({"noise": "loud"}, "noise"),
    ):
        with pytest.raises(EnvArgumentError, match=match):
            AiboActiveEnv("thesis_synthetic", **options)
    field = gym.make(slam_env.ENV_ID, scenario="thesis_synthetic").unwrapped
    field.reset(seed=0)
    with pytest.raises(EnvArgumentError, match=r"head\.mode"):
        field.point_head(0.1)


def test_divergence_terminates_the_episode():
    env = AiboActiveEnv("thesis_synthetic", control="head", divergence=5e-3)
    env.reset(seed=0)
    outcomes = []
    for _ in range(300):
        _, _, terminated, _, info = env.step(np.array([1.0], np.float32))
        outcomes.append((terminated, info["position_error"] > 5e-3))
        if terminated:
            break
    assert all(terminated == beyond for terminated, beyond in outcomes)
    assert outcomes[-1] == (True, True)


def _episode_pairs(env, seed, steps):
    observation, info = env.reset(seed=seed)
    pairs = [(observation, info["estimated_pose"].copy(), info["landmarks_mapped"])]
    for _ in range(steps):
        observation, _, _, _, info = env.step(np.zeros(1, np.float32))
        pairs.append((observation, info["estimated_pose"].copy(), info["landmarks_mapped"]))
    return pairs


@pytest.mark.parametrize("vector", ["sync", "async"])
def test_the_estimator_resets_with_every_episode_under_next_step_autoreset(vector):
    steps = 12
    make = lambda: gym.make(  # noqa: E731
        slam_env.ACTIVE_ENV_ID, scenario="thesis_synthetic", overrides={"max_episode_steps": steps}
    )
    envs = (gym.vector.SyncVectorEnv if vector == "sync" else gym.vector.AsyncVectorEnv)(
        [make, make]
    )
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    # the same two episodes in a single env, reset without a seed in between as autoreset does
    single = make()
    expected = [_episode_pairs(single, 5, steps)]
    observation, info = single.reset()
    expected.append([(observation, info["estimated_pose"].copy(), info["landmarks_mapped"])])
    try:
        observations, infos = envs.reset(seed=[5, 6])
        got = [(observations[0], infos["estimated_pose"][0], infos["landmarks_mapped"][0])]
        truncations = []
        for _ in range(steps + 1):
            observations, _, _, truncated, infos = envs.step(np.zeros((2, 1), np.float32))
            truncations.append(bool(truncated[0]))
            got.append((observations[0], infos["estimated_pose"][0], infos["landmarks_mapped"][0]))
    finally:
        envs.close()
    assert truncations == [False] * (steps - 1) + [True, False]
    flat = expected[0] + expected[1]
    for (obs, pose, mapped), (exp_obs, exp_pose, exp_mapped) in zip(got, flat, strict=True):
        np.testing.assert_array_equal(obs, exp_obs)
        np.testing.assert_array_equal(pose, exp_pose)
        assert mapped == exp_mapped
    # the autoreset observation is a fresh estimator's: at the map origin, exactly
    np.testing.assert_array_equal(got[-1][1], np.zeros(3))


def test_same_seed_same_episode_and_flattened_belief_is_the_vector():
    belief = AiboActiveEnv("gutmann", observation="belief")
    vector = AiboActiveEnv("gutmann", observation="belief_vector")
    assert FlattenObservation(belief).observation_space == vector.observation_space
    first, _ = belief.reset(seed=3)
    second, _ = vector.reset(seed=3)
    np.testing.assert_array_equal(gym.spaces.flatten(belief.observation_space, first), second)
    rng = np.random.default_rng(0)
    for _ in range(40):
        action = rng.uniform(-1, 1, 1).astype(np.float32)
        first, reward_1, *_ = belief.step(action)
        second, reward_2, *_ = vector.step(action)
        np.testing.assert_array_equal(gym.spaces.flatten(belief.observation_space, first), second)
        assert reward_1 == reward_2


def test_bumps_are_counted_where_an_obstacle_holds_the_body():
    env = AiboActiveEnv("thesis_synthetic", control="gait")
    env.reset(seed=0)
    bumped = []
    for _ in range(60):  # sideways to the right, into the wall 0.25 m away
        bumped.append(env.step(np.array([0.0, -1.0, 0.0], np.float32))[4]["bumped"])
    info = env.step(np.array([0.0, 1.0, 0.0], np.float32))[4]
    assert not any(bumped[:10]) and all(bumped[-10:])
    assert info["bumps"] == 1
    free = AiboActiveEnv("thesis_synthetic", control="head")
    free.reset(seed=0)
    assert not any(free.step(np.zeros(1, np.float32))[4]["bumped"] for _ in range(100))


def test_the_active_task_refuses_a_wheeled_robot():
    with pytest.raises(EnvArgumentError, match=r'robot\.kind = "legged" expected'):
        gym.make(slam_env.ACTIVE_ENV_ID, scenario="mrclam", control="head")
