"""``slam-env bench NAME [--json FILE]``: run benchmarks and print their figures."""

from __future__ import annotations

import argparse

from slam_env import bench, files
from slam_env.cli.arguments import REPLACED, declare_paths, plain_help


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="run benchmarks and print their figures",
        description=plain_help(__doc__),
    )
    # Checked by its type, not by choices: Python 3.11's argparse checks an empty nargs="*"
    # list against the choices and refuses it ("invalid choice: []").
    parser.add_argument(
        "names",
        nargs="*",
        type=_benchmark,
        metavar="NAME",
        help=f"benchmarks to run, of {', '.join(bench.BENCHMARKS)} (default: all)",
    )
    parser.add_argument(
        "--json", metavar="FILE", help=f"also write the figures as JSON ({REPLACED})"
    )
    parser.add_argument(
        "--quick", action="store_true", help="smaller problem sizes, for a smoke test"
    )
    parser.set_defaults(func=_run)
    declare_paths(parser, outputs=("json",))


def _benchmark(text: str) -> str:
    if text not in bench.BENCHMARKS:
        raise argparse.ArgumentTypeError(
            f"invalid choice: {text!r} (choose from {', '.join(bench.BENCHMARKS)})"
        )
    return text


def _run(args: argparse.Namespace) -> int:
    context = bench.context(quick=args.quick)
    figures = []
    for name in args.names or list(bench.BENCHMARKS):
        for figure in bench.run(name, quick=args.quick):
            print(figure, flush=True)
            figures.append({**figure.as_dict(), **context})
    if args.json:
        files.write_json(args.json, figures)
    return 0
