"""The active task's configuration (HighwayEnv style: one typed, validated dataclass built from
the keyword arguments of ``gymnasium.make("slam_env/AiboActive-v0", ...)``), the reward's named
terms and their default weights, and the estimator the env runs inside.

Every bad value raises ``slam_env.EnvArgumentError`` naming the argument and what was expected.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

import estimators
from estimators import Estimator
from estimators.models import measurement_coefficients
from scenarios import Scenario
from scenarios.noise import matched_noise
from slam_env.errors import EnvArgumentError

CONTROLS = ("head", "head_grid", "gait", "both")
"""``head``: a pan target ``Box(1)`` in [-1, 1] (x 89.6 deg), the autopilot drives the body;
``head_grid``: the same as ``Discrete(pan_grid)`` evenly spaced targets; ``gait``: the gait
``Box(3)`` normalised by the gait limits, the head as the scenario has it; ``both``: ``Box(4)``,
the gait then the pan target."""

OBSERVATIONS = ("raw", "belief", "belief_vector")
"""``raw``: ``AiboField-v0``'s Dict; ``belief``: a Dict of the estimator's belief in fixed
slots (``slam_env.active.observations``); ``belief_vector``: the same flattened into one Box
(what ``gymnasium.wrappers.FlattenObservation`` makes of ``belief``)."""

NOISE_PROFILES = ("matched", "thesis")
"""The estimator's default noise: ``matched`` (``scenarios.noise.matched_noise``, the scenario's
own generating models) or ``thesis`` (the scenario's ``[estimators.<name>]`` table)."""

REWARD_TERMS = (
    "position_gain",
    "map_gain",
    "pose_logdet_gain",
    "entropy_gain",
    "position_error",
    "new_landmarks",
    "head_travel",
    "gait_effort",
)
"""The reward's named terms (``slam_env.active.rewards`` defines each); the reward is their
sum weighted by :class:`RewardWeights`."""

MEASUREMENT_KEYS = ("range_noise", "bearing_noise", "min_range_noise", "noise_reading")
"""The estimator parameters that make its measurement noise Q."""

DEFAULT_WEIGHTS = {"map_gain": 1.0e4}
"""The default reward: information gain on the robot's position and the map (A-optimal over
every position the belief holds) per cm^2 of trace removed, deployable because it needs no
ground truth. Measured on the baselines (``docs/active.md``), a gain on the robot's position
alone is a poor guide (the exactly known start pose gains nothing from looking while the map
is best built), and the estimator's covariance understates the true gain of a better head
policy, so ``position_error`` (privileged) is the term to add where truth is available."""


@dataclasses.dataclass(frozen=True)
class RewardWeights:
    """The weight of each term of :data:`REWARD_TERMS` (0 leaves it out of the reward; every
    term is reported in ``info["reward_terms"]`` whatever its weight)."""

    position_gain: float = 0.0
    map_gain: float = 0.0
    pose_logdet_gain: float = 0.0
    entropy_gain: float = 0.0
    position_error: float = 0.0
    new_landmarks: float = 0.0
    head_travel: float = 0.0
    gait_effort: float = 0.0

    @classmethod
    def build(cls, weights: Mapping[str, float] | None) -> RewardWeights:
        """From ``{term: weight}`` (None: :data:`DEFAULT_WEIGHTS`); terms left out weigh 0."""
        if weights is None:
            weights = DEFAULT_WEIGHTS
        if not isinstance(weights, Mapping):
            raise EnvArgumentError(f"reward: expected a mapping of term to weight, got {weights!r}")
        unknown = sorted(set(weights) - set(REWARD_TERMS))
        if unknown:
            raise EnvArgumentError(
                f"reward: unknown terms {unknown}; expected some of {list(REWARD_TERMS)}"
            )
        values = {}
        for term, weight in weights.items():
            if isinstance(weight, bool) or not isinstance(weight, int | float):
                raise EnvArgumentError(f"reward.{term}: expected a number, got {weight!r}")
            if not math.isfinite(weight):
                raise EnvArgumentError(f"reward.{term}: expected a finite number, got {weight}")
            values[term] = float(weight)
        return cls(**values)

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class ActiveConfig:
    """The validated arguments of ``AiboActiveEnv`` (see its docstring for each)."""

    control: str = "head"
    observation: str = "belief_vector"
    estimator: str = "ekf"
    estimator_params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    noise: str = "matched"
    reward: RewardWeights = dataclasses.field(default_factory=lambda: RewardWeights.build(None))
    pan_grid: int = 19
    privileged: bool = False
    divergence: float | None = None
    seen_horizon: float = 30.0

    @classmethod
    def build(
        cls,
        *,
        control: str = "head",
        observation: str = "belief_vector",
        estimator: str = "ekf",
        estimator_params: Mapping[str, Any] | None = None,
        noise: str = "matched",
        reward: Mapping[str, float] | None = None,
        pan_grid: int = 19,
        privileged: bool = False,
        divergence: float | None = None,
        seen_horizon: float = 30.0,
    ) -> ActiveConfig:
        _choice("control", control, CONTROLS)
        _choice("observation", observation, OBSERVATIONS)
        _choice("noise", noise, NOISE_PROFILES)
        if not isinstance(estimator, str) or estimator not in estimators.names():
            raise EnvArgumentError(
                f"estimator: expected one of {estimators.names()}, got {estimator!r}"
            )
        if estimator_params is not None and not isinstance(estimator_params, Mapping):
            raise EnvArgumentError(
                f"estimator_params: expected a mapping of parameter to value, got "
                f"{estimator_params!r}"
            )
        if isinstance(pan_grid, bool) or not isinstance(pan_grid, int) or pan_grid < 2:
            raise EnvArgumentError(f"pan_grid: expected an integer >= 2, got {pan_grid!r}")
        if not isinstance(privileged, bool):
            raise EnvArgumentError(f"privileged: expected True or False, got {privileged!r}")
        if privileged and observation == "belief_vector":
            raise EnvArgumentError(
                "privileged: the truth comes as its own key of a Dict observation; use "
                "observation='belief' or 'raw' (a critic can flatten it)"
            )
        if divergence is not None and not _positive(divergence):
            raise EnvArgumentError(
                f"divergence: expected None or a position error > 0 [m], got {divergence!r}"
            )
        if not _positive(seen_horizon):
            raise EnvArgumentError(f"seen_horizon: expected a time > 0 [s], got {seen_horizon!r}")
        return cls(
            control=control,
            observation=observation,
            estimator=estimator,
            estimator_params=dict(estimator_params or {}),
            noise=noise,
            reward=RewardWeights.build(reward),
            pan_grid=pan_grid,
            privileged=privileged,
            divergence=None if divergence is None else float(divergence),
            seen_horizon=float(seen_horizon),
        )

    @property
    def commands_head(self) -> bool:
        """Whether the action points the head (the inner env's head is then commanded)."""
        return self.control != "gait"


def _choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise EnvArgumentError(f"{name}: expected one of {list(choices)}, got {value!r}")


def _positive(value: object) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, int | float)
        and math.isfinite(value)
        and value > 0
    )


