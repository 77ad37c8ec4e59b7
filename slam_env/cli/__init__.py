"""The ``slam-env`` command line. Each verb lives in a module of this package that exposes
``register(subparsers)``; errors of the project's hierarchies become one-line messages."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

import estimators
import scenarios
from slam_env.errors import SlamEnvError

VERB_MODULES = (
    "slam_env.cli.bench",
    "slam_env.cli.sim",
    "slam_env.cli.data",
    "slam_env.cli.experiments",
    "slam_env.cli.calibration",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slam-env",
        description="Simulate an AIBO on a RoboCup field, run SLAM estimators, compare them.",
    )
    subparsers = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for module_name in VERB_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (SlamEnvError, estimators.EstimatorError, scenarios.ScenarioError) as error:
        print(f"slam-env {args.verb}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        # What the checks before the work could not foresee (a disk that fills up, a file
        # removed meanwhile) is still one line naming the path, not a traceback.
        print(f"slam-env {args.verb}: error: {_describe(error)}", file=sys.stderr)
        return 2


def _describe(error: OSError) -> str:
    """``PATH: strerror`` (the path the system call failed on, if it named one)."""
    reason = error.strerror or str(error)
    return f"{error.filename}: {reason}" if error.filename is not None else reason


if __name__ == "__main__":
    sys.exit(main())
