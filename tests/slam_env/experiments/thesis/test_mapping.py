"""The thesis' parameters mapped to ours, and the configurations of a reproduction."""

import math

import pytest

import estimators
from slam_env.experiments.thesis.chapter5 import EXPERIMENTS, GUTMANN, SYNTHETIC
from slam_env.experiments.thesis.mapping import (
    QUICK_PARTICLE_VALUES,
    THESIS_HEADING_NOISE,
    experiment_specs,
    mean_odometry_step,
    thesis_base,
    thesis_motion_noise,
    thesis_setup,
    to_ours,
    tuned,
)
from tests.slam_env.experiments.experiment_fakes import CircleDataset

DEFAULTS = {
    "ekf": {"motion_noise": 0.08},
    "fastslam1": {"motion_noise": 0.04, "noise_reading": "variance"},
}


def test_a_tuned_value_comes_from_the_scenario_else_from_the_estimator():
    assert tuned(DEFAULTS, "ekf", "motion_noise") == 0.08
    assert tuned(DEFAULTS, "ekf", "range_noise") == estimators.parameters("ekf")["range_noise"]


def test_the_thesis_tuned_motion_noise_is_the_scenarios_and_others_scale_as_variances():
    assert thesis_motion_noise(SYNTHETIC.motion_noise_tuned, SYNTHETIC, DEFAULTS, "ekf") == 0.08
    four_times = 4 * GUTMANN.motion_noise_tuned
    assert thesis_motion_noise(four_times, GUTMANN, DEFAULTS, "ekf") == pytest.approx(0.16)
    # an estimator that reads its noise as variances scales linearly
    assert thesis_motion_noise(four_times, GUTMANN, DEFAULTS, "fastslam1") == pytest.approx(0.16)


def test_other_parameters_are_taken_literally():
    assert to_ours("n_particles", 10.0, SYNTHETIC, DEFAULTS, "fastslam1") == 10
    assert isinstance(to_ours("n_particles", 10.0, SYNTHETIC, DEFAULTS, "fastslam1"), int)
    assert to_ours("range_noise", 0.25, SYNTHETIC, DEFAULTS, "ekf") == 0.25


def test_the_fixed_set_gives_the_particle_filters_m_and_n_min():
    ekf = thesis_base(SYNTHETIC, DEFAULTS, "ekf")
    assert ekf == {
        "range_noise": 0.15,
        "bearing_noise": 0.18,
        "motion_noise": pytest.approx(0.08 * math.sqrt(4.8 / 7.5)),
    }
    fastslam = thesis_base(SYNTHETIC, DEFAULTS, "fastslam1")
    assert fastslam["n_particles"] == 100 and fastslam["resample_threshold"] == 0.75


def test_the_thesis_setup_reads_its_motion_noise_as_mm_squared_without_controls():
    params = thesis_setup(GUTMANN, "fastslam2", step_length=0.02)
    assert params["motion_model"] == "move_forward" and params["step_length"] == 0.02
    assert params["motion_noise"] == pytest.approx(math.sqrt(2.0) / 1000)
    assert params["heading_noise"] == THESIS_HEADING_NOISE and params["noise_reading"] == "std"
    assert (params["n_particles"], params["resample_threshold"]) == (10, 0.25)
    estimators.make("fastslam2", **params)  # a setup the estimator takes
    assert "n_particles" not in thesis_setup(GUTMANN, "ekf", step_length=0.02)


def test_the_mean_odometry_step_is_the_distance_the_odometry_reports_per_step():
    assert mean_odometry_step(CircleDataset(seed=0, steps=200)) == pytest.approx(0.02, abs=5e-4)


@pytest.mark.parametrize("quick", [True, False], ids=["quick", "full"])
def test_every_configuration_has_its_own_label_and_each_point_names_one(quick):
    specs, layout = experiment_specs(SYNTHETIC, {}, quick, step_length=0.02)
    labels = [spec.title for spec in specs]
    assert len(set(labels)) == len(labels)
    assert labels[:11] == [
        *("ekf", "fastslam1", "fastslam2", "dead_reckoning"),
        *("ekf[thesis]", "fastslam1[thesis]", "fastslam2[thesis]"),
        *("ekf[matched]", "fastslam1[matched]", "fastslam2[matched]", "dead_reckoning[matched]"),
    ]
    noise = [spec.noise for spec in specs]
    assert noise[7:11] == ["matched"] * 4
    assert set(noise[:7] + noise[11:]) == {"thesis"}  # the thesis' setups keep their tables
    assert set(layout) == {experiment.slug for experiment in EXPERIMENTS}
    points = [point for experiment_points in layout.values() for point in experiment_points]
    assert sorted(point.label for point in points) == sorted(labels[11:])
    particles = {point.thesis_value for point in layout["n_particles"]}
    assert particles == (set(QUICK_PARTICLE_VALUES) if quick else set(SYNTHETIC.particle_values))
    spec = specs[labels.index("fastslam2[bearing_noise=0.1]")]
    assert spec.params["bearing_noise"] == 0.1 and spec.params["n_particles"] == 100
