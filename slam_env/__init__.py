"""slam-env: a simulated Sony AIBO on a RoboCup field, for landmark SLAM."""

from slam_env.errors import DatasetError, ExperimentError, InvalidActionError, SlamEnvError

__version__ = "0.1.0"

__all__ = [
    "DatasetError",
    "ExperimentError",
    "InvalidActionError",
    "SlamEnvError",
    "__version__",
]
