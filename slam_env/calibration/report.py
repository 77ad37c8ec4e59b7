"""A :class:`~slam_env.calibration.calibrate.Calibration` as people read it (the table
``slam-env calibrate`` prints) and as the experiments and importers read it (the
``[estimators.<name>]`` tables of a parameters file, the scenario files' format)."""

from __future__ import annotations

import math

from scenarios.toml_text import format_document
from slam_env.calibration.calibrate import Calibration
from slam_env.calibration.odometry import LAG_WINDOW, WINDOWS


def _number(value: float, digits: int = 4) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f}"


def _percent(value: float, digits: int = 2) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{100 * value:.{digits}f}%"


def format_report(calibration: Calibration) -> str:
    """The calibration as text: every fit, with the values the table uses marked."""
    c = calibration
    lines = [
        f"calibration of {len(c.names)} dataset(s), dt {c.dt:g} s: {', '.join(c.names)}",
        f"  {c.steps:,} motion steps with a true pose at both ends, {c.detections:,} detections "
        "of known landmarks at steps with a true pose",
        "",
        "odometry noise (noise_reading std; Gaussian likelihood, 5-sigma outliers trimmed):",
        f"  {'window':>14}  {'windows':>8}  {'motion_noise':>12}  {'turn_noise':>10}  "
        f"{'drift_noise':>11}  {'outliers':>8}  {'NEES':>5}",
    ]
    for fit in c.motion:
        label = f"{fit.steps} step{'s' if fit.steps > 1 else ''}"
        label += " (used)" if fit.steps == c.window else ""
        lines.append(
            f"  {label:>14}  {fit.windows:>8,}  {_number(fit.values['motion_noise']):>12}  "
            f"{_number(fit.values['turn_noise']):>10}  {_number(fit.values['drift_noise']):>11}  "
            f"{_percent(fit.outlier_rate):>8}  {fit.mean_nees:>5.2f}"
        )
    fitted = {fit.steps for fit in c.motion}
    for steps in WINDOWS:
        if steps not in fitted:
            lines.append(f"  {steps:>8} steps  too few windows to fit")
    lines += [
        f"  used: {c.window} steps, nearest to the mean span since the last detection "
        f"({c.span:.0f} steps): where errors are correlated in time the coefficients grow with "
        "the window, and the estimators run on odometry alone over about that span",
        "",
        "odometry scale (truth / odometry) per motion kind, windows of one kind:",
    ]
    for error in c.scale_errors:
        if error.kind == "stopped":
            lines.append(
                f"  {error.kind:>8}: {error.windows:,} windows; the truth creeps "
                f"{_number(error.forward, 5)} m/s, {_number(error.turn, 5)} rad/s"
            )
        else:
            lines.append(
                f"  {error.kind:>8}: {error.windows:,} windows; forward {_number(error.forward, 3)}"
                f", turn {_number(error.turn, 3)}"
            )
    lines.append(
        f"odometry lag: the truth follows the odometry by {c.lag.seconds:+.3f} s (heading "
        f"error over {LAG_WINDOW} steps {_number(c.lag.heading_error)} rad, "
        f"{_number(c.lag.at_zero)} rad unshifted)"
    )
    if c.gaps is not None:
        lines.append(
            f"gaps in the odometry records: {c.gaps.windows:,} windows with {c.gaps.seconds:.1f} s "
            f"of gaps; the robot covered {c.gaps.scale:.3f} of the held command (spread "
            f"{c.gaps.distance_noise:.3f} of the distance, {c.gaps.turn_noise:.3f} of the turn)"
        )
    white = c.measurement
    lines += [
        "",
        f"measurement noise, one detection (Gaussian likelihood, 5-sigma outliers trimmed; "
        f"{white.detections:,} detections):",
        f"  range_noise {_number(white.range_noise)} around each landmark's own bias, "
        f"range_bias_noise {_number(white.range_bias_noise)} (spread of the biases), "
        f"min_range_noise {_number(white.min_range_noise)} m, bearing_noise "
        f"{_number(white.bearing_noise)} rad; all pooled: range "
        f"{_number(white.pooled_range_noise)}",
        f"  outliers beyond 5 sigma: range {white.range_outliers} "
        f"({_percent(white.range_outlier_rate, 3)}), bearing {white.bearing_outliers} "
        f"({_percent(white.bearing_outlier_rate, 3)})",
        "  time scale: sqrt(m var(mean of m normalised errors)) over blocks of m detections of "
        "one landmark (1 if independent)",
        f"  {'detections':>14}  {'blocks':>8}  {'range x':>8}  {'bearing x':>9}",
    ]
    for scale in c.time_scales:
        label = f"{scale.detections}" + (" (used)" if scale.detections == c.detections_used else "")
        lines.append(
            f"  {label:>14}  {scale.blocks:>8,}  {scale.range:>8.3f}  {scale.bearing:>9.3f}"
        )
    lines += [
        f"  used: {c.detections_used} detections, nearest to the mean number of earlier "
        f"detections of the same landmark ({c.earlier:.0f}); factors within "
        f"{c.used_time_scale.resolution:.3f} of 1 count as 1",
        f"range error against bearing: (r - r_true) / r_true = {c.curve.offset:+.4f} "
        f"{c.curve.curvature:+.4f} phi^2 (robust spread {_percent(c.curve.raw_spread)}, "
        f"{_percent(c.curve.residual_spread)} with the curve taken out)",
        "",
        "range bias per landmark, median (r - r_true) / r_true [%], pooled and per dataset:",
        "  landmark  detections  pooled  " + "  ".join(f"{i + 1:>5}" for i in range(len(c.names))),
    ]
    for bias in c.landmarks:
        cells = [
            f"{100 * bias.per_dataset[i]:>5.1f}" if i in bias.per_dataset else f"{'-':>5}"
            for i in range(len(c.names))
        ]
        lines.append(
            f"  {bias.landmark:>8}  {bias.detections:>10,}  {100 * bias.pooled:>6.2f}  "
            + "  ".join(cells)
        )
    lines += ["", "estimator table (the values used):"]
    for key, value in c.noise().items():
        lines.append(f"  {key} = {value:.4g}")
    model = c.importer_model()
    if model is not None:
        commands = ", ".join(f"{k} {v:.4g}" for k, v in model["commands"].items())
        bias = ", ".join(f"{k} {v:.4g}" for k, v in model["range_bias"].items())
        lines += [
            "",
            "importer model that would leave these residuals at zero (docs/calibration.md):",
            f"  commands: {commands}",
            f"  range bias: {bias}",
        ]
    return "\n".join(lines)


def format_tables(calibration: Calibration, command: str | None = None) -> str:
    """The estimator tables as a parameters file (TOML): ``[estimators.<name>]`` tables only,
    with comments saying where they come from."""
    c = calibration
    header = [
        "# Estimator noise parameters fitted by slam-env calibrate (docs/calibration.md)",
        f"# from {len(c.names)} dataset(s) at dt {c.dt:g} s: {', '.join(c.names)}",
        f"# odometry noise over {c.window}-step windows, measurement noise over "
        f"{c.detections_used} detections of a landmark",
    ]
    if command:
        header.append(f"# command: {command}")
    return "\n".join(header) + "\n\n" + format_document({"estimators": c.estimator_tables()})
