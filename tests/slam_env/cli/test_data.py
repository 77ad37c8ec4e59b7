"""``slam-env generate`` and ``slam-env import``: files written, summaries printed, bad input
reported as one line with exit status 2."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from slam_env.cli import main
from slam_env.dataset import import_mrclam, load, record
from tests.slam_env.dataset.dataset_helpers import FIXTURES, MRCLAM_FIXTURE, assert_same_arrays


def test_generate_with_overrides(tmp_path, capsys):
    output = tmp_path / "synthetic.npz"
    status = main(
        [
            "generate",
            "--scenario",
            "thesis_synthetic",
            "--seed",
            "4",
            "--output",
            str(output),
            "--set",
            "max_episode_steps=40",
            "--set",
            "sensor.misidentification_rate=0.25",
        ]
    )
    assert status == 0
    printed = capsys.readouterr()
    assert "41 steps" in printed.out and str(output) in printed.out
    assert printed.err == ""  # no progress bar when stderr is not a terminal
    ds = load(output)
    assert ds.seed == 4 and ds.scenario.sensor.misidentification_rate == 0.25
    expected = scenarios.load("thesis_synthetic").with_overrides(
        {"max_episode_steps": 40, "sensor.misidentification_rate": 0.25}
    )
    assert_same_arrays(ds, record(expected, 4))


def test_generate_quiet_and_bad_override(tmp_path, capsys):
    output = tmp_path / "q.npz"
    args = ["generate", "--scenario", "thesis_synthetic", "--seed", "0", "--output", str(output)]
    assert main([*args, "--set", "max_episode_steps=2", "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert main([*args, "--set", "sensor.no_such_key=1"]) == 2
    assert "sensor.no_such_key" in capsys.readouterr().err


def test_import_mrclam(tmp_path, capsys):
    output = tmp_path / "robot1.npz"
    assert (
        main(["import", "mrclam", str(MRCLAM_FIXTURE), "--robot", "1", "--output", str(output)])
        == 0
    )
    printed = capsys.readouterr().out
    assert "11 steps, 7 landmark observations imported of 12 measurements" in printed
    assert "excluded robot barcodes 2 (5: 1, 14: 1)" in printed
    assert "unknown barcodes 1 (99: 1)" in printed
    assert_same_arrays(load(output), import_mrclam(MRCLAM_FIXTURE, 1))


def test_import_mrclam_malformed(tmp_path, capsys):
    directory = tmp_path / "broken"
    directory.mkdir()
    for path in MRCLAM_FIXTURE.iterdir():
        (directory / path.name).write_bytes(path.read_bytes())
    (directory / "Robot1_Odometry.dat").write_text("# header\n1000.0 0.1\n")
    output = tmp_path / "out.npz"
    args = ["import", "mrclam", str(directory), "--robot", "1", "--output", str(output)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "Robot1_Odometry.dat, line 2: expected 3 numbers" in err
    assert not output.exists()


def test_import_gutmann(tmp_path, capsys):
    output = tmp_path / "gutmann.npz"
    log = FIXTURES / "gutmann_small.log"
    args = ["import", "gutmann", str(log), "--output", str(output), "--mark-sequence", "4,3"]
    assert main(args) == 0
    assert "5 steps, 6 detections (1 of unknown colour pairs (0:0: 1))" in capsys.readouterr().out
    np.testing.assert_array_equal(load(output).infos["marker"], [-1, 4, -1, 3, 4])


def test_bad_dataset_is_one_line_error(tmp_path, capsys):
    path = tmp_path / "not.npz"
    path.write_text("hello")
    assert main(["run", "--dataset", str(path), "--estimator", "ekf"]) == 2
    err = capsys.readouterr().err
    assert "not an .npz (zip) archive" in err and "Traceback" not in err
    assert "convert" in err and "slam-env import gutmann LOG --output FILE.npz" in err


@pytest.mark.parametrize("sequence", ["a,b", "1,,2"])
def test_bad_mark_sequence(sequence, capsys):
    with pytest.raises(SystemExit):
        main(["import", "gutmann", "x.log", "--output", "y.npz", "--mark-sequence", sequence])
    assert "expected comma-separated integers" in capsys.readouterr().err
