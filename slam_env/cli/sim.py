"""``slam-env scenarios [NAME] [--stats] [--seed N]``: list the shipped scenarios; with NAME,
print that scenario (a shipped name or a TOML path) with every key written out, or with
``--stats`` simulate a whole episode under the autopilot and print its statistics."""

from __future__ import annotations

import argparse

import scenarios
from slam_env.cli.arguments import plain_help, seed
from slam_env.episode import statistics
from slam_env.pilot import autopilot


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "scenarios",
        help="list scenarios, show one, or simulate it",
        description=plain_help(__doc__),
    )
    parser.add_argument("name", nargs="?", metavar="NAME", help="a scenario name or TOML path")
    parser.add_argument(
        "--stats",
        action="store_true",
        help="simulate NAME's whole episode with the autopilot and print its statistics",
    )
    parser.add_argument("--seed", type=seed, default=0, help="seed for --stats (default 0)")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.name is None:
        if args.stats:
            raise scenarios.ScenarioError("--stats: name the scenario to simulate")
        for name in scenarios.names():
            print(f"{name:<20} {scenarios.load(name).description}")
        return 0
    scenario = scenarios.load(args.name)
    if args.stats:
        print(statistics(scenario, args.seed, autopilot))
    else:
        print(scenarios.dumps(scenario), end="")
    return 0
