"""Filter consistency: normalised estimation error squared (NEES) and normalised innovation
squared (NIS) with their chi-square acceptance bands (Bar-Shalom, Li & Kirubarajan 2001, 5.4).

For a consistent filter the pose NEES at a step is chi-square with 3 degrees of freedom; its
average over N independent Monte Carlo runs is chi-square with 3N degrees of freedom divided by
N, which gives the band the average must sit in. Each NIS of a range-bearing measurement is
chi-square with 2 degrees of freedom.
"""

from __future__ import annotations

import numpy as np

from slam_env.errors import EvaluationError
from slam_env.se2 import wrap_angles


def nees(errors: np.ndarray, covariances: np.ndarray) -> np.ndarray:
    """NEES ``e^T P^-1 e`` per step.

    Args:
        errors: (T, d) estimate minus truth (angles already wrapped).
        covariances: (T, d, d) the estimator's covariances.

    Returns:
        (T,) NEES; NaN where the error has a NaN or the covariance is not positive definite
        (for example the exactly known pose at reset).
    """
    errors = np.asarray(errors, dtype=np.float64)
    covariances = np.asarray(covariances, dtype=np.float64)
    if errors.ndim != 2 or covariances.shape != errors.shape + errors.shape[-1:]:
        raise EvaluationError(
            f"nees: expected errors (T, d) and covariances (T, d, d), got {errors.shape} and "
            f"{covariances.shape}"
        )
    result = np.full(errors.shape[0], np.nan)
    usable = np.isfinite(errors).all(axis=1) & np.isfinite(covariances).all(axis=(1, 2))
    if not usable.any():
        return result
    symmetric = 0.5 * (covariances[usable] + np.swapaxes(covariances[usable], 1, 2))
    eigenvalues = np.linalg.eigvalsh(symmetric)
    scale = np.maximum(np.abs(eigenvalues).max(axis=1), np.finfo(float).tiny)
    definite = eigenvalues.min(axis=1) > 1e-12 * scale
    rows = np.flatnonzero(usable)[definite]
    solved = np.linalg.solve(symmetric[definite], errors[rows][..., None])[..., 0]
    result[rows] = np.einsum("ij,ij->i", errors[rows], solved)
    return result


def pose_nees(poses: np.ndarray, pose_covs: np.ndarray, true_poses: np.ndarray) -> np.ndarray:
    """(T,) pose NEES (3 degrees of freedom) of ``poses`` (T, 3) with covariances
    ``pose_covs`` (T, 3, 3) against ``true_poses`` (T, 3) in the same frame."""
    errors = np.asarray(poses, dtype=np.float64) - true_poses
    errors[:, 2] = wrap_angles(errors[:, 2])
    return nees(errors, pose_covs)


def chi2_band(dof: int, samples: int = 1, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided acceptance band of the average of ``samples`` independent chi-square(``dof``)
    variables: ``chi2.ppf((1 -+ confidence) / 2, dof * samples) / samples``."""
    if dof < 1 or samples < 1 or not 0.0 < confidence < 1.0:
        raise EvaluationError(
            f"chi2_band: expected dof >= 1, samples >= 1 and 0 < confidence < 1, got {dof}, "
            f"{samples} and {confidence}"
        )
    # Imported here: scipy.stats takes about a second to import, which every command-line start
    # would pay through this package's import.
    from scipy.stats import chi2

    tail = (1.0 - confidence) / 2.0
    lower, upper = chi2.ppf([tail, 1.0 - tail], dof * samples) / samples
    return float(lower), float(upper)


def average_nees(nees_per_run: np.ndarray, dof: int = 3, confidence: float = 0.95):
    """The Monte Carlo average NEES per step and its band.

    Args:
        nees_per_run: (N, T) NEES of N independent runs (NaN where undefined).

    Returns:
        ``(mean (T,), lower (T,), upper (T,))``: the average over the runs with a defined NEES
        at each step, and the band for that number of runs (NaN where no run has one).
    """
    nees_per_run = np.atleast_2d(np.asarray(nees_per_run, dtype=np.float64))
    counts = np.isfinite(nees_per_run).sum(axis=0)
    with np.errstate(invalid="ignore"):
        mean = np.nansum(nees_per_run, axis=0) / counts
    lower = np.full(counts.shape, np.nan)
    upper = np.full(counts.shape, np.nan)
    for count in np.unique(counts[counts > 0]):
        where = counts == count
        lower[where], upper[where] = chi2_band(dof, int(count), confidence)
    return mean, lower, upper
