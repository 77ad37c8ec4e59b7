"""Closed-form algebra of symmetric 2x2 matrices for the compiled filter steps: every
innovation covariance (S of EKF-SLAM, 3.17; L of FastSLAM, 3.31, 3.40) is 2x2, so its inverse,
determinant and Mahalanobis distance need no LAPACK call. A symmetric S travels as
(S00, S01, S11)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def inverse_2x2(S00, S01, S11):
    """(i00, i01, i11) of S^-1 for a symmetric positive definite 2x2 S."""
    inverse_det = 1.0 / (S00 * S11 - S01 * S01)
    return S11 * inverse_det, -S01 * inverse_det, S00 * inverse_det


@njit(cache=True, inline="always")
def inverse_2x2_log_det(S00, S01, S11):
    """(i00, i01, i11) of S^-1 and log |S| for a symmetric positive definite 2x2 S."""
    det = S00 * S11 - S01 * S01
    inverse_det = 1.0 / det
    return S11 * inverse_det, -S01 * inverse_det, S00 * inverse_det, math.log(det)


@njit(cache=True, inline="always")
def quadratic_form(i00, i01, i11, nu_r, nu_phi):
    """d^2 = nu^T S^-1 nu from the entries of S^-1."""
    return i00 * nu_r * nu_r + 2.0 * i01 * nu_r * nu_phi + i11 * nu_phi * nu_phi
