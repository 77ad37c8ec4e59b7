"""The matched noise profile against the scenario's generating models."""

import math

import pytest

import estimators
import scenarios
from scenarios.noise import MATCHED_MIN_RANGE_NOISE, matched_noise


@pytest.mark.parametrize("name", scenarios.names())
def test_matched_noise_is_the_scenarios_own_sensor_and_odometry_noise(name):
    scenario = scenarios.load(name)
    noise = matched_noise(scenario)
    assert noise["motion_noise"] == scenario.odometry.translation_std_fraction
    assert noise["turn_noise"] == scenario.odometry.rotation_std_fraction
    assert noise["drift_noise"] == scenario.odometry.rotation_std_per_meter
    assert noise["range_noise"] == scenario.sensor.range_std_fraction
    assert noise["bearing_noise"] == pytest.approx(math.radians(scenario.sensor.bearing_std_deg))
    assert noise["min_range_noise"] == MATCHED_MIN_RANGE_NOISE
    assert noise["noise_reading"] == "std" and noise["motion_model"] == "odometry"


@pytest.mark.parametrize("name", ["ekf", "fastslam1", "fastslam2"])
def test_every_mapping_estimator_takes_the_matched_noise(name):
    estimators.make(name, **matched_noise(scenarios.load("gutmann")))
