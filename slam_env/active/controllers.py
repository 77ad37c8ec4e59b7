"""Baseline controllers of the active task: ``sweep`` (today's sinusoid), ``fixed``, ``random``,
``greedy(criterion, explore_s)`` (one-step expected information gain) and
``lookahead(horizon_s)`` (the same over the frames of ``horizon_s`` seconds, slew time
included).

A controller is made for an :class:`~slam_env.active.env.AiboActiveEnv` whose ``control`` is
its :attr:`control` and whose ``observation`` is its :attr:`observation`; ``reset(env, seed)``
hands it the env (unwrapped) at each episode start, then ``controller(observation, info)``
returns the action. The planners read the estimator's belief through the env, never the truth.
:func:`make` builds one from a spec such as ``"greedy(position, 20)"`` or
``"lookahead(horizon_s=0.8)"``; ``"ppo:PATH"`` loads a Stable-Baselines3 model
(:mod:`slam_env.active.learned`, the ``rl`` extra). :class:`PlanObservation` exposes what the
``lookahead`` planner weighs as an observation term, for policies that learn from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from slam_env.active import learned, planning
from slam_env.active.env import AiboActiveEnv
from slam_env.errors import EnvArgumentError
from slam_env.pilot import autopilot
from slam_env.se2 import wrap_angles

EXPLORE_BINS = 36
"""Directions (map frame) whose last look the planners track for ``explore_s``: 10 deg each."""


class Controller(Protocol):
    """What drives an ``AiboActiveEnv`` episode (see the module docstring)."""

    control: str
    observation: str

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None: ...

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> Any: ...


class Sweep:
    """Today's head: the scenario's sinusoid (the env's ``gait`` control, with the autopilot's
    gait), so that it is exactly ``AiboField-v0`` with the estimator alongside."""

    control = "gait"
    observation = "raw"

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        self._pilot = autopilot(env.world)
        self._scale = 1.0 / np.array(env.gait_limits)

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        return (self._pilot(info) * self._scale).astype(np.float32)


class Fixed:
    """The head held at ``pan_deg`` (0: straight ahead)."""

    control = "head"
    observation = "raw"

    def __init__(self, pan_deg: float = 0.0) -> None:
        self.pan_deg = float(pan_deg)

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        fraction = math.radians(self.pan_deg) / env.pan_limit
        if not -1.0 <= fraction <= 1.0:
            raise EnvArgumentError(
                f"fixed: pan_deg: expected a pan within +-{math.degrees(env.pan_limit):g} deg, "
                f"got {self.pan_deg}"
            )
        self._action = np.array([fraction], dtype=np.float32)

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        return self._action


class Random:
    """A uniformly drawn pan target, a new one each time the head has reached the last."""

    control = "head"
    observation = "raw"

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        self._env = env
        self._rng = np.random.default_rng(seed)
        self._target = env.pan

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        env = self._env
        if abs(env.pan - self._target) <= 1e-9:
            self._target = float(self._rng.uniform(-env.pan_limit, env.pan_limit))
        return np.array([self._target / env.pan_limit], dtype=np.float32)


class Planner:
    """Expected information gain over the camera frames of the next ``horizon`` steps, for
    ``candidates`` pan targets evenly spread over the pan limits, each slewed to from the
    present pan at the head's speed and then held (so slewing far costs frames); the best
    target by ``criterion`` (``planning.CRITERIA``; ``information`` by default, the one that
    lowered the true error most in ``docs/active.md``) wins. Frames of later steps weigh
    ``discount`` per step. Directions of the map frame not looked at for a while take
    precedence (the oldest first, all of them at the start): those holding a mapped landmark
    after ``revisit_s`` seconds (``explore_s`` if None), so that every landmark is refreshed,
    the others after ``explore_s``, so that poles not yet in the map are found; 0 switches
    either off.

    Predictions: the robot moves on by the last odometry each step, the camera frames fall
    where the env's clock puts them, the measurement noise is the estimator's own and every
    frame's information is linearised at the pose predicted for the end of the next step.
    """

    control = "head"
    observation = "raw"

    def __init__(
        self,
        criterion: str = "information",
        explore_s: float = 20.0,
        revisit_s: float | None = None,
        horizon: int = 1,
        candidates: int = 19,
        discount: float = 1.0,
    ) -> None:
        if criterion not in planning.CRITERIA:
            raise EnvArgumentError(
                f"criterion: expected one of {list(planning.CRITERIA)}, got {criterion!r}"
            )
        revisit_s = explore_s if revisit_s is None else revisit_s
        for name, value in (("explore_s", explore_s), ("revisit_s", revisit_s)):
            if isinstance(value, bool) or not (isinstance(value, int | float) and value >= 0):
                raise EnvArgumentError(f"{name}: expected a time >= 0 [s], got {value!r}")
        for name, value, least in (("horizon", horizon, 1), ("candidates", candidates, 2)):
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise EnvArgumentError(f"{name}: expected an integer >= {least}, got {value!r}")
        if not (isinstance(discount, int | float) and 0.0 < discount <= 1.0):
            raise EnvArgumentError(f"discount: expected a number in (0, 1], got {discount!r}")
        self.criterion = criterion
        self.explore_s = float(explore_s)
        self.revisit_s = float(revisit_s)
        self.horizon = horizon
        self.candidates = candidates
        self.discount = float(discount)

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        self._env = env
        scenario = env.scenario
        sensor = scenario.sensor
        self._targets = np.linspace(-env.pan_limit, env.pan_limit, self.candidates)
        self._half_fov = 0.5 * sensor.fov
        self._max_range = sensor.max_range
        self._detection = sensor.detection_probability
        self._speed = scenario.head.pan_speed
        self._substep = scenario.substep
        self._substeps = scenario.physics.substeps
        self._per_frame = scenario.substeps_per_frame
        self._dt = scenario.dt
        self._bins = np.linspace(-math.pi, math.pi, EXPLORE_BINS, endpoint=False)
        self._looked = np.full(EXPLORE_BINS, -math.inf)
        self._exploring: int | None = None
        self._axis = env.estimate.pose[2] + env.pan
        self._mark_looked(self._axis)

    def _frames(self) -> tuple[np.ndarray, np.ndarray]:
        """(times after now [s] (F,), step of each frame (F,)) of the frames in the horizon."""
        start = round(self._env.time / self._substep)
        indices = np.arange(start + 1, start + self.horizon * self._substeps + 1)
        indices = indices[indices % self._per_frame == 0]
        return (indices - start) * self._substep, (indices - start - 1) // self._substeps

    def _mark_looked(self, axis: float) -> None:
        """The directions the camera swept over since the last step (axis in the map frame)."""
        env = self._env
        swept = float(wrap_angles(axis - self._axis))
        low = min(self._axis, self._axis + swept) - self._half_fov
        inside = np.mod(self._bins - low, 2.0 * math.pi) <= abs(swept) + 2.0 * self._half_fov
        self._looked[inside] = env.time
        self._axis = axis

    def _exploration_target(self) -> float | None:
        """The pan toward the direction to explore, or None. A direction once chosen is kept
        until the camera has looked at it (or it left the head's reach), so that the head
        does not dither between two equally old ones."""
        env = self._env
        if not (self.explore_s or self.revisit_s):
            return None
        estimate = env.estimate
        heading = float(estimate.pose[2])
        relative = wrap_angles(self._bins - heading)
        reachable = np.abs(relative) <= env.pan_limit + self._half_fov
        age = env.time - self._looked
        period = np.full(EXPLORE_BINS, self.explore_s or math.inf)
        offsets = estimate.landmarks - estimate.pose[:2]
        bearings = np.arctan2(offsets[:, 1], offsets[:, 0])
        period[_bin_of(bearings)] = self.revisit_s or math.inf
        stale = reachable & (age > period)
        if not stale.any():
            self._exploring = None
            return None
        if self._exploring is None or not stale[self._exploring]:
            # the oldest; among equally old ones (never looked at) the nearest to the axis
            distance = np.abs(wrap_angles(relative - env.pan))
            order = np.lexsort((distance, -np.minimum(age, 1e300)))
            self._exploring = int(order[np.flatnonzero(stale[order])[0]])
        return float(np.clip(relative[self._exploring], -env.pan_limit, env.pan_limit))

    def expected_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """(targets (C,) [rad], expected gain of each by the criterion (C,)): the reward term
        of that name the plan is expected to earn over the next step (horizon 1)."""
        env = self._env
        belief = planning.Belief.of(env.estimator, env.estimate)
        count = belief.landmark_ids.shape[0]
        if not count:
            return self._targets, np.zeros(self.candidates)
        odometry = np.asarray(env.last_odometry, dtype=np.float64)
        mean, covariance = planning.predict(belief, odometry, env.estimator)
        information, _, _ = planning.information_matrices(mean, env.measurement_model)
        times, steps = self._frames()
        travel = self._speed * times
        pans = env.pan + np.clip(self._targets[:, None] - env.pan, -travel, travel)
        poses = _extrapolate(belief.mean[:3], odometry, times / self._dt)
        visible = planning.frames_in_view(
            poses, pans, belief.landmarks, self._half_fov, self._max_range
        )
        weights = self._detection * np.einsum("cfn,f->cn", visible, self.discount**steps)
        after, mutual_information = planning.posterior_covariances(covariance, information, weights)
        if self.criterion == "information":
            return self._targets, mutual_information
        return self._targets, planning.scores(self.criterion, belief.covariance, after, count)

    def plan(self) -> tuple[float | None, np.ndarray]:
        """What the planner decides on at this step: (the pan of the direction to explore [rad]
        or None, the expected gain of every candidate target (C,)). It marks the directions
        looked at since the last call, as :meth:`__call__` does: call one of them once per
        step."""
        self._mark_looked(float(self._env.estimate.pose[2]) + self._env.pan)
        return self._exploration_target(), self.expected_gains()[1]

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        env = self._env
        self._mark_looked(float(env.estimate.pose[2]) + env.pan)
        target = self._exploration_target()
        if target is None:
            targets, gains = self.expected_gains()
            # the best, and among (nearly) equal ones the nearest to the present pan
            best = gains >= gains.max() - 1e-12 * max(abs(gains.max()), 1e-300)
            target = float(targets[best][np.argmin(np.abs(targets[best] - env.pan))])
        return np.array([target / env.pan_limit], dtype=np.float32)


def _bin_of(directions: np.ndarray) -> np.ndarray:
    """(k,) int the exploration bin (``EXPLORE_BINS`` from -pi) of each map-frame direction."""
    width = 2.0 * math.pi / EXPLORE_BINS
    return np.floor(np.mod(directions + math.pi, 2.0 * math.pi) / width).astype(np.int64) % (
        EXPLORE_BINS
    )


def _extrapolate(pose: np.ndarray, odometry: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """(F, 3) the pose after ``steps`` (F,) (fractional) repeats of ``odometry`` (3,), to first
    order in the motion of a step."""
    theta = pose[2] + odometry[2] * steps
    cos, sin = math.cos(pose[2]), math.sin(pose[2])
    x = pose[0] + (cos * odometry[0] - sin * odometry[1]) * steps
    y = pose[1] + (sin * odometry[0] + cos * odometry[1]) * steps
    return np.stack((x, y, theta), axis=1)


def greedy(
    criterion: str = "information", explore_s: float = 20.0, revisit_s: float | None = None
) -> Planner:
    """One-step expected gain (``Planner`` with horizon 1)."""
    return Planner(criterion, explore_s, revisit_s)


class Lookahead(Planner):
    """A :class:`Planner` whose horizon is ``horizon_s`` seconds of camera frames (at least
    one step; 0.4 s is one ``gutmann`` step and four ``thesis_synthetic`` steps), the slew to
    each target and the frames it costs accounted for."""

    def __init__(
        self,
        horizon_s: float = 0.4,
        criterion: str = "information",
        explore_s: float = 20.0,
        discount: float = 1.0,
        revisit_s: float | None = None,
    ) -> None:
        if not (isinstance(horizon_s, int | float) and horizon_s > 0):
            raise EnvArgumentError(f"horizon_s: expected a time > 0 [s], got {horizon_s!r}")
        super().__init__(criterion, explore_s, revisit_s, discount=discount)
        self.horizon_s = float(horizon_s)

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        self.horizon = max(1, round(self.horizon_s / env.scenario.dt))
        super().reset(env, seed)


PLAN_PLANNER = "lookahead"
"""The planner whose scores :func:`plan_features` exposes (the best shipped controller)."""


def plan_features(planner: Planner) -> np.ndarray:
    """(C + 2,) float32 what ``planner`` decides on at this step (:meth:`Planner.plan`), as an
    observation term: the expected gain of each of its C candidate targets over the largest
    one's magnitude (zeros where all are 0), then 1 and the pan fraction of the direction to
    explore where one takes precedence, else 0 and 0."""
    explore, gains = planner.plan()
    largest = float(np.abs(gains).max()) if gains.size else 0.0
    scaled = gains / largest if largest > 0.0 else np.zeros_like(gains)
    precedence = (0.0, 0.0) if explore is None else (1.0, explore / planner._env.pan_limit)
    return np.concatenate((scaled, precedence)).astype(np.float32)


def with_plan(observation: Any, planner: Planner) -> dict[str, Any]:
    """The :class:`PlanObservation` of the env's ``observation``: it and ``planner``'s
    :func:`plan_features`."""
    return {"belief": observation, "plan": plan_features(planner)}


class PlanObservation(gym.Wrapper):
    """``AiboActive-v0`` whose observation is a Dict of the env's own (``belief``) and
    :func:`plan_features` of :data:`PLAN_PLANNER` (``plan``), the planner run beside the agent
    on the env's belief at every step (it reads no truth). The features are those the
    controller computes, so a policy can learn from what the planner weighs; ``ppo:`` policies
    trained on it get the same features in ``active compare``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._planner = make(PLAN_PLANNER)
        plan = spaces.Box(-1.0, 1.0, (self._planner.candidates + 2,), np.float32)
        self.observation_space = spaces.Dict({"belief": env.observation_space, "plan": plan})

    def reset(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        observation, info = self.env.reset(**kwargs)
        self._planner.reset(self.env.unwrapped, kwargs.get("seed"))
        return with_plan(observation, self._planner), info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        return with_plan(observation, self._planner), reward, terminated, truncated, info


class PlannedPolicy:
    """A ``ppo:`` policy trained on :class:`PlanObservation`: the same planner beside it."""

    def __init__(self, policy: learned.PolicyController) -> None:
        self._policy = policy
        self._planner = make(PLAN_PLANNER)
        self.control = policy.control
        self.observation = policy.observation

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        self._planner.reset(env, seed)
        self._policy.reset(env, seed)

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> Any:
        return self._policy(with_plan(observation, self._planner), info)


FACTORIES: dict[str, Callable[..., Controller]] = {
    "sweep": Sweep,
    "fixed": Fixed,
    "random": Random,
    "greedy": greedy,
    "lookahead": Lookahead,
}
"""The built-in controllers by name, as :func:`make` knows them."""


def make(spec: str) -> Controller:
    """A controller from a spec: ``NAME``, ``NAME(ARG, ...)`` or ``NAME(KEY=VALUE, ...)``
    with a name of :data:`FACTORIES` (numbers and words as arguments), or ``ppo:PATH`` for a
    saved Stable-Baselines3 PPO model."""
    if not isinstance(spec, str) or not spec.strip():
        raise EnvArgumentError(f"controller: expected a controller spec, got {spec!r}")
    text = spec.strip()
    if text.startswith("ppo:"):
        policy = learned.PolicyController(text[4:])
        return PlannedPolicy(policy) if policy.takes_plan else policy
    name, _, rest = text.partition("(")
    name = name.strip()
    if name not in FACTORIES:
        raise EnvArgumentError(
            f"controller {text!r}: unknown name {name!r}; expected one of "
            f"{', '.join(FACTORIES)} or ppo:PATH"
        )
    if rest and not rest.endswith(")"):
        raise EnvArgumentError(f"controller {text!r}: expected NAME(ARG, ...)")
    positional: list[Any] = []
    keywords: dict[str, Any] = {}
    for part in filter(None, (piece.strip() for piece in rest[:-1].split(","))):
        key, equals, value = part.partition("=")
        if equals:
            keywords[key.strip()] = _value(value)
        elif keywords:
            raise EnvArgumentError(f"controller {text!r}: positional argument after keywords")
        else:
            positional.append(_value(part))
    try:
        return FACTORIES[name](*positional, **keywords)
    except TypeError as error:
        raise EnvArgumentError(f"controller {text!r}: {error}") from None


def _value(text: str) -> Any:
    text = text.strip()
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
