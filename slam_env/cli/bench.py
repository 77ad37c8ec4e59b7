"""``slam-env bench NAME [--json FILE]``: run benchmarks and print their figures."""

from __future__ import annotations

import argparse

from slam_env import bench, files
from slam_env.cli.arguments import check_output_files


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench", help="run benchmarks and print their figures", description=__doc__
    )
    parser.add_argument(
        "names",
        nargs="*",
        choices=list(bench.BENCHMARKS),
        metavar="NAME",
        help=f"benchmarks to run (default: all of {', '.join(bench.BENCHMARKS)})",
    )
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    parser.add_argument(
        "--quick", action="store_true", help="smaller problem sizes, for a smoke test"
    )
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    check_output_files(args, "json")
    figures = []
    for name in args.names or list(bench.BENCHMARKS):
        for figure in bench.run(name, quick=args.quick):
            print(figure, flush=True)
            figures.append(figure.as_dict())
    if args.json:
        files.write_json(args.json, figures)
    return 0
