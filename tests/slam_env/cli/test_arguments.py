"""The arguments the verbs share: KEY=VALUE settings and their values, one parser for
scenario overrides and estimator parameters."""

from __future__ import annotations

import argparse

import pytest

import scenarios
from slam_env.cli import main
from slam_env.cli.arguments import parse_value, setting
from slam_env.dataset import load


def test_values_are_numbers_booleans_toml_values_or_the_text():
    assert parse_value("3") == 3 and isinstance(parse_value("3"), int)
    assert parse_value(".5") == 0.5 and parse_value("1.") == 1.0 and parse_value("1e3") == 1000.0
    assert parse_value("TRUE") is True and parse_value("false") is False
    assert parse_value("[0.0, 0.75]") == [0.0, 0.75]
    assert parse_value('"true"') == "true" and parse_value("0x10") == 16
    assert parse_value(" gated ") == "gated"


def test_a_setting_is_a_key_and_a_value():
    assert setting("sensor.fov_deg=50") == ("sensor.fov_deg", 50)
    assert setting(" association = unknown") == ("association", "unknown")
    for malformed in ("range_noise", "=3"):
        with pytest.raises(argparse.ArgumentTypeError, match="expected KEY=VALUE"):
            setting(malformed)


def test_a_malformed_param_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["run", "--estimator", "ekf", "--scenario", "gutmann", "--param", "range_noise"])
    assert exit_info.value.code == 2
    assert "--param: expected KEY=VALUE, got 'range_noise'" in capsys.readouterr().err


def test_an_array_override_reaches_the_scenario(tmp_path, capsys):
    output = tmp_path / "short.npz"
    arguments = ["generate", "--scenario", "thesis_synthetic", "--seed", "0"]
    arguments += ["--output", str(output), "--quiet", "--set", "max_episode_steps=2"]
    arguments += ["--set", "robot.start_position=[0.0, 0.75]"]
    assert main(arguments) == 0
    assert load(output).scenario.robot.start_position == (0.0, 0.75)
    assert scenarios.load("thesis_synthetic").robot.start_position != (0.0, 0.75)


@pytest.mark.parametrize(
    "argv",
    [
        ["scenarios", "gutmann", "--stats", "--seed", "-1"],
        ["run", "--estimator", "ekf", "--scenario", "gutmann", "--seed", "x"],
        ["generate", "--scenario", "gutmann", "--seed", "-3", "--output", "never.npz"],
    ],
)
def test_a_seed_is_a_non_negative_integer(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert "--seed: expected an integer >= 0" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
