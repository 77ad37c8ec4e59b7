"""``slam-env scenarios``: list, show, simulate."""

from __future__ import annotations

import scenarios
from slam_env.cli import main


def test_lists_every_scenario_with_its_description(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(scenarios.names())
    for line, name in zip(lines, scenarios.names(), strict=True):
        assert line.split()[0] == name
        assert scenarios.load(name).description in line


def test_shows_a_scenario_with_every_key(capsys):
    assert main(["scenarios", "thesis_synthetic"]) == 0
    shown = scenarios.loads(capsys.readouterr().out)
    assert shown == scenarios.load("thesis_synthetic")


def test_stats_simulates_the_whole_episode(capsys):
    assert main(["scenarios", "thesis_synthetic", "--stats", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "thesis_synthetic (seed 1): 4000 motion steps" in out


def test_errors_are_one_line_messages(capsys):
    assert main(["scenarios", "atlantis"]) == 2
    assert "unknown scenario 'atlantis'" in capsys.readouterr().err
    assert main(["scenarios", "--stats"]) == 2
