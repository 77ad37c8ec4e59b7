"""Rerun's command-line convention without rerun: the flags of ``rr.script_add_args`` plus
``--spawn`` and ``--bind`` (:func:`add_rerun_args`) and whether any of them was given
(:func:`rerun_requested`).

The flags are declared here rather than taken from ``rr.script_add_args`` while a parser is
built, so that building one (every start of ``slam-env``, ``--help`` included) does not import
rerun, which costs most of a second; ``tests/slam_env/viz/test_flags.py`` checks that they are
exactly rerun's. This module must not import rerun; :mod:`slam_env.viz.session` turns the parsed
flags into a recording.
"""

from __future__ import annotations

import argparse
import ipaddress
import socket
import urllib.parse
from typing import Any

from slam_env.errors import VizError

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

DEFAULT_BIND = "127.0.0.1"
"""Where ``--serve`` listens unless ``--bind`` says otherwise: this machine only."""
GRPC_PORT = 9876
"""Rerun's gRPC port: where ``--connect`` finds a viewer, and ``--serve`` listens."""
DEFAULT_CONNECT_URL = f"rerun+http://127.0.0.1:{GRPC_PORT}/proxy"
"""Where ``--connect`` without ``--url`` finds a viewer (Rerun's default)."""
CONNECT_TIMEOUT_S = 1.0

RERUN_SINKS = ("save", "connect", "serve", "stdout", "spawn")
"""The flags (as ``argparse`` destinations) that send the recording somewhere."""


def add_rerun_args(parser: argparse.ArgumentParser) -> None:
    """Add Rerun's script flags (those of ``rr.script_add_args``: ``--save FILE.rrd``,
    ``--connect``, ``--url``, ``--serve``, ``--stdout``, ``--headless``), ``--spawn`` and
    ``--bind ADDRESS`` (where ``--serve`` listens) to ``parser``, in their own help group.
    Without any of them nothing is logged and nothing is paid."""
    group = parser.add_argument_group(
        "Rerun viewer",
        "log the run to Rerun (nothing is logged unless one of these is given; "
        "open a saved file with `rerun FILE.rrd`; --save replaces an existing file; --serve "
        "serves on this machine only unless --bind says otherwise, and prints the URL to open)",
    )
    for flag, options in RERUN_SCRIPT_FLAGS:
        group.add_argument(flag, **options)
    group.add_argument(
        "--spawn", action="store_true", help="Start a native Rerun Viewer and log to it"
    )
    group.add_argument(
        "--bind",
        default=DEFAULT_BIND,
        metavar="ADDRESS",
        help=f"with --serve: the IP address the web viewer and its gRPC server listen on "
        f"(default {DEFAULT_BIND}, this machine only; 0.0.0.0 or :: for every interface)",
    )


def rerun_requested(args: argparse.Namespace) -> bool:
    """Whether any Rerun sink (:data:`RERUN_SINKS`) was asked for on the command line."""
    return any(getattr(args, flag, None) for flag in RERUN_SINKS)


def check_rerun_flags(args: argparse.Namespace) -> None:
    """Before any work: ``--bind`` is an IP address (with ``--serve``), and a viewer answers
    where ``--connect`` is to send (rerun's own order: ``--stdout``, then ``--serve``, then
    ``--connect``), so that a mistake is one line at once, not an error after the run.

    Raises:
        VizError: naming the flag and what was expected.
    """
    if getattr(args, "stdout", False):
        return
    if getattr(args, "serve", False):
        bind_address(getattr(args, "bind", DEFAULT_BIND))
    elif getattr(args, "connect", False):
        check_viewer_answers(getattr(args, "url", None) or DEFAULT_CONNECT_URL)


def bind_address(bind: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address:
    """``--bind``'s value as an IP address, or a VizError."""
    try:
        return ipaddress.ip_address(bind)
    except ValueError:
        raise VizError(
            f"--bind {bind}: expected an IP address such as 127.0.0.1 (this machine only) "
            "or 0.0.0.0 (every interface)"
        ) from None


def check_viewer_answers(url: str) -> None:
    """Raise VizError at once unless something listens at the gRPC ``url``
    (``rerun+http://HOST:PORT/proxy``) that ``--connect`` is to send to (otherwise the SDK
    reports it only when the recording is flushed, 13 s later)."""
    parsed = urllib.parse.urlsplit(url)
    try:
        host, port = parsed.hostname, parsed.port or GRPC_PORT
    except ValueError:  # a port that is no number
        host = None
    if not host:
        raise VizError(f"--url {url}: expected a Rerun URL such as {DEFAULT_CONNECT_URL}")
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as error:
        raise VizError(
            f"--connect: no Rerun viewer answers at {url} ({error.strerror or error}); start "
            "one first (`rerun`), or use --spawn to start one"
        ) from None
