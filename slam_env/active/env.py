"""``AiboActiveEnv``: where the AIBO looks (and, optionally, where it walks) as a Gymnasium
task, with a SLAM estimator running inside on what the camera sees; registered as
``slam_env/AiboActive-v0`` by ``import slam_env``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit

import estimators
from estimators import Estimator, Measurements, SlamEstimate
from scenarios import Scenario
from scenarios.schema import PAN_LIMIT_DEG
from slam_env.active import rewards
from slam_env.active.config import (
    REWARD_TERMS,
    ActiveConfig,
    MeasurementModel,
    build_estimator,
)
from slam_env.active.config import estimator_parameters as configured_parameters
from slam_env.active.observations import BeliefObserver, truth_space
from slam_env.env import AiboFieldEnv
from slam_env.errors import EnvArgumentError, InvalidActionError
from slam_env.evaluation import position_errors
from slam_env.pilot import autopilot
from slam_env.se2 import apply_to_poses, apply_to_positions, inverse_of_pose, wrap_angle
from slam_env.sensors import gait_step_motion

#: Relative slack on the normalised action bounds for float32 rounding (as ``AiboFieldEnv``).
_ACTION_SLACK = 1e-6

#: [m] or [rad]: a step whose true motion falls this far short of the gait's was held back by
#: a wall, a pole or an occluder (the free body walks the gait motion to about 1e-7 m).
BUMP_TOLERANCE = 1e-4


class AiboActiveEnv(gym.Env):
    """
    ## Description

    Active SLAM on the AIBO field of ``slam_env/AiboField-v0``: an agent points the head (and
    may walk the body) while a landmark SLAM estimator runs inside the environment on the
    camera's detections. The reward is information the estimator gains (by default) or, with
    the privileged term, its true error. Where the head looks is the whole question: the
    camera sees 57.6 deg of the +-118 deg a panning head can cover, and the head slews at no
    more than the ERS-210's 3.011 rad/s.

    ## Action Space

    By ``control``: ``"head"`` ``Box(-1, 1, (1,), float32)``, the pan target as a fraction of
    the +-89.6 deg software limit, while the scenario's autopilot drives the body (routes stay
    those of the thesis); ``"head_grid"`` ``Discrete(pan_grid)``, targets evenly spaced over
    the limits (for value-based agents); ``"gait"`` ``Box(-1, 1, (3,), float32)``, the gait
    command (forward, sideways, turn) over the gait limits, the head as the scenario has it;
    ``"both"`` ``Box(-1, 1, (4,), float32)``, the gait then the pan target. The head slews
    toward the target from where it is (``head.mode = "commanded"``, ``docs/simulator.md``).
    Actions outside the space raise ``slam_env.InvalidActionError``.

    ## Observation Space

    By ``observation``: ``"raw"``, ``AiboField-v0``'s Dict; ``"belief"``, a Dict of the
    estimator's belief in one slot per pole with a mask (``slam_env.active.observations``);
    ``"belief_vector"`` (default), the same flattened into a float32 Box. ``privileged=True``
    adds a ``truth`` key (true landmark and pose errors in the map frame) to a Dict
    observation, for asymmetric critics.

    ## Rewards

    ``sum(weight * term)`` over the terms of ``slam_env.active.rewards`` (``position_gain``,
    ``map_gain``, ``pose_logdet_gain``, ``entropy_gain``, ``position_error``, ``new_landmarks``,
    ``head_travel``, ``gait_effort``), all reported every step in ``info["reward_terms"]``.
    The default, ``{"map_gain": 1e4}``, needs no ground truth; see ``docs/active.md`` for
    why the true error may tell a different story.

    ## Starting State

    ``AiboField-v0``'s, with the head at ``head.start_pan_deg`` (0) when commanded, and a
    freshly reset estimator that has taken the reset frame's detections.

    ## Episode End

    Truncation at the scenario's ``max_episode_steps`` (override that key to shorten
    episodes). With ``divergence`` set, the episode terminates when the true position error
    exceeds it [m].

    ## Info

    ``AiboField-v0``'s keys, plus ``reward_terms`` (dict of floats), ``estimated_pose`` (3,)
    in the map frame, ``position_error`` [m] (truth in the map frame, from
    ``slam_env.evaluation.position_errors``), ``landmarks_mapped``, ``pan_target`` [rad] (the
    pan the head is slewing toward, the pan itself for a sweeping head), ``bumped`` (an
    obstacle held the body back this step) and ``bumps`` (such contacts begun this episode).

    ## Arguments

    ```python
    env = gym.make("slam_env/AiboActive-v0", scenario="thesis_synthetic", control="head",
                   observation="belief_vector", estimator="ekf", reward={"map_gain": 1e4})
    ```

    ``scenario``, ``overrides``, ``render_mode`` as ``AiboField-v0``; ``control``,
    ``observation``, ``estimator`` (any registered name), ``estimator_params`` (over the
    noise profile), ``noise`` (``"matched"``: the scenario's own noise models, or
    ``"thesis"``: its ``[estimators.<name>]`` table), ``reward`` ({term: weight}),
    ``pan_grid``, ``privileged``, ``divergence`` [m], ``seen_horizon`` [s] (the scale of
    "time since last seen"): ``slam_env.active.config.ActiveConfig``. The estimator is reset
    with every episode, with a seed drawn from the env's generator.

    ## Version History

    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = AiboFieldEnv.metadata

    def __init__(
        self,
        scenario: str | Path | Scenario = "gutmann",
        overrides: Mapping[str, Any] | None = None,
        render_mode: str | None = None,
        **options: Any,
    ) -> None:
        self.config = config = ActiveConfig.build(**options)
        if overrides is not None and not isinstance(overrides, Mapping):
            raise EnvArgumentError(f"overrides: expected a mapping, got {overrides!r}")
        overrides = dict(overrides or {})
        if config.commands_head:
            overrides["head.mode"] = "commanded"
        self.world = AiboFieldEnv(scenario, overrides=overrides, render_mode=render_mode)
        self.scenario = scenario = self.world.scenario
        if scenario.robot.kind != "legged":
            raise EnvArgumentError(
                f"scenario {scenario.name!r}: the active task commands the AIBO's head and "
                f'legged gait; robot.kind = "legged" expected, got {scenario.robot.kind!r}'
            )
        self.render_mode = render_mode
        self.metadata = self.world.metadata
        self.estimator_parameters = configured_parameters(config, scenario)
        self.estimator: Estimator = build_estimator(config, scenario)
        self.measurement_model = MeasurementModel.of(self.estimator_parameters)
        self.pan_limit = math.radians(PAN_LIMIT_DEG)
        gait = scenario.gait
        self.gait_limits = (gait.max_forward, gait.max_sideways, gait.max_turn)
        self.pan_targets = np.linspace(-self.pan_limit, self.pan_limit, config.pan_grid)
        self.action_space = _action_space(config)
        self._observer = BeliefObserver(scenario, config.seen_horizon, config.privileged)
        self.observation_space = self._observation_space()
        self._pilot = autopilot(self.world) if config.control in ("head", "head_grid") else None
        self._pole_positions = np.array([pole.position for pole in scenario.field.all_landmarks])
        self._estimate: SlamEstimate | None = None
        self._info: dict[str, Any] = {}
        self._command = (0.0, 0.0, 0.0)
        self._to_map = np.zeros(3)
        self._true_pose = np.zeros((1, 3))
        self._raw: dict[str, np.ndarray] = {}
        self._true_landmarks = np.zeros_like(self._pole_positions)
        self._bumps = 0
        self._bumped = False
        self._weights = [(term, w) for term, w in config.reward.as_dict().items() if w != 0.0]

    def _observation_space(self) -> spaces.Space:
        mode = self.config.observation
        if mode == "belief_vector":
            return spaces.flatten_space(self._observer.space())
        if mode == "belief":
            return self._observer.space()
        raw = dict(self.world.observation_space.spaces)
        if self.config.privileged:
            raw["truth"] = truth_space(len(self.scenario.field.all_landmarks))
        return spaces.Dict(raw)

    @property
    def estimate(self) -> SlamEstimate:
        """The estimator's belief after the last step (map frame)."""
        if self._estimate is None:
            raise EnvArgumentError("estimate: call reset() first")
        return self._estimate

    @property
    def world_observation(self) -> dict[str, np.ndarray]:
        """The last step's ``AiboField-v0`` observation (whatever ``observation`` is)."""
        return self._raw

    @property
    def pan(self) -> float:
        """The head pan [rad] at the end of the last step."""
        return float(self._raw["head_pan"][0])

    @property
    def time(self) -> float:
        """Episode time [s] at the end of the last step."""
        return float(self._info["time"])

    @property
    def last_odometry(self) -> np.ndarray:
        """(3,) the odometry of the last step (zeros after reset)."""
        return self._raw["odometry"]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        raw, info = self.world.reset(seed=seed, options=options)
        self.estimator.reset(seed=int(self.np_random.integers(2**63 - 1)))
        measurements = Measurements.from_observation(raw)
        self._estimate = estimators.step(self.estimator, None, measurements)
        self._to_map = inverse_of_pose(info["pose"])
        self._true_landmarks = apply_to_positions(self._to_map, self._pole_positions)
        self._observer.reset()
        self._observer.saw(measurements.signatures, 0.0)
        self._command = (0.0, 0.0, 0.0)
        self._bumps = 0
        self._bumped = False
        self._raw = raw
        terms = dict.fromkeys(REWARD_TERMS, 0.0)
        terms["position_error"] = error = self._position_error(info)
        self._info = self._extend(info, terms, error, self.pan)
        return self._observe(raw), self._info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._estimate is None:
            raise EnvArgumentError("step: call reset() before the first step")
        command, target = self._decode(action)
        if command is None:
            command = tuple(self._pilot(self._info).tolist())
        if target is not None:
            self.world.point_head(target)
        previous_pan, previous_pose = self.pan, self._info["pose"]
        raw, _, _, _, info = self.world.step(np.array(command))
        measurements = Measurements.from_observation(raw)
        previous = self._estimate
        self._estimate = estimators.step(self.estimator, raw["odometry"], measurements)
        self._raw = raw
        self._observer.saw(measurements.signatures, info["time"])
        self._count_bump(previous_pose, info["pose"], command)
        error = self._position_error(info)
        pan = float(raw["head_pan"][0])
        terms = rewards.reward_terms(
            previous,
            self._estimate,
            position_error=error,
            head_travel=abs(pan - previous_pan),
            gait_effort=rewards.gait_effort(command, self.gait_limits),
        )
        reward = sum(weight * terms[term] for term, weight in self._weights)
        divergence = self.config.divergence
        terminated = divergence is not None and not error <= divergence
        self._info = self._extend(info, terms, error, target if target is not None else pan)
        return self._observe(raw), float(reward), terminated, False, self._info

    def _decode(self, action: Any) -> tuple[tuple[float, float, float] | None, float | None]:
        """(gait command or None for the autopilot's, pan target [rad] or None)."""
        control = self.config.control
        if control == "head_grid":
            if not self.action_space.contains(action):
                raise InvalidActionError(
                    f"action: expected an integer in [0, {self.config.pan_grid}), got {action!r}"
                )
            return None, float(self.pan_targets[int(action)])
        values = _normalised(action, self.action_space.shape[0])
        if control == "head":
            return None, values[0] * self.pan_limit
        limits = self.gait_limits
        command = tuple(value * limit for value, limit in zip(values, limits, strict=False))
        if control == "gait":
            return command, None
        return command, values[3] * self.pan_limit

    def _count_bump(
        self,
        previous_pose: np.ndarray,
        pose: np.ndarray,
        command: tuple[float, float, float],
    ) -> None:
        """Compare the true motion of the step (in the previous pose's frame, as
        ``se2.relative_motion``) with the gait motion walked free."""
        scenario = self.scenario
        walked_x, walked_y, walked_theta = gait_step_motion(
            self._command, command, scenario.dt, scenario.substep
        )
        x0, y0, theta0 = previous_pose.tolist()
        x1, y1, theta1 = pose.tolist()
        cos0, sin0 = math.cos(theta0), math.sin(theta0)
        moved_x = cos0 * (x1 - x0) + sin0 * (y1 - y0)
        moved_y = -sin0 * (x1 - x0) + cos0 * (y1 - y0)
        bumped = (
            abs(moved_x - walked_x) > BUMP_TOLERANCE
            or abs(moved_y - walked_y) > BUMP_TOLERANCE
            or abs(wrap_angle(theta1 - theta0 - walked_theta)) > BUMP_TOLERANCE
        )
        self._bumps += bumped and not self._bumped
        self._bumped = bumped
        self._command = command

    def _position_error(self, info: Mapping[str, Any]) -> float:
        """The step's true position error [m], the truth moved into the map frame (thesis
        2.1) as ``slam_env.evaluation`` does."""
        self._true_pose = apply_to_poses(self._to_map, info["pose"][None])
        return float(position_errors(self._estimate.pose[None], self._true_pose)[0])

    def _extend(
        self,
        info: dict[str, Any],
        terms: dict[str, float],
        position_error: float,
        pan_target: float,
    ) -> dict[str, Any]:
        estimate = self._estimate
        info["reward_terms"] = terms
        info["estimated_pose"] = estimate.pose
        info["position_error"] = position_error
        info["landmarks_mapped"] = int(estimate.landmark_ids.shape[0])
        info["pan_target"] = float(pan_target)
        info["bumped"] = self._bumped
        info["bumps"] = self._bumps
        return info

    def _observe(self, raw: dict[str, np.ndarray]) -> Any:
        mode = self.config.observation
        if mode == "raw":
            observation: dict[str, np.ndarray] = dict(raw)
        else:
            observation = self._observer.observe(self._estimate, self.pan, self.time)
            if mode == "belief_vector":
                return np.concatenate((observation["landmarks"].ravel(), observation["robot"]))
        if self.config.privileged:
            pose_error = self._estimate.pose - self._true_pose[0]
            pose_error[2] = wrap_angle(pose_error[2])
            observation["truth"] = self._observer.truth(
                self._estimate, pose_error, self._true_landmarks
            )
        return observation

    def render(self) -> np.ndarray | None:
        return self.world.render()

    def close(self) -> None:
        self.world.close()