def estimator_parameters(config: ActiveConfig, scenario: Scenario) -> dict[str, Any]:
    """The keyword parameters the env builds its estimator with: those of the noise profile's
    values that the estimator takes, then ``config.estimator_params`` over them."""
    if config.noise == "matched":
        profile: Mapping[str, Any] = matched_noise(scenario)
    else:
        profile = scenario.estimators.get(config.estimator, {})
    accepted = estimators.parameters(config.estimator)
    chosen = {key: value for key, value in profile.items() if key in accepted}
    chosen.update(config.estimator_params)
    return chosen


def build_estimator(config: ActiveConfig, scenario: Scenario) -> Estimator:
    """The estimator of ``config`` with :func:`estimator_parameters`."""
    return estimators.make(config.estimator, **estimator_parameters(config, scenario))


@dataclasses.dataclass(frozen=True)
class MeasurementModel:
    """Q (5.4) as the estimator assumes it: ``coefficients`` (4,) = (a, b, c, var_phi) with
    sigma_r^2 = a r^2 + b r + c [m^2] and sigma_phi^2 = var_phi [rad^2]
    (``estimators.models.measurement_coefficients``)."""

    coefficients: np.ndarray

    @classmethod
    def of(cls, parameters: Mapping[str, Any]) -> MeasurementModel:
        """From an estimator's keyword parameters, the built-in mapping estimators' defaults
        where they leave one out: what the planning controllers predict with."""
        defaults = estimators.parameters("ekf")
        value = {key: parameters.get(key, defaults[key]) for key in MEASUREMENT_KEYS}
        return cls(
            measurement_coefficients(
                float(value["range_noise"]),
                float(value["bearing_noise"]),
                float(value["min_range_noise"]),
                str(value["noise_reading"]),
            )
        )

    def variances(self, ranges: np.ndarray) -> tuple[np.ndarray, float]:
        """(sigma_r^2 (n,) [m^2], sigma_phi^2 [rad^2]) at predicted ``ranges`` (n,) [m]."""
        a, b, c, var_phi = self.coefficients.tolist()
        return a * ranges * ranges + b * ranges + c, var_phi
