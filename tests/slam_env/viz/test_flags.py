"""Rerun's command-line flags: exactly ``rr.script_add_args``' plus ``--spawn`` and ``--bind``,
declared without importing rerun."""

from __future__ import annotations

import argparse
import subprocess
import sys

import rerun as rr

from slam_env.viz.flags import rerun_requested
from tests.slam_env.viz.viz_helpers import REPO, rerun_parser


def test_the_rerun_flags_follow_rerun_conventions():
    assert not rerun_requested(rerun_parser().parse_args([]))
    args = rerun_parser().parse_args(["--spawn"])
    assert args.spawn and rerun_requested(args)
    args = rerun_parser().parse_args(["--connect", "--url", "rerun+http://127.0.0.1:9876/proxy"])
    assert args.connect and rerun_requested(args)


def test_the_rerun_flags_are_exactly_those_of_rr_script_add_args():
    def described(parser: argparse.ArgumentParser) -> list[tuple]:
        return [
            (type(a), a.option_strings, a.dest, a.default, a.type, a.nargs, a.const, a.help)
            for a in parser._actions
            if a.option_strings != ["-h", "--help"]
        ]

    ours = described(rerun_parser())
    rerun_own = argparse.ArgumentParser()
    rr.script_add_args(rerun_own)
    rerun_own.add_argument(
        "--spawn", action="store_true", help="Start a native Rerun Viewer and log to it"
    )
    rerun_own.add_argument("--bind", default="127.0.0.1", help=ours[-1][-1])
    assert ours == described(rerun_own)


def test_serve_listens_on_this_machine_unless_bind_says_otherwise():
    assert rerun_parser().parse_args(["--serve"]).bind == "127.0.0.1"
    args = rerun_parser().parse_args(["--serve", "--bind", "0.0.0.0"])
    assert args.serve and args.bind == "0.0.0.0" and rerun_requested(args)
    assert not rerun_requested(rerun_parser().parse_args(["--bind", "0.0.0.0"]))


def test_building_the_command_line_imports_no_rerun():
    """Only the flags of the viewer are loaded (the package face imports nothing itself)."""
    code = (
        "import sys\n"
        "from slam_env.cli import build_parser\n"
        "build_parser().parse_args(['compare', '--scenario', 'gutmann', '--save', 'x.rrd'])\n"
        "assert 'rerun' not in sys.modules\n"
        "viewer = {name for name in sys.modules if name.startswith('slam_env.viz')}\n"
        "assert viewer == {'slam_env.viz', 'slam_env.viz.flags'}, viewer\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)
