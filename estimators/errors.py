"""The exception hierarchy of ``estimators``: everything it raises derives from
:class:`EstimatorError`."""


class EstimatorError(Exception):
    """Root of every error raised by ``estimators``."""


class MeasurementError(EstimatorError, ValueError):
    """Malformed measurements or odometry: wrong shape, NaN, negative range."""


class UnknownEstimatorError(EstimatorError, KeyError):
    """``estimators.make`` was asked for a name that no estimator is registered under."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ParameterError(EstimatorError, ValueError):
    """An estimator parameter that does not exist or has an impossible value."""


class PluginError(EstimatorError):
    """A third-party estimator registered through the ``slam_env.estimators`` entry-point group
    that could not be loaded."""


class MissingDependencyError(EstimatorError, ImportError):
    """A built-in estimator whose optional dependency (a pip extra of ``slam-env``, such as
    ``gtsam`` for ``isam2`` and ``smoother``) is not installed."""
