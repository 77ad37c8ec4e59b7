"""The matched noise profile against the scenario's generating models."""

import math

import numpy as np
import pytest
from scipy import stats

import estimators
import scenarios
from scenarios.noise import MATCHED_MIN_RANGE_NOISE, matched_noise
from tests.slam_env.sim_episodes import scenario_episode


@pytest.mark.parametrize("name", scenarios.names())
def test_matched_noise_is_the_scenarios_own_sensor_and_odometry_noise(name):
    # The white models' own noise; with error models it adds their equivalents (tested below).
    scenario = scenarios.load(name).without_error_models()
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


def _quadrature(*stds: float) -> float:
    return math.sqrt(sum(std * std for std in stds))


def test_matched_noise_adds_the_white_equivalent_of_the_odometry_models():
    base = scenarios.load("thesis_synthetic")
    tau, std = 3.0, (0.01, 0.004, 0.03)
    scenario = base.with_overrides(
        {
            "odometry.scale": {"driving": [1.05, 1.0, 0.9], "turning": [0.98, 1.0, 1.3]},
            "odometry.correlated": {"correlation_time": tau, "std": list(std)},
        }
    )
    noise = matched_noise(scenario)
    loop = base.pilot.loop
    # The loop's length by its pieces: four straights and four quarter circles.
    straights = 4 * (loop.half_length - loop.corner_radius) + 4 * (
        loop.half_width - loop.corner_radius
    )
    step = (straights + 2 * math.pi * loop.corner_radius) / loop.steps_per_round
    dt = base.dt
    assert noise["motion_noise"] == pytest.approx(_quadrature(0.1, 0.05, 0.01 * dt / step))
    assert noise["turn_noise"] == pytest.approx(_quadrature(0.1, 0.3))
    assert noise["drift_noise"] == pytest.approx(_quadrature(0.1, 0.03 * dt / step))
    assert noise["range_noise"] == base.sensor.range_std_fraction


def test_matched_noise_of_a_heading_bias_is_its_rms_per_metre_on_the_drift():
    base = scenarios.load("thesis_synthetic")
    bias = {"per_meter_mean": -0.03, "per_meter_std": 0.04}
    noise = matched_noise(base.with_overrides({"odometry.heading_bias": bias}))
    assert noise["drift_noise"] == pytest.approx(_quadrature(0.1, 0.05))
    assert noise["motion_noise"] == matched_noise(base)["motion_noise"]


def test_matched_noise_of_lost_gaps_is_their_share_of_the_steps():
    gaps = {"rate": 1.0, "mode": "lost", "mean_length": 3.0}
    scenario = scenarios.load("thesis_synthetic").with_overrides(
        {"odometry.gaps": gaps, "sensor.detection_probability": 0.0}
    )
    share = np.mean(scenario_episode(scenario, 0)["info/odometry_gap"])
    noise = matched_noise(scenario)
    implied = noise["motion_noise"] ** 2 - 0.1**2
    assert implied == pytest.approx(share, abs=0.02)
    held = scenario.with_overrides({"odometry.gaps.mode": "held"})
    assert matched_noise(held)["motion_noise"] == 0.1
    # command gaps: their share times the bias of the recorded against the covered fraction
    command = scenario.with_overrides(
        {
            "odometry.gaps.mode": "command",
            "odometry.gaps.recorded_scale": 0.9,
            "odometry.gaps.covered_scale": 0.6,
        }
    )
    noise = matched_noise(command)
    assert noise["motion_noise"] ** 2 - 0.1**2 == pytest.approx(share * 0.3**2, abs=0.002)


@pytest.mark.parametrize(
    ("distribution", "dof"), [("gaussian", 3.0), ("student_t", 5.0), ("student_t", 1.5)]
)
def test_matched_noise_of_outliers_is_the_mixture_spread(distribution, dof):
    rate, scale, degrees = 0.1, 0.6, 20.0
    scenario = scenarios.load("gutmann").with_overrides(
        {
            "sensor.outliers": {
                "rate": rate,
                "distribution": distribution,
                "dof": dof,
                "range_std_fraction": scale,
                "bearing_std_deg": degrees,
            },
            "sensor.range_bias": {"mean": 0.02, "std": 0.03, "ids": [0], "values": [0.1]},
        }
    )
    noise = matched_noise(scenario)
    if distribution == "gaussian":
        spread = 1.0
    elif dof > 2:
        spread = stats.t(dof).std()
    else:  # no variance: the normal with the same quartiles
        spread = stats.t(dof).ppf(0.75) / stats.norm.ppf(0.75)
    expected_range = _quadrature(math.sqrt(1 - rate) * 0.15, math.sqrt(rate) * scale * spread)
    assert noise["range_noise"] == pytest.approx(expected_range)
    expected_bearing = _quadrature(
        math.sqrt(1 - rate) * math.radians(2.0), math.sqrt(rate) * math.radians(degrees) * spread
    )
    assert noise["bearing_noise"] == pytest.approx(expected_bearing)
    # The biases' mean square over the six poles: one given, five drawn.
    mean_square = (0.1**2 + 5 * (0.02**2 + 0.03**2)) / 6
    assert noise["min_range_noise"] == pytest.approx(_quadrature(1e-3, math.sqrt(mean_square)))
    estimators.make("ekf", **noise)
