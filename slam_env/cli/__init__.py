"""The ``slam-env`` command line. Each verb lives in a module of this package that exposes
``register(subparsers)``; errors of the project's hierarchies become one-line messages.

Before any verb works, :func:`slam_env.cli.arguments.check_paths` checks the paths it reads and
writes and :func:`slam_env.viz.flags.check_rerun_flags` its Rerun flags (one check each for
every verb). Ctrl-C (SIGINT) prints one line and exits with status 130,
SIGTERM exits with 143; both unwind the verb, so that worker processes are stopped and no half
file is left (writes are atomic).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

import estimators
import scenarios
from slam_env._about import __version__
from slam_env.cli.arguments import REPLACED, check_paths
from slam_env.errors import SlamEnvError
from slam_env.viz.flags import check_rerun_flags

VERB_MODULES = (
    "slam_env.cli.bench",
    "slam_env.cli.sim",
    "slam_env.cli.data",
    "slam_env.cli.experiments",
    "slam_env.cli.active",
    "slam_env.cli.calibration",
    "slam_env.cli.transfer",
)
INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that the verb unwinds as for Ctrl-C (a
    BaseException, like KeyboardInterrupt, so that no ``except Exception`` swallows it)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="slam-env",
        description="Simulate an AIBO on a RoboCup field, run SLAM estimators, compare them.",
        epilog=f"Output files are written atomically; {REPLACED}. 'slam-env VERB --help' "
        "describes each verb.",
    )
    parser.add_argument("--version", action="version", version=f"slam-env {__version__}")
    subparsers = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for module_name in VERB_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        print("slam-env: interrupted", file=sys.stderr)
        return INTERRUPTED
    prefix = f"slam-env {args.verb}"
    try:
        with _sigterm_unwinds():
            check_paths(args)
            check_rerun_flags(args)
            return int(args.func(args) or 0)
    except (SlamEnvError, estimators.EstimatorError, scenarios.ScenarioError) as error:
        print(f"{prefix}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        # What the checks before the work could not foresee (a disk that fills up, a file
        # removed meanwhile) is still one line naming the path, not a traceback.
        print(f"{prefix}: error: {_describe(error)}", file=sys.stderr)
        return 2
    except MemoryError as error:
        # What the memory estimates before the work did not foresee (slam_env.resources).
        print(f"{prefix}: error: out of memory: {error or 'an allocation failed'}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except Terminated:
        print(f"{prefix}: terminated", file=sys.stderr)
        return TERMINATED


@contextlib.contextmanager
def _sigterm_unwinds() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` while the block runs (in the main thread; elsewhere,
    and for callers of :func:`main` that set their own handler, nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous not in (signal.SIG_DFL, None):
        yield
        return

    def terminate(signum: int, frame: object) -> None:
        raise Terminated

    signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _describe(error: OSError) -> str:
    """``PATH: strerror`` (the path the system call failed on, if it named one)."""
    reason = error.strerror or str(error)
    return f"{error.filename}: {reason}" if error.filename is not None else reason


if __name__ == "__main__":
    sys.exit(main())
