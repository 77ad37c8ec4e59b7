"""Rerun's command-line convention without rerun: the flags of ``rr.script_add_args`` plus
``--spawn`` (:func:`add_rerun_args`) and whether any of them was given (:func:`rerun_requested`).

The flags are declared here rather than taken from ``rr.script_add_args`` while a parser is
built, so that building one (every start of ``slam-env``, ``--help`` included) does not import
rerun, which costs most of a second; ``tests/slam_env/viz/test_flags.py`` checks that they are
exactly rerun's. This module must not import rerun; :mod:`slam_env.viz.session` turns the parsed
flags into a recording.
"""

from __future__ import annotations

import argparse
from typing import Any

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

RERUN_SINKS = ("save", "connect", "serve", "stdout", "spawn")
"""The flags (as ``argparse`` destinations) that send the recording somewhere."""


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
    """Whether any Rerun sink (:data:`RERUN_SINKS`) was asked for on the command line."""
    return any(getattr(args, flag, None) for flag in RERUN_SINKS)
