"""A learned head controller: a Stable-Baselines3 policy saved by ``model.save(PATH)``, run
deterministically on the env's ``belief_vector`` observation (the ``rl`` extra:
``pip install 'slam-env[rl]'``; ``examples/active_ppo.py`` trains one)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from slam_env.active.env import AiboActiveEnv
from slam_env.errors import EnvArgumentError


class PolicyController:
    """The PPO policy saved at ``path`` (a ``.zip``), deterministic. Its action space says
    the control: ``Box(1)`` is ``head``, ``Discrete`` is ``head_grid``."""

    observation = "belief_vector"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise EnvArgumentError(f"ppo:{path}: no such model file")
        try:
            # deferred: Stable-Baselines3 and torch are the optional rl extra, and slow to load
            from stable_baselines3 import PPO
        except ImportError:
            raise EnvArgumentError(
                "ppo: controllers need Stable-Baselines3: pip install 'slam-env[rl]'"
            ) from None
        self._model = PPO.load(self.path, device="cpu")
        observations = self._model.observation_space
        # a policy of controllers.PlanObservation: the belief beside the planner's features
        self.takes_plan = isinstance(observations, spaces.Dict) and "plan" in observations.spaces
        self._belief_space = observations["belief"] if self.takes_plan else observations
        action_space = self._model.action_space
        if isinstance(action_space, spaces.Discrete):
            self.control = "head_grid"
        elif isinstance(action_space, spaces.Box) and action_space.shape == (1,):
            self.control = "head"
        else:
            raise EnvArgumentError(
                f"ppo:{path}: expected a head policy (Box(1) or Discrete actions), got "
                f"{action_space}"
            )

    def reset(self, env: AiboActiveEnv, seed: int | None) -> None:
        expected = self._belief_space.shape
        if env.observation_space.shape != expected:
            raise EnvArgumentError(
                f"ppo:{self.path}: the policy takes observations of shape {expected}, the env "
                f"gives {env.observation_space.shape} (another scenario's pole count?)"
            )

    def __call__(self, observation: Any, info: Mapping[str, Any]) -> Any:
        if not self.takes_plan:
            observation = np.asarray(observation)
        action, _ = self._model.predict(observation, deterministic=True)
        return action
