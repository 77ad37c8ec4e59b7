"""The package's identity: its version and its environment id. A leaf module, so that every
layer can name them without importing the package face (``slam_env/__init__.py``)."""

__version__ = "0.1.0"

ENV_ID = "slam_env/AiboField-v0"
"""The environment id; ``gymnasium.make(ENV_ID, scenario=...)`` builds
``slam_env.env.AiboFieldEnv`` inside a ``TimeLimit`` of the scenario's ``max_episode_steps``
(see ``slam_env.env.make_env``)."""

ACTIVE_ENV_ID = "slam_env/AiboActive-v0"
"""The active SLAM task: ``gymnasium.make(ACTIVE_ENV_ID, scenario=..., control=...)`` builds
``slam_env.active.env.AiboActiveEnv`` inside a ``TimeLimit`` (``slam_env.active.env.make_env``)."""
