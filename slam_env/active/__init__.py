"""Active SLAM: where the AIBO looks becomes a Gymnasium task (``slam_env/AiboActive-v0``,
:class:`~slam_env.active.env.AiboActiveEnv`) with an estimator running inside, a reward of
named terms (:mod:`~slam_env.active.rewards`), belief observations
(:mod:`~slam_env.active.observations`), baseline controllers
(:mod:`~slam_env.active.controllers`) and their comparison (:mod:`~slam_env.active.compare`).
``docs/active.md`` describes the task and the baselines' figures."""

from slam_env.active.env import AiboActiveEnv, make_env

__all__ = ["AiboActiveEnv", "make_env"]
