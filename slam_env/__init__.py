"""slam-env: a simulated Sony AIBO on a RoboCup field, for landmark SLAM."""

import gymnasium

from slam_env.errors import (
    DatasetError,
    DatasetFormatError,
    DatasetVersionError,
    EnvArgumentError,
    ExperimentError,
    InvalidActionError,
    LogParseError,
    OutputPathError,
    SlamEnvError,
)
from slam_env.pilot import autopilot

__version__ = "0.1.0"

#: The environment id; ``gymnasium.make(ENV_ID, scenario=...)`` builds ``slam_env.env.AiboFieldEnv``
#: inside a ``TimeLimit`` of the scenario's ``max_episode_steps`` (see ``slam_env.env.make_env``).
ENV_ID = "slam_env/AiboField-v0"
if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="slam_env.env:make_env")

__all__ = [
    "ENV_ID",
    "DatasetError",
    "DatasetFormatError",
    "DatasetVersionError",
    "EnvArgumentError",
    "ExperimentError",
    "InvalidActionError",
    "LogParseError",
    "OutputPathError",
    "SlamEnvError",
    "__version__",
    "autopilot",
]
