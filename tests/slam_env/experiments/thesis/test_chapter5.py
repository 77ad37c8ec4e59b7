"""The thesis' facts agree with each other: every table covers the methods it compares, the
selected values are the tuned ones, and each figure has one home."""

import pytest

from slam_env.experiments.thesis.chapter5 import (
    DATASETS,
    EXPERIMENTS,
    PARTICLE_FILTERS,
    SLAM_ESTIMATORS,
    TITLES,
)


@pytest.mark.parametrize("dataset", DATASETS, ids=lambda d: d.key)
def test_each_dataset_has_results_and_selected_values_for_every_slam_method(dataset):
    assert set(dataset.table) == set(SLAM_ESTIMATORS) == set(dataset.final)
    for name in SLAM_ESTIMATORS:
        robot_mean, _robot_std, landmark_mean, _landmark_std = dataset.table[name]
        assert robot_mean > 0 and landmark_mean > 0
        assert dataset.final[name]["motion_noise"] == dataset.motion_noise_tuned
    for name in PARTICLE_FILTERS:
        assert {"n_particles", "resample_threshold"} <= set(dataset.final[name])
    assert dataset.table["ekf"][1] is None and dataset.table["ekf"][3] is None  # n.a.


def test_each_figure_of_the_chapter_has_one_home():
    numbers = [e.figure for e in EXPERIMENTS] + [n for d in DATASETS for n in d.figures]
    assert sorted(numbers) == [f"5.{n}" for n in range(1, 10)]
    assert len({e.slug for e in EXPERIMENTS}) == len(EXPERIMENTS)


@pytest.mark.parametrize("dataset", DATASETS, ids=lambda d: d.key)
def test_an_experiments_values_are_the_datasets_where_the_thesis_varied_them(dataset):
    values = {e.parameter: e.thesis_values(dataset) for e in EXPERIMENTS}
    assert values["motion_noise"] == dataset.motion_noise_values
    assert values["n_particles"] == dataset.particle_values
    assert values["range_noise"] == (0.10, 0.15, 0.20, 0.25, 0.30)
    assert values["resample_threshold"][0] == 0.0 and values["resample_threshold"][-1] == 1.0
    assert all(set(e.estimators) <= set(TITLES) for e in EXPERIMENTS)
