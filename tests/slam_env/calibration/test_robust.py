"""The robust likelihood: plain maximum likelihood on Gaussian data, unmoved by gross errors,
with a known part of the covariance held fixed."""

from __future__ import annotations

import numpy as np
import pytest

from slam_env.calibration.robust import Term, fit, outlier_threshold, robust_std
from slam_env.errors import CalibrationError


def _range_like(count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Errors of sigma^2 = (0.05 r)^2 + 0.02^2 at ranges r in 0.5-6 m."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.5, 6.0, count)
    sigma = np.sqrt((0.05 * r) ** 2 + 0.02**2)
    return r, sigma * rng.standard_normal(count)


def _terms(r: np.ndarray) -> tuple[Term, Term]:
    return Term(0, 0, (r**2)[:, None, None]), Term(1, 1, np.ones((r.size, 1, 1)))


def test_recovers_a_fraction_and_a_floor():
    r, errors = _range_like(20_000)
    result = fit(errors, _terms(r), np.array([0.2, 0.2]))
    fraction, floor = result.theta
    assert fraction == pytest.approx(0.05, rel=0.03)
    assert floor == pytest.approx(0.02, rel=0.15)
    assert result.outlier_rate < 1e-3 and result.mean_nees == pytest.approx(1.0, rel=0.05)


def test_gross_errors_are_trimmed_and_counted():
    r, errors = _range_like(20_000, seed=1)
    errors[:200] += 5.0  # 1% gross errors of 5 m
    result = fit(errors, _terms(r), np.array([0.2, 0.2]))
    assert result.theta[0] == pytest.approx(0.05, rel=0.05)
    assert not result.inlier[:200].any()
    assert result.outlier_rate == pytest.approx(0.01, abs=1e-3)


def test_a_fixed_part_is_not_fitted():
    rng = np.random.default_rng(2)
    held = rng.uniform(0.0, 1.0, 10_000)
    known = rng.uniform(0.5, 2.0, 10_000)
    errors = np.sqrt(known + (0.3 * held) ** 2) * rng.standard_normal(10_000)
    result = fit(errors, (Term(0, 0, (held**2)[:, None, None]),), np.array([1.0]), fixed=known)
    assert result.theta[0] == pytest.approx(0.3, rel=0.15)


def test_a_cross_term_adds_standard_deviations():
    # sigma = 0.1 a + 0.2 b: the (a, a), (a, b), (b, b) terms of one standard deviation
    rng = np.random.default_rng(3)
    a, b = rng.uniform(0, 1, 30_000), rng.uniform(0, 1, 30_000)
    errors = (0.1 * a + 0.2 * b) * rng.standard_normal(30_000)
    terms = (
        Term(0, 0, (a * a)[:, None, None]),
        Term(0, 1, (a * b)[:, None, None]),
        Term(1, 1, (b * b)[:, None, None]),
    )
    result = fit(errors, terms, np.array([0.5, 0.5]))
    np.testing.assert_allclose(result.theta, [0.1, 0.2], rtol=0.05)


def test_too_few_samples_is_a_clear_error():
    with pytest.raises(CalibrationError, match="too few samples"):
        fit(np.zeros(3), (Term(0, 0, np.ones((3, 1, 1))),), np.array([1.0, 1.0]))


def test_helpers():
    assert outlier_threshold(1) == pytest.approx(25.0)
    assert outlier_threshold(3) > outlier_threshold(2) > outlier_threshold(1)
    values = np.random.default_rng(4).standard_normal(100_000) * 2.0
    values[:1000] = 1e6
    assert robust_std(values) == pytest.approx(2.0, rel=0.03)
    assert np.isnan(robust_std(np.empty(0)))
