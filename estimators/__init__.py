"""Landmark SLAM estimators (EKF-SLAM, FastSLAM 1.0 and 2.0, dead reckoning, and the
factor-graph estimators iSAM2 and a batch smoother) behind one small protocol. Depends on
numpy, scipy and numba (for the hot kernels), never on ``slam_env``; the factor-graph
estimators also on GTSAM (the optional extra ``slam-env[gtsam]``).

``estimators.make(name, **params)`` builds a registered estimator; importing the package
registers the built-ins ``ekf``, ``fastslam1``, ``fastslam2`` and ``dead_reckoning``, and lists
``isam2`` and ``smoother``, whose modules (and GTSAM) are imported when first used; third-party
packages add theirs under the entry-point group ``slam_env.estimators``.
"""

# the built-ins register themselves on import
from estimators import dead_reckoning, ekf_slam, fastslam
from estimators.base import (
    ODOMETRY_EXTRA_VARIANCE,
    Estimator,
    Measurements,
    SlamEstimate,
    SmoothedEstimate,
    UpdateDiagnostics,
    diagnostics_of,
    odometry_extra_variance,
    smoothed_of,
    step,
)
from estimators.errors import (
    EstimatorError,
    MeasurementError,
    MissingDependencyError,
    ParameterError,
    PluginError,
    UnknownEstimatorError,
)
from estimators.registry import make, names, parameters, register, register_lazy

GTSAM_ESTIMATORS = {"isam2": "estimators.isam2", "smoother": "estimators.smoother"}
"""The factor-graph estimators and the modules that register them (they need GTSAM)."""
for _name, _module in GTSAM_ESTIMATORS.items():
    register_lazy(_name, _module, extra="gtsam")

__all__ = [
    "GTSAM_ESTIMATORS",
    "ODOMETRY_EXTRA_VARIANCE",
    "Estimator",
    "EstimatorError",
    "MeasurementError",
    "Measurements",
    "MissingDependencyError",
    "ParameterError",
    "PluginError",
    "SlamEstimate",
    "SmoothedEstimate",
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
    "register_lazy",
    "smoothed_of",
    "step",
]
