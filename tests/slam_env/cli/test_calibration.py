"""``slam-env calibrate`` and the importer flags around it: the report, the parameters file
the importers and experiments read, the JSON record, the residual figure."""

from __future__ import annotations

import json

import pytest

import scenarios
from slam_env.cli import main
from slam_env.dataset import load, record
from slam_env.dataset.importers.mrclam_models import (
    CALIBRATED_RANGE_BIAS,
    RAW_COMMANDS,
    CommandModel,
)
from slam_env.experiments.parameters import read_parameters_file
from tests.slam_env.dataset.dataset_helpers import MRCLAM_FIXTURE


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    scenario = scenarios.load("gutmann").with_overrides({"max_episode_steps": 1500})
    return record(scenario, 1).save(tmp_path_factory.mktemp("calibrate") / "g.npz")


def test_calibrate_writes_the_table_the_record_and_the_figure(simulated, tmp_path, capsys):
    table, record_file, figure = tmp_path / "g.toml", tmp_path / "g.json", tmp_path / "g.png"
    arguments = ["calibrate", "--dataset", str(simulated), "--output", str(table)]
    arguments += ["--json", str(record_file), "--plot", str(figure)]
    assert main(arguments) == 0
    printed = capsys.readouterr().out
    assert "odometry noise" in printed and f"wrote {table}" in printed
    tables = read_parameters_file(table)
    written = json.loads(record_file.read_text())
    assert tables == written["estimators"]
    assert written["noise"]["motion_noise"] == pytest.approx(
        tables["ekf"]["motion_noise"], rel=1e-3
    )
    assert written["calibration"]["names"] == ["gutmann seed 1"]
    assert written["importer_model"] is None  # a simulated dataset has no importer model
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    imported = tmp_path / "robot1.npz"
    import_arguments = ["import", "mrclam", str(MRCLAM_FIXTURE), "--robot", "1"]
    assert main([*import_arguments, "--output", str(imported), "--params-file", str(table)]) == 0
    assert load(imported).estimator_defaults == tables


def test_import_raw_and_with_a_calibrated_model(tmp_path, capsys):
    raw = tmp_path / "raw.npz"
    base = ["import", "mrclam", str(MRCLAM_FIXTURE), "--robot", "1", "--quiet"]
    assert main([*base, "--raw", "--output", str(raw)]) == 0
    assert load(raw).source["commands"] == RAW_COMMANDS.describe()
    model = CommandModel(delay=0.1, gap_scale=0.5)
    calibration = tmp_path / "calibration.json"
    calibration.write_text(
        json.dumps(
            {
                "importer_model": {
                    "commands": model.describe(),
                    "range_bias": CALIBRATED_RANGE_BIAS.describe(),
                }
            }
        )
    )
    modelled = tmp_path / "modelled.npz"
    assert main([*base, "--model", str(calibration), "--output", str(modelled)]) == 0
    assert load(modelled).source["commands"] == model.describe()
    capsys.readouterr()
    both = [*base, "--raw", "--model", str(calibration), "--output", str(tmp_path / "x.npz")]
    assert main(both) == 2
    assert "--raw and --model" in capsys.readouterr().err


def test_calibrate_refuses_data_without_truth(tmp_path, capsys):
    logged = tmp_path / "logged.npz"
    from tests.slam_env.dataset.dataset_helpers import small_episode

    small_episode(ground_truth={"pose": "sparse", "landmarks": True}).save(logged)
    assert main(["calibrate", "--dataset", str(logged)]) == 2
    assert "dense ground truth" in capsys.readouterr().err
