"""Landmark SLAM estimators (EKF-SLAM, FastSLAM 1.0 and 2.0, dead reckoning) behind one
small protocol. Depends on numpy, scipy and numba (for the hot kernels), never on ``slam_env``.

``estimators.make(name, **params)`` builds a registered estimator; importing the package
registers the built-ins ``ekf``, ``fastslam1``, ``fastslam2`` and ``dead_reckoning``, and
third-party packages add theirs under the entry-point group ``slam_env.estimators``.
"""

# the built-ins register themselves on import
from estimators import dead_reckoning, ekf_slam, fastslam
from estimators.base import (
    ODOMETRY_EXTRA_VARIANCE,
    Estimator,
    Measurements,
    SlamEstimate,
    UpdateDiagnostics,
    diagnostics_of,
    odometry_extra_variance,
    step,
)
from estimators.errors import (
    EstimatorError,
    MeasurementError,
    ParameterError,
    PluginError,
    UnknownEstimatorError,
)
from estimators.registry import make, names, parameters, register

__all__ = [
    "ODOMETRY_EXTRA_VARIANCE",
    "Estimator",
    "EstimatorError",
    "MeasurementError",
    "Measurements",
    "ParameterError",
    "PluginError",
    "SlamEstimate",
    "UnknownEstimatorError",
    "UpdateDiagnostics",
    "dead_reckoning",
    "diagnostics_of",
    "ekf_slam",
    "fastslam",
    "make",
    "names",
    "odometry_extra_variance",
    "parameters",
    "register",
    "step",
]
