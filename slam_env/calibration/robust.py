"""The robust likelihood every fit of the calibration uses: zero-mean Gaussian maximum
likelihood with iterated 5-sigma trimming.

A sample i is an error vector e_i (d,) whose modelled covariance is a quadratic form in the
non-negative parameters theta (k,): Sigma_i(theta) = sum over terms (a, b) of
theta_a theta_b M_i^(ab), with M^(ab) (N, d, d) given per term. This covers every noise model of
the estimators: sigma = coefficient x motion (a term (a, a) with M = motion^2 on the affected
components), a sum of two such standard deviations (terms (a, a), (a, b), (b, b)), and floors
added in quadrature. The fit maximises sum_i log N(e_i; 0, Sigma_i(theta)) over the inliers, then
marks as outliers the samples beyond ``OUTLIER_SIGMAS`` robust sigma (NEES above the chi-square
quantile of that two-sided Gaussian tail for d degrees of freedom) and refits, until the inlier
set no longer changes. The first fit starts from a median-based guess, so a few gross errors
(a bump, a Vicon glitch, a misread barcode) never steer it; the trimming at 5 sigma removes
5.7e-7 of a Gaussian's mass, so on clean Gaussian data the fit is plain maximum likelihood.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.stats import chi2, norm

from slam_env.errors import CalibrationError

OUTLIER_SIGMAS = 5.0
"""A sample is an outlier beyond this many standard deviations (the issue's 5 robust sigma)."""
MAX_ROUNDS = 12
"""Refits after trimming; the inlier set settles in two or three on the shipped data."""
_SMALLEST = 1e-9  # parameters are fitted as logarithms, bounded below by log of this
_JITTER = 1e-14  # added to every variance, so a sample with no modelled noise stays solvable


@dataclass(frozen=True)
class Term:
    """theta_a theta_b M of a covariance model (a == b: a square; a != b: the cross term,
    counted once here and symmetrised by the fit)."""

    a: int
    b: int
    matrices: np.ndarray  # (N, d, d)


@dataclass(frozen=True)
class Fit:
    """A fitted model.

    Attributes:
        theta: (k,) the parameters.
        inlier: (N,) bool, samples within the outlier threshold.
        nees: (N,) e^T Sigma^-1 e of every sample under ``theta``.
        threshold: the NEES beyond which a sample is an outlier.
    """

    theta: np.ndarray
    inlier: np.ndarray
    nees: np.ndarray
    threshold: float

    @property
    def outlier_rate(self) -> float:
        return float(1.0 - self.inlier.mean()) if self.inlier.size else math.nan

    @property
    def mean_nees(self) -> float:
        """Mean NEES of the inliers (d for a model that fits)."""
        return float(self.nees[self.inlier].mean()) if self.inlier.any() else math.nan


def outlier_threshold(dimension: int) -> float:
    """The NEES of ``OUTLIER_SIGMAS`` sigma for ``dimension`` degrees of freedom: the chi-square
    quantile of the two-sided Gaussian tail beyond that many sigma."""
    return float(chi2.isf(2.0 * norm.sf(OUTLIER_SIGMAS), dimension))


def covariances(
    terms: Sequence[Term], theta: np.ndarray, fixed: np.ndarray | None = None
) -> np.ndarray:
    """(N, d, d) Sigma_i(theta), plus the ``fixed`` (N, d, d) part of the model if given."""
    total = fixed
    for term in terms:
        weight = theta[term.a] * theta[term.b] * (1.0 if term.a == term.b else 2.0)
        part = weight * term.matrices
        total = part if total is None else total + part
    d = total.shape[-1]
    return total + _JITTER * np.eye(d)


def _objective(
    q: np.ndarray, errors: np.ndarray, terms: Sequence[Term], fixed: np.ndarray | None
) -> tuple[float, np.ndarray]:
    """Negative log-likelihood (up to constants) and its gradient in q = log theta."""
    theta = np.exp(q)
    sigma = covariances(terms, theta, fixed)
    sign, log_det = np.linalg.slogdet(sigma)
    if np.any(sign <= 0):
        return math.inf, np.zeros_like(q)
    inverse = np.linalg.inv(sigma)
    y = (inverse @ errors[..., None])[..., 0]
    value = float(log_det.sum() + (errors * y).sum())
    # d/dSigma of the value is Sigma^-1 - y y^T; its product with each (symmetric) term
    sensitivity = inverse - y[:, :, None] * y[:, None, :]
    gradient = np.zeros_like(theta)
    for term in terms:
        change = float((sensitivity * term.matrices).sum())
        if term.a == term.b:
            gradient[term.a] += 2.0 * theta[term.a] * change
        else:
            gradient[term.a] += 2.0 * theta[term.b] * change
            gradient[term.b] += 2.0 * theta[term.a] * change
    return value, gradient * theta


def _maximise(
    errors: np.ndarray, terms: Sequence[Term], start: np.ndarray, fixed: np.ndarray | None
) -> np.ndarray:
    q0 = np.log(np.maximum(start, 10 * _SMALLEST))
    result = minimize(
        _objective,
        q0,
        args=(errors, terms, fixed),
        jac=True,
        method="L-BFGS-B",
        bounds=[(math.log(_SMALLEST), None)] * q0.size,
    )
    return np.exp(result.x)


def fit(
    errors: np.ndarray,
    terms: Sequence[Term],
    start: np.ndarray,
    *,
    fixed: np.ndarray | None = None,
) -> Fit:
    """Fit theta to ``errors`` (N, d) under the covariance model ``terms``, robustly (module
    docstring). ``start`` (k,) > 0: a first guess (within a factor of a few is enough; the
    first round's outliers are judged by it, scaled to the errors' median NEES); ``fixed``:
    (N, d, d) or (N,) for d = 1, a known part of each sample's covariance (not fitted).

    Raises:
        CalibrationError: fewer samples than parameters.
    """
    errors = np.asarray(errors, dtype=np.float64)
    if errors.ndim == 1:
        errors = errors[:, None]
    count, dimension = errors.shape
    if count < 2 * len(start):
        raise CalibrationError(
            f"too few samples to fit {len(start)} noise parameters: {count} (need at least "
            f"{2 * len(start)})"
        )
    if fixed is not None:
        fixed = np.asarray(fixed, dtype=np.float64).reshape(count, dimension, dimension)
    threshold = outlier_threshold(dimension)
    theta = np.asarray(start, dtype=np.float64)
    if fixed is None:
        # scale the guess so that the median NEES is chi-square's: a median-based start
        median = float(np.median(_nees(errors, terms, theta, None)))
        theta = theta * math.sqrt(median / chi2.median(dimension))
    inlier = _nees(errors, terms, theta, fixed) <= threshold
    for _ in range(MAX_ROUNDS):
        kept = [Term(t.a, t.b, t.matrices[inlier]) for t in terms]
        theta = _maximise(errors[inlier], kept, theta, None if fixed is None else fixed[inlier])
        nees = _nees(errors, terms, theta, fixed)
        updated = nees <= threshold
        if np.array_equal(updated, inlier):
            break
        inlier = updated
    return Fit(theta, inlier, nees, threshold)


def _nees(
    errors: np.ndarray, terms: Sequence[Term], theta: np.ndarray, fixed: np.ndarray | None
) -> np.ndarray:
    sigma = covariances(terms, theta, fixed)
    return (errors * np.linalg.solve(sigma, errors[..., None])[..., 0]).sum(axis=1)


def robust_std(values: np.ndarray) -> float:
    """1.4826 x the median absolute deviation from the median: the standard deviation of a
    Gaussian, unmoved by a few gross errors (NaN for no values)."""
    values = np.asarray(values, dtype=np.float64)
    if not values.size:
        return math.nan
    return float(1.4826 * np.median(np.abs(values - np.median(values))))