def _action_space(config: ActiveConfig) -> spaces.Space:
    if config.control == "head_grid":
        return spaces.Discrete(config.pan_grid)
    size = {"head": 1, "gait": 3, "both": 4}[config.control]
    return spaces.Box(-1.0, 1.0, (size,), np.float32)


def _normalised(action: Any, size: int) -> list[float]:
    """The action as ``size`` floats in [-1, 1] (float32 rounding at the bounds clipped)."""
    try:
        array = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != (size,):
        raise InvalidActionError(f"action: expected an array of shape ({size},), got {action!r}")
    values = array.tolist()
    bound = 1.0 + _ACTION_SLACK
    if not all(-bound <= value <= bound for value in values):
        raise InvalidActionError(f"action: expected finite values in [-1, 1], got {values}")
    return [min(max(value, -1.0), 1.0) for value in values]


def make_env(
    scenario: str | Path | Scenario = "gutmann",
    overrides: Mapping[str, Any] | None = None,
    render_mode: str | None = None,
    **options: Any,
) -> gym.Env:
    """The entry point of ``slam_env/AiboActive-v0``: an :class:`AiboActiveEnv` inside a
    ``TimeLimit`` of its scenario's ``max_episode_steps`` (as ``slam_env.env.make_env``)."""
    env = AiboActiveEnv(scenario, overrides=overrides, render_mode=render_mode, **options)
    return TimeLimit(env, env.scenario.max_episode_steps)


make_env.metadata = AiboActiveEnv.metadata
