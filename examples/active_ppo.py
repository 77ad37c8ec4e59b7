"""Train PPO on the active head task, then compare it with the hand controllers on seeds
disjoint from training.

    pip install -e ".[rl]"
    python examples/active_ppo.py --scenario thesis_synthetic --timesteps 600000 --output out/ppo

Training: ``slam_env/AiboActive-v0`` with ``control="head"`` (a pan target, the autopilot drives
the body; ``--control head_grid`` for 19 discrete targets), the ``belief_vector`` observation
and the chosen reward, on ``--envs`` copies seeded 0..envs-1 at their first reset (later
episodes continue those streams), episodes cut to ``--episode-steps``. Evaluation:
``slam_env.active.compare`` (what ``slam-env active compare`` runs) on whole episodes of seeds
``--first-seed`` .. ``--first-seed + --seeds - 1`` (1000 and up by default, never a training
seed), the policy as ``ppo:MODEL.zip`` beside the sweep and the best hand controller
(``lookahead``). The same
comparison from the command line:

    slam-env active compare --scenario thesis_synthetic --first-seed 1000 \\
        --controllers "sweep;lookahead;ppo:out/ppo/ppo.zip"
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import slam_env
from slam_env.active.compare import compare
from slam_env.experiments.executors import executor_for

REWARDS = {
    "information": {"map_gain": 1.0e4},
    "error": {"position_error": -1.0e3},
}
"""``information``: the env's deployable default; ``error``: the privileged true position error
(per mm), which scores what the comparison scores."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="thesis_synthetic")
    parser.add_argument("--timesteps", type=int, default=600_000)
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--episode-steps", type=int, default=1000)
    parser.add_argument("--reward", choices=sorted(REWARDS), default="error")
    parser.add_argument(
        "--control", choices=("head", "head_grid"), default="head", help="Box(1) or Discrete"
    )
    parser.add_argument("--seeds", type=int, default=8, help="evaluation episodes")
    parser.add_argument("--first-seed", type=int, default=1000, help="first evaluation seed")
    parser.add_argument("--eval-steps", type=int, default=None, help="cut evaluation episodes")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--output", type=Path, default=Path("out/active_ppo"))
    args = parser.parse_args()
    if args.first_seed < args.envs:
        parser.error("--first-seed: evaluation seeds must not include the training seeds")
    torch.set_num_threads(1)  # a small MLP: threads cost more than they bring on 2 cores
    args.output.mkdir(parents=True, exist_ok=True)

    envs = make_vec_env(
        lambda: gym.make(
            slam_env.ACTIVE_ENV_ID,
            scenario=args.scenario,
            overrides={"max_episode_steps": args.episode_steps},
            control=args.control,
            observation="belief_vector",
            reward=REWARDS[args.reward],
        ),
        n_envs=args.envs,
        seed=0,
    )
    model = PPO("MlpPolicy", envs, n_steps=512, batch_size=256, gamma=0.99, seed=0, device="cpu")
    started = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    training_s = time.perf_counter() - started
    path = args.output / "ppo.zip"
    model.save(path)
    envs.close()
    print(
        f"trained PPO for {args.timesteps} steps in {training_s:.0f} s "
        f"({args.timesteps / training_s:.0f} steps/s), reward {args.reward}: {path}"
    )

    seeds = range(args.first_seed, args.first_seed + args.seeds)
    with executor_for(workers=args.workers) as (executor, _slots):
        comparison = compare(
            args.scenario,
            ["sweep", "lookahead", f"ppo:{path}"],
            seeds,
            max_steps=args.eval_steps,
            executor=executor,
        )
    print(comparison.table())
    (args.output / "compare.json").write_text(json.dumps(comparison.as_dict(), indent=2) + "\n")


if __name__ == "__main__":
    main()
