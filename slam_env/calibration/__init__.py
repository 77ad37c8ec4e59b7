"""Noise parameters fitted from datasets with ground truth: ``slam-env calibrate``.

``calibrate(datasets)`` fits the estimators' odometry noise (``motion_noise``, ``turn_noise``,
``drift_noise``) over windows of 1, 10, 30, 100 and 300 steps and their measurement noise
(``range_noise``, ``range_bias_noise``, ``min_range_noise``, ``bearing_noise``) over 1, 10, 30
and 100 detections of a landmark, robustly (Gaussian likelihood with 5-sigma outliers trimmed),
takes each at the span the data give the estimators, and
reports the odometry's scale per kind of motion, its lag, the motion across gaps in the
records, the range's dependence on the bearing and its bias per landmark. The result's
``estimator_tables()`` are what ``run``, ``compare`` and the importers take as a parameters
file (``format_tables``). docs/calibration.md describes the method and the figures on MRCLAM 6.

Modules: ``robust`` (the likelihood), ``odometry``, ``measurements``, ``calibrate`` (the
whole, and the time scale used), ``report`` (text and TOML).
"""

from slam_env.calibration.calibrate import Calibration, as_plain, calibrate
from slam_env.calibration.report import format_report, format_tables

__all__ = ["Calibration", "as_plain", "calibrate", "format_report", "format_tables"]
