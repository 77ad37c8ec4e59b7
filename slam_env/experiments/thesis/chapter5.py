"""The facts of the thesis' chapter 5 (de Bos 2011): its datasets with their parameter values
and results tables (5.2), its fixed parameter set (5.1) and its five parameter experiments
(figures 5.1-5.5), with the scenario that stands for each dataset here.

Numbers are as the thesis prints them: errors in mm (the only reading consistent with a
3 m x 2 m field), motion noise in the thesis' own units, range noise as a fraction of the range,
bearing noise in rad, N_min as a fraction of M.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

SLAM_ESTIMATORS = ("ekf", "fastslam1", "fastslam2")
PARTICLE_FILTERS = ("fastslam1", "fastslam2")
BASELINE = "dead_reckoning"
TITLES = {
    "ekf": "EKF-SLAM",
    "fastslam1": "FastSLAM 1.0",
    "fastslam2": "FastSLAM 2.0",
    "dead_reckoning": "dead reckoning",
}
"""The methods' names as the report prints them."""


@dataclasses.dataclass(frozen=True)
class ThesisDataset:
    """One of the thesis' datasets, its values and results, and our scenario for it.

    ``table``: per estimator, (robot mean, robot std, landmark mean, landmark std) of the
    thesis' tables 5.2 in mm (std None where the thesis has n.a.). ``final``: per estimator,
    the thesis' selected parameters (5.2) as they stand there: motion noise sigma^2, range noise
    (fraction of r), bearing noise, M, N_min. ``figures``: the numbers of its error-over-time
    figures (robot, landmarks).
    """

    key: str
    title: str
    scenario: str
    motion_noise_base: float
    motion_noise_tuned: float
    motion_noise_values: tuple[float, ...]
    particle_values: tuple[int, ...]
    table: Mapping[str, tuple[float, float | None, float, float | None]]
    figures: tuple[str, str]
    final: Mapping[str, Mapping[str, float]]


SYNTHETIC = ThesisDataset(
    key="synthetic",
    title="synthetic",
    scenario="thesis_synthetic",
    motion_noise_base=4.8,
    motion_noise_tuned=7.5,
    motion_noise_values=(1.0, 3.0, 5.0, 7.0, 9.0),
    particle_values=(1, 10, 100, 500),
    table={
        "ekf": (246, None, 204, None),
        "fastslam1": (712, 130, 633, 331),
        "fastslam2": (425, 40, 474, 115),
    },
    figures=("5.8", "5.9"),
    final={
        "ekf": {"motion_noise": 7.5, "range_noise": 0.15, "bearing_noise": 0.20},
        "fastslam1": {
            "motion_noise": 7.5,
            "range_noise": 0.10,
            "bearing_noise": 0.20,
            "n_particles": 100,
            "resample_threshold": 0.50,
        },
        "fastslam2": {
            "motion_noise": 7.5,
            "range_noise": 0.10,
            "bearing_noise": 0.15,
            "n_particles": 100,
            "resample_threshold": 0.25,
        },
    },
)
GUTMANN = ThesisDataset(
    key="gutmann",
    title="Gutmann",
    scenario="gutmann",
    motion_noise_base=1.5,
    motion_noise_tuned=2.0,
    motion_noise_values=(0.5, 1.0, 1.5, 2.0, 2.5),
    particle_values=(1, 10, 100, 200, 500),
    table={
        "ekf": (116, None, 132, None),
        "fastslam1": (810, 94, 476, 60),
        "fastslam2": (268, 6, 199, 16),
    },
    figures=("5.6", "5.7"),
    final={
        "ekf": {"motion_noise": 2.0, "range_noise": 0.20, "bearing_noise": 0.20},
        "fastslam1": {
            "motion_noise": 2.0,
            "range_noise": 0.30,
            "bearing_noise": 0.20,
            "n_particles": 100,
            "resample_threshold": 0.50,
        },
        "fastslam2": {
            "motion_noise": 2.0,
            "range_noise": 0.10,
            "bearing_noise": 0.15,
            "n_particles": 10,
            "resample_threshold": 0.25,
        },
    },
)
DATASETS = (SYNTHETIC, GUTMANN)

THESIS_BASE = {"range_noise": 0.15, "bearing_noise": 0.18}
"""The thesis' fixed set (5.1) for every method, besides its motion noise (per dataset)."""
THESIS_PARTICLE_BASE = {"n_particles": 100, "resample_threshold": 0.75}
"""The thesis' fixed set (5.1) for the particle filters on top of :data:`THESIS_BASE`."""


@dataclasses.dataclass(frozen=True)
class ParameterExperiment:
    """One of the thesis' parameter experiments (5.1.1-5.1.4).

    ``values``: the thesis' values of ``parameter``, or None where they depend on the dataset
    (motion noise and M; see :meth:`thesis_values`).
    """

    figure: str
    slug: str
    title: str
    parameter: str
    thesis_label: str
    estimators: tuple[str, ...]
    values: tuple[float, ...] | None
    thesis_finding: str
    log_x: bool = False

    def thesis_values(self, dataset: ThesisDataset) -> tuple[float, ...]:
        """The thesis' values of the parameter on ``dataset``."""
        if self.parameter == "motion_noise":
            return dataset.motion_noise_values
        if self.parameter == "n_particles":
            return dataset.particle_values
        return self.values or ()


EXPERIMENTS = (
    ParameterExperiment(
        "5.1",
        "motion_noise",
        "Motion noise",
        "motion_noise",
        "sigma_x^2 = sigma_y^2 (thesis units)",
        SLAM_ESTIMATORS,
        None,
        "EKF-SLAM and FastSLAM 1.0 roughly the same for all values (clearly on Gutmann; an "
        "unexplained EKF landmark peak on synthetic); FastSLAM 2.0 better with more motion "
        "noise.",
    ),
    ParameterExperiment(
        "5.2",
        "range_noise",
        "Relative range noise",
        "range_noise",
        "sigma_r^2 (fraction of r)",
        SLAM_ESTIMATORS,
        (0.10, 0.15, 0.20, 0.25, 0.30),
        "Gutmann: EKF-SLAM unaffected; FastSLAM 1.0 better with more range noise (at 30% its "
        "landmarks almost match FastSLAM 2.0); FastSLAM 2.0 slightly worse with more.",
    ),
    ParameterExperiment(
        "5.3",
        "bearing_noise",
        "Absolute bearing noise",
        "bearing_noise",
        "sigma_phi^2 [rad]",
        SLAM_ESTIMATORS,
        (0.10, 0.15, 0.20, 0.25, 0.30),
        "Little or no impact on any method (apart from EKF-SLAM's odd landmark curve on "
        "synthetic).",
    ),
    ParameterExperiment(
        "5.4",
        "resample_threshold",
        "Sampling strategies",
        "resample_threshold",
        "N_min (fraction of M)",
        PARTICLE_FILTERS,
        (0.0, 0.25, 0.5, 0.75, 1.0),
        "FastSLAM 1.0 best at 50%, worst without resampling, on both datasets; FastSLAM 2.0 "
        "likewise but flatter on synthetic, and independent of N_min on Gutmann.",
    ),
    ParameterExperiment(
        "5.5",
        "n_particles",
        "Number of particles",
        "n_particles",
        "M",
        PARTICLE_FILTERS,
        None,
        "Both improve with more particles, FastSLAM 1.0 worst at 1 and 10 and flat from 100; "
        "FastSLAM 2.0 on Gutmann hardly depends on M (only M = 1 is worse for landmarks).",
        log_x=True,
    ),
)
