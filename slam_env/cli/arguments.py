"""Arguments several verbs share: ``KEY=VALUE`` settings (scenario overrides, estimator
parameters) and the value parsing behind them, and Rerun's script flags.

The Rerun flags are declared here rather than taken from ``rr.script_add_args`` while the
parser is built, so that building it (every start of ``slam-env``, ``--help`` included) does not
import rerun, which costs most of a second; ``tests/slam_env/test_viz.py`` checks that they are
exactly rerun's. :mod:`slam_env.viz`, and with it rerun, is imported only when one of them is
used (:func:`print_and_log`).
"""

from __future__ import annotations

import argparse
import tomllib
from collections.abc import Callable
from typing import Any

from slam_env import files


def parse_value(text: str) -> Any:
    """A value from the command line: ``true``/``false`` in any case, an integer, a float, any
    other TOML value (an array such as ``[0.0, 0.75]``, a quoted string), or else the text
    itself (stripped)."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` as ``(key, parse_value(value))``; an ``argparse`` type."""
    key, separator, value = text.partition("=")
    if not separator or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), parse_value(value)


def add_settings_argument(
    parser: argparse.ArgumentParser, flag: str, *, dest: str, help: str
) -> None:
    """A repeatable ``flag KEY=VALUE``, collected in ``dest`` as ``(key, value)`` pairs."""
    parser.add_argument(
        flag, action="append", default=[], type=setting, metavar="KEY=VALUE", dest=dest, help=help
    )


def check_output_files(args: argparse.Namespace, *names: str) -> None:
    """Refuse, before any work starts, every output file among the options ``names``
    (attribute names such as ``"json"``, ``"save"``) that was given and could not be written
    (:func:`slam_env.files.check_output_file`; raises ``OutputPathError`` naming the flag)."""
    for name in names:
        value = getattr(args, name, None)
        if value:
            files.check_output_file(value, flag="--" + name.replace("_", "-"))


def _int_at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < least:
        raise argparse.ArgumentTypeError(f"expected an integer >= {least}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1; an ``argparse`` type."""
    return _int_at_least(text, 1)


def seed(text: str) -> int:
    """A seed: an integer >= 0, as ``numpy.random.default_rng`` and ``Env.reset`` take; an
    ``argparse`` type."""
    return _int_at_least(text, 0)


RERUN_SCRIPT_FLAGS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("--headless", {"action": "store_true", "help": "Don't show GUI"}),
    (
        "--connect",
        {"dest": "connect", "action": "store_true", "help": "Connect to an external viewer"},
    ),
    (
        "--serve",
        {
            "dest": "serve",
            "action": "store_true",
            "help": "Host a GRPC & web server and open a web viewer connecting to it.",
        },
    ),
    ("--url", {"type": str, "default": None, "help": "Connect to this Rerun URL"}),
    ("--save", {"type": str, "default": None, "help": "Save data to a .rrd file at this path"}),
    (
        "--stdout",
        {
            "dest": "stdout",
            "action": "store_true",
            "help": "Log data to standard output, to be piped into a Rerun Viewer",
        },
    ),
)
"""The flags of ``rr.script_add_args`` (rerun-sdk 0.41), as its ``add_argument`` calls."""

_RERUN_SINKS = ("save", "connect", "serve", "stdout", "spawn")


def add_rerun_args(parser: argparse.ArgumentParser) -> None:
    """Add Rerun's script flags (those of ``rr.script_add_args``: ``--save FILE.rrd``,
    ``--connect``, ``--url``, ``--serve``, ``--stdout``, ``--headless``) and ``--spawn`` to
    ``parser``, in their own help group. Without any of them nothing is logged and nothing is
    paid."""
    group = parser.add_argument_group(
        "Rerun viewer",
        "log the run to Rerun (nothing is logged unless one of these is given; "
        "open a saved file with `rerun FILE.rrd`)",
    )
    for flag, options in RERUN_SCRIPT_FLAGS:
        group.add_argument(flag, **options)
    group.add_argument(
        "--spawn", action="store_true", help="Start a native Rerun Viewer and log to it"
    )


def rerun_requested(args: argparse.Namespace) -> bool:
    """Whether any Rerun sink was asked for on the command line."""
    return any(getattr(args, flag, None) for flag in _RERUN_SINKS)


def print_and_log(
    args: argparse.Namespace, text: str, log: Callable[[Any, Any], None] | None = None
) -> None:
    """Print ``text`` (unless empty). When a Rerun flag was given, that happens inside
    ``slam_env.viz.rerun_session(args)``, after ``log(viz, recording)`` (so ``--stdout`` moves
    the printing to stderr); only then are ``slam_env.viz`` and rerun imported."""
    if log is None or not rerun_requested(args):
        if text:
            print(text)
        return
    from slam_env import viz

    with viz.rerun_session(args) as recording:
        log(viz, recording)
        if text:
            print(text)
