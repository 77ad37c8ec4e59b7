"""slam-env: a simulated Sony AIBO on a RoboCup field, for landmark SLAM.

Importing the package registers ``slam_env/AiboField-v0`` and the active SLAM task
``slam_env/AiboActive-v0`` with Gymnasium. Its subpackages
(``slam_env.dataset``, ``slam_env.evaluation``, ``slam_env.experiments``, ``slam_env.viz``, ...)
are importable as attributes (``slam_env.experiments.run(...)``) and load on first use, so that
``import slam_env`` stays light.
"""

import importlib
import types

import gymnasium

from slam_env._about import ACTIVE_ENV_ID, ENV_ID, __version__
from slam_env.errors import (
    DatasetError,
    DatasetFormatError,
    DatasetVersionError,
    EnvArgumentError,
    ExperimentError,
    InvalidActionError,
    LogParseError,
    OutputPathError,
    ResourceLimitError,
    SlamEnvError,
)
from slam_env.pilot import autopilot

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="slam_env.env:make_env")
if ACTIVE_ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ACTIVE_ENV_ID, entry_point="slam_env.active.env:make_env")

_SUBMODULES = frozenset(
    {
        "active",
        "bench",
        "cli",
        "dataset",
        "env",
        "episode",
        "errors",
        "evaluation",
        "experiments",
        "field",
        "files",
        "physics",
        "pilot",
        "processes",
        "progress",
        "resources",
        "render",
        "se2",
        "sensors",
        "viz",
    }
)


def __getattr__(name: str) -> types.ModuleType:
    """``slam_env.<subpackage>`` imported on first attribute access (PEP 562)."""
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ACTIVE_ENV_ID",
    "ENV_ID",
    "DatasetError",
    "DatasetFormatError",
    "DatasetVersionError",
    "EnvArgumentError",
    "ExperimentError",
    "InvalidActionError",
    "LogParseError",
    "OutputPathError",
    "ResourceLimitError",
    "SlamEnvError",
    "__version__",
    "autopilot",
]
