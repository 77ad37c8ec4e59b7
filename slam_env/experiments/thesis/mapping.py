"""The thesis' parameters mapped to ours, and every estimator configuration of a reproduction.

* range noise (sigma_r^2 "15% of r") and bearing noise (sigma_phi^2 0.18) are taken literally as
  our ``range_noise`` (a fraction of the range) and ``bearing_noise`` [rad], read as the
  scenario's ``noise_reading`` says (standard deviations by default: "15% of r" and "0.1 to 0.3
  radians" only make sense as such);
* the number of particles M and the threshold N_min (a fraction of M) are ours directly
  (``n_particles``, ``resample_threshold``);
* motion noise: the thesis' sigma_x^2 = sigma_y^2 belong to its move-forward model without
  controls, in units it does not state (4.8 and 1.5 for the two datasets). Ours is the odometry
  model's ``motion_noise``. We identify the thesis' tuned value (table 5.2: 7.5 synthetic, 2.0
  Gutmann) with our scenario's tuned ``motion_noise`` and scale it with the square root of the
  thesis' ratio (its values are variances, ours a standard deviation), so a sweep covers the
  same relative range around the tuned value as the thesis' did.

The parameter experiments start from the thesis' fixed set (5.1) mapped this way and change one
parameter; the final tables and the error-over-time figures use the scenario's tuned values
(its ``[estimators.<name>]`` tables, the thesis' 5.2). Besides, each method runs in the thesis'
own setup (its move-forward model and its selected values taken literally, :func:`thesis_setup`)
and in the matched setup: the scenario's tables with the noise parameters of the simulator's
own sensor and odometry models (``scenarios.noise.matched_noise``), the noise an expert gives a
filter when it is known.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

import estimators
from slam_env.dataset import Dataset
from slam_env.experiments.parameters import EstimatorSpec
from slam_env.experiments.thesis.chapter5 import (
    BASELINE,
    EXPERIMENTS,
    PARTICLE_FILTERS,
    SLAM_ESTIMATORS,
    THESIS_BASE,
    THESIS_PARTICLE_BASE,
    ThesisDataset,
)

EstimatorDefaults = Mapping[str, Mapping[str, Any]]
"""Per estimator name, a scenario's tuned parameter values (its ``[estimators.<name>]``)."""

THESIS_HEADING_NOISE = 0.05
"""[rad] per step: the move-forward model's sigma_theta, which the thesis does not give."""
QUICK_PARTICLE_VALUES = (1, 10)
"""The particle counts M of the quick smoke version (the cheapest of the thesis' values)."""
THESIS_SETUP = "[thesis]"
"""The suffix of the labels of the thesis' own setup: ``ekf[thesis]``."""
MATCHED_SETUP = "[matched]"
"""The suffix of the labels of the matched setup (the simulator's own noise): ``ekf[matched]``."""


class ExperimentPoint(NamedTuple):
    """One point of a parameter experiment: ``estimator`` run at the thesis' ``thesis_value``,
    as the configuration labelled ``label`` of the dataset's Monte Carlo batch."""

    estimator: str
    thesis_value: float
    label: str


Layout = dict[str, list[ExperimentPoint]]
"""Per parameter experiment (its slug), its points in order (estimator-major)."""


def tuned(defaults: EstimatorDefaults, name: str, parameter: str) -> Any:
    """The scenario's tuned value of ``parameter`` for estimator ``name`` (its
    ``[estimators.<name>]`` table, else the estimator's own default)."""
    if parameter in defaults.get(name, {}):
        return defaults[name][parameter]
    return estimators.parameters(name)[parameter]


def thesis_motion_noise(
    value: float, dataset: ThesisDataset, defaults: EstimatorDefaults, name: str
) -> float:
    """Our ``motion_noise`` for the thesis' sigma_x^2 = ``value`` on ``dataset`` (see the module
    docstring): the tuned value scaled by sqrt(value / thesis tuned value), or linearly where
    the estimator reads its noise parameters as variances."""
    ratio = value / dataset.motion_noise_tuned
    reading = tuned(defaults, name, "noise_reading")
    factor = ratio if reading == "variance" else math.sqrt(ratio)
    return float(tuned(defaults, name, "motion_noise")) * factor


