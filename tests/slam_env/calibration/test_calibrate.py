"""The whole calibration: a simulated scenario comes out at its own noise values (the test of
the method), the table is a parameters file the experiments read, the report says it all,
data it cannot use is refused."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from scenarios.noise import matched_noise
from slam_env.calibration import calibrate, format_report, format_tables
from slam_env.dataset import record
from slam_env.errors import CalibrationError
from slam_env.experiments.parameters import read_parameters_file
from tests.slam_env.calibration.calibration_helpers import noisy_log

FITTED = ("motion_noise", "turn_noise", "drift_noise", "range_noise", "bearing_noise")


@pytest.fixture(scope="module")
def simulated():
    scenario = scenarios.load("gutmann").with_overrides({"max_episode_steps": 4000})
    return scenario, calibrate([record(scenario, 0)])


def test_a_simulated_scenario_comes_out_at_its_own_noise(simulated):
    scenario, result = simulated
    truth = matched_noise(scenario)
    noise = result.noise()
    for name in FITTED:
        assert noise[name] == pytest.approx(truth[name], rel=0.1), name
    # the simulator's errors are white: no shared range error, no lag, no scale error
    assert noise["range_bias_noise"] < 0.1 * truth["range_noise"]
    assert noise["min_range_noise"] < 0.02  # no floor in the simulator: none to speak of
    assert result.lag.seconds == 0.0
    for error in result.scale_errors:
        if error.kind != "stopped":
            assert error.forward == pytest.approx(1.0, abs=0.05)  # bumps aside
    assert result.importer is None and result.importer_model() is None and result.gaps is None


def test_the_table_is_a_parameters_file(simulated, tmp_path):
    _scenario, result = simulated
    path = tmp_path / "calibrated.toml"
    path.write_text(format_tables(result, "slam-env calibrate --dataset g.npz"))
    tables = read_parameters_file(path)
    assert tables == result.estimator_tables()
    assert set(tables) >= {"ekf", "fastslam1", "fastslam2", "dead_reckoning"}
    assert set(tables["dead_reckoning"]) == {
        "motion_model",
        "noise_reading",
        "motion_noise",
        "turn_noise",
        "drift_noise",
    }
    assert tables["ekf"]["range_bias_noise"] == pytest.approx(
        result.noise()["range_bias_noise"], abs=1e-4
    )
    assert "# command: slam-env calibrate --dataset g.npz" in path.read_text()


def test_the_report_names_every_fit(simulated):
    _scenario, result = simulated
    text = format_report(result)
    for phrase in (
        "odometry noise",
        f"{result.window} step",
        "(used)",
        "odometry scale",
        "odometry lag",
        "measurement noise, one detection",
        "time scale",
        "range error against bearing",
        "range bias per landmark",
        "estimator table",
    ):
        assert phrase in text, phrase
    for steps in (1, 10, 30):
        assert f"  {steps} step" in text or f" {steps} steps" in text


def test_data_it_cannot_use_is_refused():
    with pytest.raises(CalibrationError, match="at least one dataset"):
        calibrate([])
    sparse = noisy_log(200, 0.1, 0.1, 0.1)
    sparse_md = sparse.metadata
    sparse_md["ground_truth"]["pose"] = "sparse"
    from slam_env.dataset import Dataset

    with pytest.raises(CalibrationError, match="dense ground truth"):
        calibrate([Dataset(sparse.arrays(), sparse_md)])
    coarse = noisy_log(200, 0.1, 0.1, 0.1)
    coarse_md = coarse.metadata
    coarse_md["dt"] = 0.2
    with pytest.raises(CalibrationError, match="different step lengths"):
        calibrate([noisy_log(200, 0.1, 0.1, 0.1), Dataset(coarse.arrays(), coarse_md)])
    no_detection = noisy_log(2000, 0.1, 0.1, 0.1)
    with pytest.raises(CalibrationError, match="no detection"):
        calibrate([no_detection])
    assert np.isfinite(no_detection.landmark_positions).all()
