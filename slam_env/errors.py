"""The exception hierarchy of ``slam_env``: everything it raises on bad input derives from
:class:`SlamEnvError`.

Scenario files are validated by the ``scenarios`` package, whose root is
``scenarios.ScenarioError``; estimator input by ``estimators``, whose root is
``estimators.EstimatorError``. Each package keeps one root so that callers can catch exactly
the layer they care about.
"""


class SlamEnvError(Exception):
    """Root of every error raised by ``slam_env``."""


class InvalidActionError(SlamEnvError, ValueError):
    """An action of the wrong shape, dtype, NaN or outside the gait limits."""


class DatasetError(SlamEnvError):
    """A dataset file that cannot be read, written or interpreted; the message names the file."""


class ExperimentError(SlamEnvError, ValueError):
    """An experiment asked for something that cannot be run (unknown parameter, bad value)."""
