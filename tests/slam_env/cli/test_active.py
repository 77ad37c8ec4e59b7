"""``slam-env active compare`` from the command line, and ``examples/active_ppo.py`` for a few
thousand steps (skipped without the rl extra)."""

from __future__ import annotations

import json
import runpy
import sys

import pytest

from slam_env.cli import main
from slam_env.cli.active import split_specs
from tests.slam_env.process_helpers import REPO


def test_active_compare_prints_and_writes_its_table(tmp_path, capsys):
    path = tmp_path / "active.json"
    code = main(
        [
            "active",
            "compare",
            "--scenario",
            "thesis_synthetic",
            "--controllers",
            "sweep,greedy(position, 5)",
            "--seeds",
            "2",
            "--first-seed",
            "4",
            "--max-steps",
            "30",
            "--workers",
            "1",
            "--json",
            str(path),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "greedy(position, 5)" in printed and "sweep" in printed
    document = json.loads(path.read_text())
    assert document["seeds"] == [4, 5] and document["baseline"] == "sweep"
    assert [row["controller"] for row in document["results"]] == ["sweep", "greedy(position, 5)"]
    for row in document["results"]:
        assert len(row["episodes"]) == 2 and row["episodes"][0]["steps"] == 30


def test_bad_active_arguments_are_one_line_errors(capsys):
    assert (
        main(
            [
                "active",
                "compare",
                "--scenario",
                "thesis_synthetic",
                "--controllers",
                "nope",
                "--seeds",
                "1",
            ]
        )
        == 2
    )
    assert "unknown name 'nope'" in capsys.readouterr().err
    assert (
        main(
            [
                "active",
                "compare",
                "--scenario",
                "thesis_synthetic",
                "--estimator",
                "kalman",
                "--seeds",
                "1",
            ]
        )
        == 2
    )
    assert "--estimator" in capsys.readouterr().err


def test_controller_specs_split_outside_parentheses():
    assert split_specs("sweep,greedy(entropy, 20),lookahead") == [
        "sweep",
        "greedy(entropy, 20)",
        "lookahead",
    ]
    assert split_specs("sweep; ppo:a,b.zip") == ["sweep", "ppo:a,b.zip"]


def test_the_ppo_example_trains_and_compares_for_a_few_thousand_steps(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    output = tmp_path / "ppo"
    monkeypatch.setattr(
        sys,
        "argv",
        [
            "active_ppo.py",
            "--timesteps",
            "2048",
            "--record-episodes",
            "1",
            "--dagger",
            "1",
            "--dagger-episodes",
            "1",
            "--episode-steps",
            "100",
            "--clone-epochs",
            "2",
            "--envs",
            "2",
            "--seeds",
            "1",
            "--eval-steps",
            "50",
            "--workers",
            "1",
            "--output",
            str(output),
        ],
    )
    runpy.run_path(str(REPO / "examples" / "active_ppo.py"), run_name="__main__")
    document = json.loads((output / "compare.json").read_text())
    assert document["seeds"] == [1000]
    assert [row["controller"] for row in document["results"]] == [
        "sweep",
        "lookahead",
        f"ppo:{output / 'cloned.zip'}",
        f"ppo:{output / 'ppo.zip'}",
    ]
