"""The entry points as documented: ``--version``, plain help texts (no reST markup, every
option explained, the defaults of ``--dt`` and ``--max-gap`` shown), ``bench`` without a name
running them all, and the README's one-liner after ``import slam_env``."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys

import pytest

import slam_env
from slam_env.cli import build_parser, main
from tests.slam_env.process_helpers import REPO


def _parsers(parser: argparse.ArgumentParser, name: str = "slam-env"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for verb, subparser in action.choices.items():
                yield from _parsers(subparser, f"{name} {verb}")


PARSERS = dict(_parsers(build_parser()))


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == f"slam-env {slam_env.__version__}\n"


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_help_is_plain_text_and_explains_every_option(name):
    parser = PARSERS[name]
    text = parser.format_help()
    assert not re.findall(r"``|:[a-z]+:`|\*\*", text), "reST markup in the help"
    assert "DESIGN.md" not in text and "../shared" not in text
    unexplained = [
        action.option_strings or action.dest
        for action in parser._actions
        if not action.help and not isinstance(action, argparse._SubParsersAction)
    ]
    assert unexplained == []


def test_the_defaults_of_dt_and_max_gap_are_shown():
    text = " ".join(PARSERS["slam-env import mrclam"].format_help().split())
    assert "step length [s] (default 0.1)" in text
    assert "interpolated across (default 0.5)" in text
    assert "--output FILE the dataset to write" in text


def test_bench_without_a_name_runs_them_all(monkeypatch, capsys):
    ran = []

    def fake_run(name, *, quick):
        ran.append(name)
        return iter(())

    monkeypatch.setattr("slam_env.bench.run", fake_run)
    assert main(["bench", "--quick"]) == 0
    assert ran == list(slam_env.bench.BENCHMARKS)
    with pytest.raises(SystemExit):
        main(["bench", "nonsense"])
    assert "invalid choice: 'nonsense' (choose from sim, " in capsys.readouterr().err


def test_the_readme_one_liner_works_after_import_slam_env():
    code = (
        "import sys\n"
        "import slam_env\n"
        "assert 'slam_env.experiments' not in sys.modules, 'import slam_env stays light'\n"
        "source = slam_env.experiments.ScenarioSource.load('thesis_synthetic', max_steps=50)\n"
        "metrics = slam_env.experiments.run('ekf', source, seed=0).metrics\n"
        "assert metrics['robot_error_mean'] < 0.1, metrics\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)
