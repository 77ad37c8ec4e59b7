"""The simulator's tables fitted back from simulations of ``mrclam`` with known settings: the
camera's field of view, range limits and frame rate, the detection probability against range,
the clutter and outlier rates, the range bias, the Gauss-Markov odometry error, the heading bias
per metre and the gaps come out near the scenario's; the tables load as a scenario; and on the
shared MRCLAM 6 recording (where present) the shipped ``mrclam.toml`` is exactly what the
documented procedure writes."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

import scenarios
from slam_env.calibration import calibrate
from slam_env.calibration.simulator import fit_simulator, format_fit, scenario_tables
from slam_env.dataset import import_mrclam, record
from tests.slam_env.dataset.dataset_helpers import SHARED_MRCLAM

SETTINGS = {
    "max_episode_steps": 4000,
    "sensor.clutter.rate": 0.05,
    "sensor.outliers.rate": 0.02,
    "sensor.outliers.range_std_fraction": 0.2,
    "sensor.outliers.bearing_std_deg": 10.0,
    "odometry.gaps.rate": 0.2,
    # A simulation keeps no held motion (the importer's GAP_EXTRA), so its gap windows stay in
    # the correlated error's fit: held gaps (the last reading, the loop's steady motion) add
    # little error there; command gaps, the shipped mode, would add their spread.
    "odometry.gaps.mode": "held",
}


@pytest.fixture(scope="module")
def fitted():
    # without the heading bias, whose draw would move every later one (the correlated error's
    # fit on two runs varies by a factor 2 over seeds; the bias is fitted on runs of its own)
    scenario = (
        scenarios.load("mrclam")
        .with_overrides(SETTINGS)
        .without_error_models("odometry.heading_bias")
    )
    datasets = [record(scenario, seed) for seed in range(2)]
    result = calibrate(datasets)
    return scenario, result, fit_simulator(datasets, result)


def test_the_shared_bearing_error_is_found_where_it_is_and_not_where_it_is_not(fitted):
    _, _, fit = fitted
    assert fit.shared_bearing_std < 0.2 * scenarios.load("mrclam").sensor.bearing_std
    table = {"correlation_time": 2.0, "std_deg": 1.0}
    scenario = scenarios.load("mrclam").with_overrides(
        {"max_episode_steps": 4000, "sensor.correlated_bearing": table}
    )
    datasets = [record(scenario, seed) for seed in range(2)]
    found = fit_simulator(datasets, calibrate(datasets))
    assert math.degrees(found.shared_bearing_std) == pytest.approx(table["std_deg"], rel=0.25)
    assert found.shared_bearing_time == pytest.approx(table["correlation_time"], rel=0.5)


def test_camera_limits_and_frame_rate(fitted):
    scenario, _, fit = fitted
    sensor = scenario.sensor
    assert math.degrees(fit.fov) == pytest.approx(sensor.fov_deg, rel=0.03)
    assert fit.min_range == pytest.approx(sensor.min_range, rel=0.08)
    assert fit.max_range == pytest.approx(sensor.max_range, rel=0.04)
    assert fit.frame_interval == pytest.approx(1.0 / sensor.frame_rate, abs=1e-9)


def test_detection_probability_against_range(fitted):
    scenario, _, fit = fitted
    probability, midpoint, width = fit.falloff
    centres, measured, views = fit.bins.T
    truth = np.array([scenario.sensor.detection_falloff.factor(r) for r in centres])
    truth *= scenario.sensor.detection_probability
    fitted_curve = probability / (1.0 + np.exp((centres - midpoint) / width))
    used = views >= 200
    assert np.abs(measured[used] - truth[used]).max() < 0.04
    assert np.abs(fitted_curve[used] - truth[used]).max() < 0.03


def test_clutter_outliers_and_range_bias(fitted):
    scenario, _, fit = fitted
    assert fit.clutter_rate == pytest.approx(SETTINGS["sensor.clutter.rate"], rel=0.25)
    assert fit.outlier_rate == pytest.approx(SETTINGS["sensor.outliers.rate"], rel=0.4)
    # Two episodes draw 2 x 15 biases: their spread is known to about 15%.
    assert fit.range_bias_std == pytest.approx(scenario.sensor.range_bias.std, rel=0.35)


def test_correlated_odometry_error_and_gaps(fitted):
    scenario, _, fit = fitted
    correlated = scenario.odometry.correlated
    forward, _, turn = fit.correlated_std
    assert forward == pytest.approx(correlated.std[0], rel=0.3)
    assert turn == pytest.approx(correlated.std[2], rel=0.3)
    assert 1.0 <= fit.correlation_time <= 30.0  # at most the longest window, 30 s
    assert fit.gap_rate == pytest.approx(SETTINGS["odometry.gaps.rate"], rel=0.3)
    assert fit.gap_length == pytest.approx(scenario.odometry.gaps.mean_length, rel=0.3)


def test_heading_bias_per_metre():
    mean, std = 0.1, 0.03
    scenario = scenarios.load("mrclam").with_overrides(
        {
            **SETTINGS,
            "odometry.heading_bias.per_meter_mean": mean,
            "odometry.heading_bias.per_meter_std": std,
        }
    )
    datasets = [record(scenario, seed) for seed in range(3)]
    fit = fit_simulator(datasets, calibrate(datasets))
    values, errors = fit.heading_bias.T
    for dataset, value, error in zip(datasets, values, errors, strict=True):
        poses = np.asarray(dataset.infos["pose"])
        driven = np.hypot(*np.diff(poses[:, :2], axis=0).T).sum()
        drawn = np.asarray(dataset.infos["odometry_heading_bias"]).sum() / driven
        # each run's own constant within 4 of its standard errors (0.005-0.03 rad/m)
        assert abs(value - drawn) < 4 * error, (value, drawn, error)
        assert 0.005 < error < 0.03
    assert fit.heading_bias_mean == pytest.approx(values.mean())
    spread = math.sqrt(max(np.var(values, ddof=1) - np.mean(errors**2), 0.0))
    assert fit.heading_bias_std == pytest.approx(spread)
    assert "heading bias per metre" in format_fit(fit)


def test_tables_are_a_valid_scenario_and_the_report_prints(fitted):
    scenario, result, fit = fitted
    tables = scenario_tables(fit, result)
    overrides = {
        f"{table}.{key}": value
        for table, values in tables.items()
        for key, value in values.items()
        if key != "frame_rate"  # a whole number of substeps: the scenario rounds it
    }
    rebuilt = scenario.with_overrides(overrides)
    assert rebuilt.sensor.fov_deg == tables["sensor"]["fov_deg"]
    assert "field of view" in format_fit(fit)


@pytest.mark.skipif(not SHARED_MRCLAM.is_dir(), reason=f"{SHARED_MRCLAM} is not present")
def test_the_shipped_mrclam_scenario_is_the_documented_procedure():
    datasets = [import_mrclam(SHARED_MRCLAM, robot) for robot in (1, 2, 3)]
    result = calibrate(datasets)
    tables = scenario_tables(fit_simulator(datasets, result), result)
    path = scenarios.loader._DIRECTORY / "mrclam.toml"
    shipped = tomllib.loads(path.read_text(encoding="utf-8"))
    for name, values in tables.items():
        section, *rest = name.split(".")
        table = shipped[section][rest[0]] if rest else shipped[section]
        for key, value in values.items():
            if key == "frame_rate":  # rounded to a whole number of physics substeps
                assert abs(1 / value - 1 / table[key]) < 0.5 * scenarios.load("mrclam").substep
                continue
            assert table[key] == value, f"{name}.{key}"
    for name, table in result.estimator_tables().items():
        assert shipped["estimators"][name] == table, name
