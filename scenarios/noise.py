"""Noise profiles: the estimator noise parameters that belong to a scenario.

``thesis`` is the scenario's own ``[estimators.<name>]`` tables (the thesis' tuned values);
``matched`` is derived from the scenario's generating sensor and odometry models, the noise an
expert gives a filter when the true noise is known. The simulator's white noise has exactly
the estimators' form (``estimators.models``): odometry slip with standard deviations
``translation_std_fraction * d`` on dx and dy and ``rotation_std_fraction * |dtheta| +
rotation_std_per_meter * d`` on dtheta; range noise ``range_std_fraction * r``; bearing noise
``bearing_std``. The simulator has no range floor, the estimators need one (Q must stay
positive definite at range 0): :data:`MATCHED_MIN_RANGE_NOISE`.

The error models beyond white noise (``scenarios.error_models``) have no exact white-noise
form; ``matched`` adds their white-noise equivalent at the scenario's nominal step (the
pilot's cruise step, :func:`nominal_step`) in quadrature, as docs/simulator.md ("The matched
noise of the error models") derives: a scale error ``s`` as the fraction ``|s - 1|``; the
Gauss-Markov error by its variance over one step, ``(std dt)^2``, as a fraction of the
nominal step; a heading bias per metre by its root mean square over runs on the drift per
metre, ``sqrt(mean^2 + std^2)``; lost gaps by the fraction of steps in gaps; command gaps by
that fraction times ``|recorded_scale - covered_scale|`` (their spread is reported per step as
``odometry_extra_variance``, as held gaps' is); a range bias by its mean square on the range
floor; a correlated bearing error by its stationary variance on the bearing noise; outliers
by the mixture's variance (a robust equivalent where the Student-t has none). Clutter and the
detection fall-off are no noise and change nothing.
"""

from __future__ import annotations

import math

from scipy import special

from scenarios.error_models import CorrelatedOdometryNoise, OdometryGaps, Outliers
from scenarios.schema import Scenario

PROFILES = ("thesis", "matched")

MATCHED_MIN_RANGE_NOISE = 1e-3
"""[m] the range noise floor of the matched profile: a millimetre, far below the simulator's
range noise at the ranges it observes (0.04-0.5 m on the shipped fields)."""

_QUARTILE_Z = 0.6744897501960817
"""The upper quartile of the standard normal: a robust standard deviation is a distribution's
upper quartile (of a symmetric one about 0) over this."""


def matched_noise(scenario: Scenario) -> dict[str, float | str]:
    """The estimator noise parameters of ``scenario``'s own sensor and odometry models (standard
    deviations, ``noise_reading = "std"``, odometry motion model): ``motion_noise``,
    ``turn_noise``, ``drift_noise``, ``range_noise``, ``bearing_noise`` [rad],
    ``min_range_noise`` [m], with the white-noise equivalents of the error models that are on
    (module docstring). Each estimator takes those of them it has (dead reckoning only the
    motion ones)."""
    odometry, sensor = scenario.odometry, scenario.sensor
    noise: dict[str, float | str] = {
        "motion_model": "odometry",
        "noise_reading": "std",
        "motion_noise": odometry.translation_std_fraction,
        "turn_noise": odometry.rotation_std_fraction,
        "drift_noise": odometry.rotation_std_per_meter,
        "range_noise": sensor.range_std_fraction,
        "bearing_noise": sensor.bearing_std,
        "min_range_noise": MATCHED_MIN_RANGE_NOISE,
    }
    extra: dict[str, float] = {}
    if odometry.scale is not None:
        moving = (odometry.scale.driving, odometry.scale.turning)
        _add(extra, "motion_noise", max(abs(s - 1.0) for x, y, _ in moving for s in (x, y)))
        _add(extra, "turn_noise", max(abs(theta - 1.0) for _, _, theta in moving))
    if odometry.correlated is not None:
        translation, rotation = _correlated_fractions(odometry.correlated, scenario)
        _add(extra, "motion_noise", translation)
        _add(extra, "drift_noise", rotation)
    if odometry.heading_bias is not None:
        bias = odometry.heading_bias
        _add(extra, "drift_noise", math.hypot(bias.per_meter_mean, bias.per_meter_std))
    if odometry.gaps is not None and odometry.gaps.mode == "lost":
        share = math.sqrt(gap_share(odometry.gaps, scenario.dt))
        _add(extra, "motion_noise", share)
        _add(extra, "turn_noise", share)
    if odometry.gaps is not None and odometry.gaps.mode == "command":
        bias = abs(odometry.gaps.recorded_scale - odometry.gaps.covered_scale)
        share = math.sqrt(gap_share(odometry.gaps, scenario.dt)) * bias
        _add(extra, "motion_noise", share)
        _add(extra, "turn_noise", share)
    if sensor.range_bias is not None:
        _add(extra, "min_range_noise", math.sqrt(_mean_square_bias(scenario)))
    if sensor.correlated_bearing is not None:
        _add(extra, "bearing_noise", sensor.correlated_bearing.std)
    if sensor.outliers is not None:
        noise["range_noise"] = _mixture_std(sensor.outliers, sensor.range_std_fraction, "range")
        noise["bearing_noise"] = _mixture_std(sensor.outliers, sensor.bearing_std, "bearing")
    for key, variance in extra.items():
        noise[key] = math.sqrt(float(noise[key]) ** 2 + variance)
    return noise


