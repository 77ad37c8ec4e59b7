"""``slam-env transfer`` and ``slam-env generate --commands`` end to end on a short simulated
log: the table, the JSON record, the ablation, and the replayed dataset."""

from __future__ import annotations

import json

import numpy as np
import pytest

import scenarios
from slam_env.cli import main
from slam_env.dataset import load, record

STEPS = 80


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    scenario = scenarios.load("mrclam").with_overrides({"max_episode_steps": STEPS})
    return record(scenario, 2).save(tmp_path_factory.mktemp("cli_transfer") / "log.npz")


def test_transfer_prints_the_table_and_writes_json(log, tmp_path, capsys):
    out = tmp_path / "t.json"
    arguments = ["transfer", "--dataset", str(log), "--seeds", "2", "--workers", "1"]
    arguments += ["--estimators", "ekf,dead_reckoning", "--json", str(out), "--ablation"]
    assert main([*arguments, "--without", "sensor.clutter"]) == 0
    printed = capsys.readouterr().out
    assert "transfer: mrclam" in printed and "error models switched off" in printed
    written = json.loads(out.read_text())
    assert len(written["transfer"]["rows"]) == 2
    assert "sensor.clutter" not in written["ablation"]  # already off
    assert "odometry.gaps" in written["ablation"]


def test_generate_replays_the_commands_of_a_log(log, tmp_path, capsys):
    first, second = tmp_path / "a.npz", tmp_path / "b.npz"
    base = ["generate", "--scenario", "mrclam", "--commands", str(log), "--seed", "4"]
    assert main([*base, "--output", str(first), "--quiet"]) == 0
    assert main([*base, "--output", str(second), "--quiet", "--set", "max_episode_steps=30"]) == 0
    replayed, prefix = load(first), load(second)
    assert first.read_bytes() == load(first).save(tmp_path / "c.npz").read_bytes()
    assert len(replayed) == STEPS + 1 and len(prefix) == 31
    assert replayed.source["pilot"] == "commands"
    np.testing.assert_array_equal(replayed.landmark_ids, load(log).landmark_ids)
    assert main([*base, "--output", str(tmp_path / "d.npz"), "--quiet"]) == 0
    assert (tmp_path / "d.npz").read_bytes() == first.read_bytes()