def to_ours(
    parameter: str,
    value: float,
    dataset: ThesisDataset,
    defaults: EstimatorDefaults,
    name: str,
) -> float | int:
    """Our value of ``parameter`` for the thesis' ``value`` of it (see the module docstring)."""
    if parameter == "motion_noise":
        return thesis_motion_noise(value, dataset, defaults, name)
    if parameter == "n_particles":
        return int(value)
    return float(value)


def thesis_base(dataset: ThesisDataset, defaults: EstimatorDefaults, name: str) -> dict[str, Any]:
    """The thesis' fixed parameter set (5.1) for ``name`` in our parameters."""
    params: dict[str, Any] = dict(THESIS_BASE)
    params["motion_noise"] = thesis_motion_noise(dataset.motion_noise_base, dataset, defaults, name)
    if name in PARTICLE_FILTERS:
        params.update(THESIS_PARTICLE_BASE)
    return params


def thesis_setup(dataset: ThesisDataset, name: str, step_length: float) -> dict[str, Any]:
    """The thesis' own final setup (5.2) for ``name``: its move-forward model without controls
    (a constant step ``step_length`` [m] along the heading) and its selected values taken
    literally, sigma_x^2 = sigma_y^2 read as mm^2 (sigma in m = sqrt(value) / 1000), with
    ``THESIS_HEADING_NOISE`` as sigma_theta and standard-deviation readings throughout."""
    values = dataset.final[name]
    params: dict[str, Any] = {
        "motion_model": "move_forward",
        "step_length": step_length,
        "motion_noise": math.sqrt(values["motion_noise"]) / 1000.0,
        "heading_noise": THESIS_HEADING_NOISE,
        "range_noise": values["range_noise"],
        "bearing_noise": values["bearing_noise"],
        "noise_reading": "std",
    }
    for key in ("n_particles", "resample_threshold"):
        if key in values:
            params[key] = values[key]
    return params


def mean_odometry_step(dataset: Dataset) -> float:
    """[m] the mean distance per motion step the robot's odometry reports: the thesis' d."""
    odometry = np.asarray(dataset.observations["odometry"])[1:, :2]
    return float(np.hypot(odometry[:, 0], odometry[:, 1]).mean())


def experiment_specs(
    dataset: ThesisDataset,
    defaults: EstimatorDefaults,
    quick: bool,
    step_length: float,
) -> tuple[list[EstimatorSpec], Layout]:
    """Every configuration of ``dataset``: the final tables' (labels = estimator names), the
    thesis' own setup (labels ``<name>[thesis]``), the matched setup (labels
    ``<name>[matched]``: the scenario's tables with the simulator's own noise, the ``matched``
    noise profile) and each parameter experiment's, with the points of each experiment. All
    but the matched setup start from the scenario's tables (the ``thesis`` noise profile).
    ``quick``: only the first and last of the thesis' values (and
    :data:`QUICK_PARTICLE_VALUES` for M); ``step_length`` [m]: the thesis' setup's d."""
    methods = (*SLAM_ESTIMATORS, BASELINE)
    specs = [EstimatorSpec(name, noise="thesis") for name in methods]
    specs += [
        EstimatorSpec(
            name, thesis_setup(dataset, name, step_length), name + THESIS_SETUP, noise="thesis"
        )
        for name in SLAM_ESTIMATORS
    ]
    specs += [EstimatorSpec(name, label=name + MATCHED_SETUP, noise="matched") for name in methods]
    layout: Layout = {}
    for experiment in EXPERIMENTS:
        values = experiment.thesis_values(dataset)
        if quick:
            values = (values[0], values[-1])
            if experiment.parameter == "n_particles":
                values = QUICK_PARTICLE_VALUES
        points = []
        for name in experiment.estimators:
            base = thesis_base(dataset, defaults, name)
            for value in values:
                label = f"{name}[{experiment.slug}={value:g}]"
                ours = to_ours(experiment.parameter, value, dataset, defaults, name)
                params = {**base, experiment.parameter: ours}
                specs.append(EstimatorSpec(name, params, label, noise="thesis"))
                points.append(ExperimentPoint(name, value, label))
        layout[experiment.slug] = points
    return specs, layout