def _add(variances: dict[str, float], key: str, std: float) -> None:
    variances[key] = variances.get(key, 0.0) + std * std


def nominal_step(scenario: Scenario) -> float:
    """[m] the translation of a step at the pilot's cruise: ``cruise_speed * dt`` (waypoints)
    or the loop's length over its steps per round."""
    waypoints, loop = scenario.pilot.waypoints, scenario.pilot.loop
    if waypoints is not None:
        return waypoints.cruise_speed * scenario.dt
    return loop.length / loop.steps_per_round


def _correlated_fractions(
    model: CorrelatedOdometryNoise, scenario: Scenario
) -> tuple[float, float]:
    """The Gauss-Markov error's standard deviation over one step (``std dt``) as a fraction of
    the nominal step: (translation, rotation per metre [rad/m])."""
    step = nominal_step(scenario)
    forward, sideways, turn = model.std
    return max(forward, sideways) * scenario.dt / step, turn * scenario.dt / step


def gap_share(model: OdometryGaps, dt: float) -> float:
    """The long-run share of steps in a gap: a recorded step is followed by a gap of mean
    length ``L`` with probability ``p = 1 - exp(-rate dt)``, so ``p L / (1 + p L)``."""
    start = -math.expm1(-model.rate * dt)
    if model.mean_length is not None:
        length = model.mean_length
    else:
        weights = model.length_weights
        length = sum(k * w for k, w in enumerate(weights, start=1)) / sum(weights)
    return start * length / (1.0 + start * length)


def _mean_square_bias(scenario: Scenario) -> float:
    """[m^2] the mean over the field's landmarks of the square of their range bias: ``mean^2 +
    std^2`` for a drawn one, ``value^2`` for a given one."""
    model = scenario.sensor.range_bias
    count = len(scenario.pole_ids)
    drawn = count - len(model.ids)
    given = sum(value * value for value in model.values)
    return (drawn * (model.mean**2 + model.std**2) + given) / count


def _mixture_std(model: Outliers, inlier_std: float, component: str) -> float:
    """The standard deviation of the inlier-outlier mixture of ``component`` (range as a
    fraction of the range, bearing [rad]): ``sqrt((1 - rate) inlier^2 + rate scale^2 v)`` with
    ``v`` the outlier law's variance (Gaussian 1, Student-t ``nu / (nu - 2)``); a Student-t
    with ``nu <= 2`` has none, and ``v`` is then its robust variance, ``(t_0.75(nu) /
    z_0.75)^2``, the square of the standard deviation of the normal with its quartiles."""
    scale = model.range_std_fraction if component == "range" else model.bearing_std
    if model.distribution == "gaussian":
        variance = 1.0
    elif model.dof > 2.0:
        variance = model.dof / (model.dof - 2.0)
    else:
        variance = (float(special.stdtrit(model.dof, 0.75)) / _QUARTILE_Z) ** 2
    return math.sqrt((1.0 - model.rate) * inlier_std**2 + model.rate * scale**2 * variance)
