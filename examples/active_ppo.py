"""Train PPO on the active head task, warm-started by imitating the ``lookahead`` controller,
then compare it with the hand controllers on seeds disjoint from training.

    pip install -e ".[rl]"
    python examples/active_ppo.py --scenario thesis_synthetic --output out/ppo

Training, all of it inside the printed wall time (the whole recipe: recording, cloning, PPO):

1. **Recording**: ``--expert`` (``lookahead``, the best hand controller) drives
   ``slam_env/AiboActive-v0`` (``control="head"``, a pan target while the autopilot drives the
   body; ``--control head_grid`` for 19 discrete targets; the ``belief_vector`` observation
   beside the ``lookahead`` planner's scores of every target, ``controllers.PlanObservation``,
   without them with ``--no-plan``) for ``--record-episodes`` episodes of
   ``--episode-steps`` on seeds 0, 1, ...; every (observation, expert action) pair is kept.
   ``--dagger`` rounds more follow, in which the cloned policy acts and the expert only labels
   what it would have done (DAgger), so that the policy learns the states its own mistakes
   lead to.
2. **Behaviour cloning**: the PPO policy network's mean action (``Box``; ``head_grid``: its
   logits, by cross-entropy) is fitted to the expert's actions by supervised regression, and
   its value network to the recorded discounted returns of the chosen reward.
3. **PPO fine-tuning**: Stable-Baselines3's PPO for ``--timesteps`` more steps on ``--envs``
   copies (seeded after the recording seeds), with a small learning rate and clip range and a
   narrow action noise, so that it does not unlearn the warm start. ``--no-clone`` gives plain
   PPO from scratch (``--no-clone --no-plan``: the recipe before the warm start).

Evaluation: ``slam_env.active.compare`` (what ``slam-env active compare`` runs) on whole
episodes of seeds ``--first-seed`` .. ``--first-seed + --seeds - 1`` (1000 and up by default,
never a training seed), the policy as ``ppo:MODEL.zip`` beside the sweep and ``lookahead``;
the gain fraction printed is (sweep - policy) / (sweep - lookahead) of the mean robot error.
The same comparison from the command line:

    slam-env active compare --scenario thesis_synthetic --first-seed 1000 \\
        --controllers "sweep;lookahead;ppo:out/ppo/ppo.zip"
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import slam_env
from slam_env.active import controllers
from slam_env.active.compare import compare
from slam_env.experiments.executors import executor_for

REWARDS = {
    "information": {"map_gain": 1.0e4},
    "error": {"position_error": -1.0e3},
}
"""``information``: the env's deployable default; ``error``: the privileged true position error
(per mm), which scores what the comparison scores."""


def make_env(args: argparse.Namespace) -> gym.Env:
    env = gym.make(
        slam_env.ACTIVE_ENV_ID,
        scenario=args.scenario,
        overrides={"max_episode_steps": args.episode_steps},
        control=args.control,
        observation="belief_vector",
        reward=REWARDS[args.reward],
    )
    return controllers.PlanObservation(env) if args.plan else env


def record(
    args: argparse.Namespace, seeds: range, model: PPO | None
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """(observations (N, D) by key (``belief``, and ``plan`` with ``--plan``), expert
    actions (N,) (pan fractions; ``head_grid``: indices), discounted returns (N,)) of one
    episode per seed: the expert acts where ``model`` is None, else the model acts
    (deterministic) and the expert labels."""
    observations, actions, returns = [], [], []
    for seed in seeds:
        env = make_env(args)
        active = env.unwrapped
        expert = controllers.make(args.expert)
        observation, info = env.reset(seed=seed)
        expert.reset(active, seed)
        rewards = []
        while True:
            label = float(np.asarray(expert(observation, info))[0])
            if args.control == "head_grid":
                label = int(np.argmin(np.abs(active.pan_targets - label * active.pan_limit)))
            observations.append(observation if args.plan else {"belief": observation})
            actions.append(label)
            if model is None:
                action = label if args.control == "head_grid" else np.array([label], np.float32)
            else:
                action, _ = model.predict(observation, deterministic=True)
            observation, reward, terminated, truncated, info = env.step(action)
            rewards.append(float(reward))
            if terminated or truncated:
                break
        env.close()
        discounted, ahead = np.empty(len(rewards)), 0.0
        for index in range(len(rewards) - 1, -1, -1):
            ahead = rewards[index] + args.gamma * ahead
            discounted[index] = ahead
        returns.append(discounted)
    stacked = {key: np.array([o[key] for o in observations], np.float32) for key in observations[0]}
    return stacked, np.array(actions), np.concatenate(returns)


def clone(
    model: PPO,
    observations: dict[str, np.ndarray],
    actions: np.ndarray,
    returns: np.ndarray,
    epochs: int,
    generator: torch.Generator,
) -> float:
    """Fit the policy's mean action (or logits) to the expert's actions and its value to the
    returns by minibatch Adam; returns the last epoch's mean policy loss."""
    policy = model.policy
    optimizer = torch.optim.Adam(policy.parameters(), lr=1.0e-3)
    inputs = {key: torch.as_tensor(value) for key, value in observations.items()}
    if not isinstance(model.observation_space, gym.spaces.Dict):
        inputs = inputs["belief"]
    count = len(actions)
    targets = torch.as_tensor(actions)
    value_targets = torch.as_tensor(returns, dtype=torch.float32)
    scale = float(value_targets.abs().mean()) or 1.0  # the value loss on the policy's scale
    policy.set_training_mode(True)
    losses = []
    for _epoch in range(epochs):
        losses = []
        for batch in torch.randperm(count, generator=generator).split(256):
            batch_inputs = (
                {key: value[batch] for key, value in inputs.items()}
                if isinstance(inputs, dict)
                else inputs[batch]
            )
            distribution = policy.get_distribution(batch_inputs).distribution
            if model.action_space.shape == ():
                loss = F.cross_entropy(distribution.logits, targets[batch].long())
            else:
                loss = F.mse_loss(distribution.mean[:, 0], targets[batch].float())
            value = policy.predict_values(batch_inputs)[:, 0]
            value_loss = F.mse_loss(value / scale, value_targets[batch] / scale)
            optimizer.zero_grad()
            (loss + value_loss).backward()
            optimizer.step()
            losses.append(loss.item())
    policy.set_training_mode(False)
    return float(np.mean(losses))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="thesis_synthetic")
    parser.add_argument("--expert", default="lookahead", help="the controller imitated")
    parser.add_argument("--record-episodes", type=int, default=8, help="expert episodes")
    parser.add_argument("--dagger", type=int, default=2, help="rounds of policy episodes")
    parser.add_argument("--dagger-episodes", type=int, default=4, help="episodes per round")
    parser.add_argument("--clone-epochs", type=int, default=30)
    parser.add_argument("--no-clone", action="store_true", help="plain PPO from scratch")
    parser.add_argument(
        "--plan",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the planner's scores beside the belief (controllers.PlanObservation)",
    )
    parser.add_argument("--timesteps", type=int, default=40_000, help="PPO fine-tuning")
    parser.add_argument("--learning-rate", type=float, default=3.0e-5)
    parser.add_argument("--clip-range", type=float, default=0.05)
    parser.add_argument("--action-std", type=float, default=0.1, help="Box: initial noise")
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--seed", type=int, default=0, help="torch and PPO seed")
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
    recorded = 0 if args.no_clone else args.record_episodes + args.dagger * args.dagger_episodes
    if args.first_seed < recorded + args.envs:
        parser.error("--first-seed: evaluation seeds must not include the training seeds")
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # a small MLP: threads cost more than they bring on 2 cores
    args.output.mkdir(parents=True, exist_ok=True)

    envs = make_vec_env(lambda: make_env(args), n_envs=args.envs, seed=recorded)
    fine_tuning = (
        {}
        if args.no_clone
        else {
            "learning_rate": args.learning_rate,
            "clip_range": args.clip_range,
            "policy_kwargs": {"log_std_init": math.log(args.action_std)},
        }
    )
    model = PPO(
        "MultiInputPolicy" if args.plan else "MlpPolicy",
        envs,
        n_steps=512,
        batch_size=256,
        gamma=args.gamma,
        seed=args.seed,
        device="cpu",
        **fine_tuning,
    )
    started = time.perf_counter()
    if not args.no_clone:
        generator = torch.Generator().manual_seed(args.seed)
        data = record(args, range(args.record_episodes), None)
        loss = clone(model, *data, args.clone_epochs, generator)
        print(
            f"cloned {args.expert} on {len(data[1])} pairs: loss {loss:.4f} "
            f"({time.perf_counter() - started:.0f} s)"
        )
        first = args.record_episodes
        for _round in range(args.dagger):
            seeds = range(first, first + args.dagger_episodes)
            first += args.dagger_episodes
            more = record(args, seeds, model)
            data = (
                {key: np.concatenate((data[0][key], more[0][key])) for key in data[0]},
                np.concatenate((data[1], more[1])),
                np.concatenate((data[2], more[2])),
            )
            loss = clone(model, *data, args.clone_epochs, generator)
            print(
                f"DAgger round: {len(data[1])} pairs, loss {loss:.4f} "
                f"({time.perf_counter() - started:.0f} s)"
            )
    specs = ["sweep", args.expert]
    if not args.no_clone and args.timesteps:
        model.save(args.output / "cloned.zip")  # compared too: what fine-tuning adds
        specs.append(f"ppo:{args.output / 'cloned.zip'}")
    if args.timesteps:
        clock = time.perf_counter()
        model.learn(total_timesteps=args.timesteps)
        print(f"PPO: {args.timesteps} steps in {time.perf_counter() - clock:.0f} s")
    training_s = time.perf_counter() - started
    path = args.output / "ppo.zip"
    model.save(path)
    envs.close()
    print(
        f"trained in {training_s:.0f} s ({'PPO only' if args.no_clone else 'cloning + PPO'}, "
        f"{args.timesteps} PPO steps), reward {args.reward}: {path}"
    )

    seeds = range(args.first_seed, args.first_seed + args.seeds)
    with executor_for(workers=args.workers) as (executor, _slots):
        comparison = compare(
            args.scenario,
            [*specs, f"ppo:{path}"],
            seeds,
            max_steps=args.eval_steps,
            executor=executor,
        )
    print(comparison.table())
    sweep, expert, *_, policy = (row.mean("robot_error_mean") for row in comparison.rows)
    print(
        f"gain fraction (sweep - policy) / (sweep - {args.expert}): "
        f"{(sweep - policy) / (sweep - expert):.2f}"
    )
    (args.output / "compare.json").write_text(json.dumps(comparison.as_dict(), indent=2) + "\n")


if __name__ == "__main__":
    main()
