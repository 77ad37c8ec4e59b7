"""Validation of estimator parameters and inputs: every check raises
:class:`~estimators.errors.ParameterError` or :class:`~estimators.errors.MeasurementError`
naming the parameter and what was expected."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from estimators.base import Measurements
from estimators.errors import MeasurementError, ParameterError


def real(
    name: str,
    value,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a float inside [low, high] (bounds excluded where ``*_open``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{name}: expected a real number, got {value!r}")
    value = float(value)
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if not math.isfinite(value) or too_low or too_high:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ParameterError(f"{name}: expected a finite number in {interval}, got {value!r}")
    return value


def non_negative(name: str, value) -> float:
    return real(name, value, low=0.0)


def positive(name: str, value) -> float:
    return real(name, value, low=0.0, low_open=True)


def probability(name: str, value) -> float:
    """A probability strictly between 0 and 1 (a chi-square gate level)."""
    return real(name, value, low=0.0, high=1.0, low_open=True, high_open=True)


def fraction(name: str, value) -> float:
    """A fraction in [0, 1]."""
    return real(name, value, low=0.0, high=1.0)


def positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ParameterError(f"{name}: expected an integer >= 1, got {value!r}")
    return int(value)


def non_negative_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ParameterError(f"{name}: expected an integer >= 0, got {value!r}")
    return int(value)


def boolean(name: str, value) -> bool:
    """True or False (numpy's bools included), nothing else."""
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(f"{name}: expected true or false, got {value!r}")
    return bool(value)


def choice(name: str, value, options: Sequence[str]) -> str:
    if value not in options:
        raise ParameterError(
            f"{name}: expected one of {', '.join(map(repr, options))}, got {value!r}"
        )
    return value


def odometry(value) -> np.ndarray:
    """The odometry (3,) = (dx, dy, dtheta) of ``predict``, finite float64."""
    try:
        u = np.array(value, dtype=np.float64)  # a writable copy: one array type for the kernels
    except (TypeError, ValueError) as error:
        raise MeasurementError(f"odometry: expected 3 numbers (dx, dy, dtheta): {error}") from None
    if u.shape != (3,):
        raise MeasurementError(f"odometry: expected shape (3,) (dx, dy, dtheta), got {u.shape}")
    if not all(map(math.isfinite, u.tolist())):  # three floats: faster than a numpy reduction
        raise MeasurementError(f"odometry: expected finite values, got {u}")
    return u


def extra_variance(value) -> np.ndarray | None:
    """The optional extra odometry variance (3,) of ``predict`` (dx, dy, dtheta) [m^2, m^2,
    rad^2], finite and >= 0, as float64; None for None or all zeros (nothing extra)."""
    if value is None:
        return None
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise MeasurementError(f"extra_variance: expected 3 variances: {error}") from None
    if v.shape != (3,):
        raise MeasurementError(f"extra_variance: expected shape (3,), got {v.shape}")
    if not all(math.isfinite(x) and x >= 0.0 for x in v.tolist()):
        raise MeasurementError(f"extra_variance: expected finite values >= 0, got {v}")
    return v if v.any() else None


def measurements(value) -> Measurements:
    """``value`` if it is a :class:`~estimators.base.Measurements` (validated on construction)."""
    if not isinstance(value, Measurements):
        raise MeasurementError(
            f"measurements: expected estimators.Measurements, got {type(value).__name__}"
        )
    return value
