"""Landmark SLAM estimators (EKF-SLAM, FastSLAM 1.0 and 2.0, dead reckoning) behind one
small protocol. Depends on numpy (and numba for the hot kernels), never on ``slam_env``."""

from estimators.base import Estimator, Measurements, SlamEstimate
from estimators.errors import (
    EstimatorError,
    MeasurementError,
    ParameterError,
    UnknownEstimatorError,
)
from estimators.registry import make, names, parameters, register

__all__ = [
    "Estimator",
    "EstimatorError",
    "MeasurementError",
    "Measurements",
    "ParameterError",
    "SlamEstimate",
    "UnknownEstimatorError",
    "make",
    "names",
    "parameters",
    "register",
]
