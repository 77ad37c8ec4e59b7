"""Noise profiles: the estimator noise parameters that belong to a scenario.

``thesis`` is the scenario's own ``[estimators.<name>]`` tables (the thesis' tuned values);
``matched`` is derived from the scenario's generating sensor and odometry models, the noise an
expert gives a filter when the true noise is known. The simulator's noise has exactly the
estimators' form (``estimators.models``): odometry slip with standard deviations
``translation_std_fraction * d`` on dx and dy and ``rotation_std_fraction * |dtheta| +
rotation_std_per_meter * d`` on dtheta; range noise ``range_std_fraction * r``; bearing noise
``bearing_std``. The simulator has no range floor, the estimators need one (Q must stay
positive definite at range 0): :data:`MATCHED_MIN_RANGE_NOISE`.
"""

from __future__ import annotations

from scenarios.schema import Scenario

PROFILES = ("thesis", "matched")

MATCHED_MIN_RANGE_NOISE = 1e-3
"""[m] the range noise floor of the matched profile: a millimetre, far below the simulator's
range noise at the ranges it observes (0.04-0.5 m on the shipped fields)."""


def matched_noise(scenario: Scenario) -> dict[str, float | str]:
    """The estimator noise parameters of ``scenario``'s own sensor and odometry models (standard
    deviations, ``noise_reading = "std"``, odometry motion model): ``motion_noise``,
    ``turn_noise``, ``drift_noise``, ``range_noise``, ``bearing_noise`` [rad],
    ``min_range_noise`` [m]. Each estimator takes those of them it has (dead reckoning only
    the motion ones)."""
    odometry, sensor = scenario.odometry, scenario.sensor
    return {
        "motion_model": "odometry",
        "noise_reading": "std",
        "motion_noise": odometry.translation_std_fraction,
        "turn_noise": odometry.rotation_std_fraction,
        "drift_noise": odometry.rotation_std_per_meter,
        "range_noise": sensor.range_std_fraction,
        "bearing_noise": sensor.bearing_std,
        "min_range_noise": MATCHED_MIN_RANGE_NOISE,
    }
