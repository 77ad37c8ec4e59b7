"""The baseline controllers: specs, valid actions in their env, determinism, exploration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from slam_env.active import controllers
from slam_env.active.env import AiboActiveEnv
from slam_env.errors import EnvArgumentError
from slam_env.se2 import wrap_angles

SPECS = [
    "sweep",
    "fixed",
    "fixed(30)",
    "random",
    "greedy",
    "greedy(entropy, 5)",
    "greedy(criterion=map, explore_s=0)",
    "greedy(information, 20, 5)",
    "lookahead(revisit_s=3)",
    "lookahead(0.3)",
    "lookahead(horizon_s=0.2, criterion=position)",
]


def _drive(spec: str, steps: int, seed: int = 0) -> tuple[list, AiboActiveEnv]:
    controller = controllers.make(spec)
    env = AiboActiveEnv("gutmann", control=controller.control, observation=controller.observation)
    observation, info = env.reset(seed=seed)
    controller.reset(env, seed)
    actions = []
    for _ in range(steps):
        action = controller(observation, info)
        assert env.action_space.contains(action), (spec, action)
        actions.append(np.asarray(action).copy())
        observation, _, _, _, info = env.step(action)
    return actions, env


@pytest.mark.parametrize("spec", SPECS)
def test_each_controller_drives_its_env_with_valid_actions_deterministically(spec):
    first, _ = _drive(spec, 40)
    second, _ = _drive(spec, 40)
    np.testing.assert_array_equal(np.array(first), np.array(second))


def test_fixed_holds_and_sweep_is_the_scenarios_head():
    _, env = _drive("fixed(-45)", 10)
    assert env.pan == pytest.approx(math.radians(-45))
    _, env = _drive("sweep", 10)
    assert env.config.control == "gait"
    assert env.pan == pytest.approx(env.world._head.pan(10 * 0.42))


def test_exploration_looks_everywhere_it_can_first():
    controller = controllers.make("greedy(position, 20)")
    env = AiboActiveEnv("gutmann", control="head", observation="raw")
    observation, info = env.reset(seed=0)
    controller.reset(env, 0)
    pans = []
    for _ in range(8):
        observation, *_, info = env.step(controller(observation, info))
        pans.append(env.pan)
    # both pan limits visited within the first steps: the four poles in reach are mapped
    assert min(pans) == pytest.approx(-env.pan_limit) and max(pans) == pytest.approx(env.pan_limit)
    assert sorted(env.estimate.landmark_ids.tolist()) == [2, 3, 4, 5]


def test_revisit_s_sends_the_head_back_to_a_mapped_landmarks_direction_only():
    controller = controllers.make("greedy(information, 30, 2)")
    env = AiboActiveEnv("gutmann", control="head", observation="raw")
    observation, info = env.reset(seed=0)
    controller.reset(env, 0)
    for _ in range(10):  # the start's exploration maps the poles in reach
        observation, *_, info = env.step(controller(observation, info))
    estimate = env.estimate
    offsets = estimate.landmarks - estimate.pose[:2]
    bearings = np.arctan2(offsets[:, 1], offsets[:, 0])
    width = 2 * math.pi / controllers.EXPLORE_BINS
    bins = {int((bearing + math.pi) // width) for bearing in bearings}
    directions = wrap_angles(
        np.arange(controllers.EXPLORE_BINS) * width - math.pi - estimate.pose[2]
    )
    empty = next(
        k for k in range(controllers.EXPLORE_BINS) if abs(directions[k]) < 1 and k not in bins
    )
    holding = int(
        (bearings[np.argmin(np.abs(wrap_angles(bearings - estimate.pose[2])))] + math.pi) // width
    )
    controller._looked[:] = env.time  # every direction just looked at
    assert controller._exploration_target() is None
    controller._looked[empty] = env.time - 10.0  # no landmark there: explore_s = 30 applies
    assert controller._exploration_target() is None
    controller._looked[holding] = env.time - 2.5  # a landmark's, older than revisit_s
    assert controller._exploration_target() == pytest.approx(directions[holding])
    controller._looked[holding] = env.time - 1.5  # not yet
    assert controller._exploration_target() is None


def test_bad_specs_raise_clear_errors():
    for spec, match in (
        ("wiggle", "unknown name"),
        ("greedy(happiness)", "criterion"),
        ("greedy(position, -1)", "explore_s"),
        ("greedy(position, 20, -1)", "revisit_s"),
        ("lookahead(0)", "horizon_s"),
        ("greedy(position", "NAME"),
        ("greedy(explore_s=3, position)", "positional"),
        ("fixed(1, 2, 3)", "fixed"),
        ("ppo:/no/such/model.zip", "no such model"),
        ("", "spec"),
    ):
        with pytest.raises(EnvArgumentError, match=match):
            controllers.make(spec)
    env = AiboActiveEnv("thesis_synthetic", control="head")
    env.reset(seed=0)
    with pytest.raises(EnvArgumentError, match="pan_deg"):
        controllers.make("fixed(100)").reset(env, 0)


@pytest.mark.filterwarnings("ignore:.*is different from the unwrapped version")
def test_the_plan_observation_holds_the_planners_own_decision_each_step():
    env = controllers.PlanObservation(
        AiboActiveEnv("thesis_synthetic", control="head", observation="belief_vector")
    )
    check_env(env, skip_render_check=True)
    twin = controllers.make(controllers.PLAN_PLANNER)  # an independent planner, fed alike
    observation, _ = env.reset(seed=3)
    twin.reset(env.unwrapped, 3)
    active = env.unwrapped
    explored = scored = 0
    for _ in range(60):
        plan = observation["plan"]
        assert env.observation_space.contains(observation)
        action = twin(observation, {})  # the planner's own choice from the same state
        gains = plan[:-2]
        if plan[-2] == 1.0:
            explored += 1
            assert action[0] == pytest.approx(plan[-1], abs=1e-6)
        elif gains.max() > 0:
            scored += 1
            best = active.pan_targets[gains >= gains.max() - 1e-6] / active.pan_limit
            assert np.min(np.abs(best - action[0])) <= 1e-6
        observation, *_ = env.step(action)
    assert explored and scored
