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


class EnvArgumentError(SlamEnvError, ValueError):
    """An environment argument, reset option or call order the environment cannot use."""


class DatasetError(SlamEnvError):
    """A dataset file that cannot be read, written or interpreted; the message names the file."""


class DatasetFormatError(DatasetError):
    """A file that is not a slam-env dataset, or one that is truncated, corrupted or holds
    arrays of the wrong name, dtype or shape; the message names the file and the problem."""


class DatasetVersionError(DatasetFormatError):
    """A slam-env dataset written in a format version this version of slam-env cannot read."""


class LogParseError(DatasetError):
    """A malformed line in a recorded log that an importer reads.

    Attributes:
        path: the log file.
        line: the 1-based line number of the offending line (None for a whole-file problem).
    """

    def __init__(self, path: object, line: int | None, problem: str) -> None:
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = self.path if line is None else f"{self.path}, line {line}"
        super().__init__(f"{where}: {problem}")

    def __reduce__(self) -> tuple[type, tuple[str, int | None, str]]:
        return type(self), (self.path, self.line, self.problem)


class ExperimentError(SlamEnvError, ValueError):
    """An experiment asked for something that cannot be run (unknown parameter, bad value)."""


class EvaluationError(ExperimentError):
    """Estimates and ground truth that cannot be compared (lengths differ, too little truth to
    align, a bad evaluation option)."""


class UnknownParameterError(ExperimentError):
    """An estimator parameter that the estimator does not take; raised before any work starts."""


class CalibrationError(SlamEnvError, ValueError):
    """Data that noise parameters cannot be fitted from (no ground truth, too few samples), or
    a bad calibration argument."""


class VizError(SlamEnvError, ValueError):
    """Something that cannot be logged to Rerun as asked (a history that does not fit its
    dataset, a bad estimator name, an unknown pole colour)."""


class OutputPathError(SlamEnvError):
    """An output path that cannot be written: a directory where a file is expected (or the
    reverse), a parent that is not a directory, a directory without write permission. Checked
    before any work starts; the message names the path and what was expected."""


class ResourceLimitError(SlamEnvError, MemoryError):
    """A run, recording or import whose estimated memory exceeds what the machine has
    available (``slam_env.resources``); raised before the memory is allocated, with the estimate
    and what is available. A MemoryError too, for code that catches those."""
