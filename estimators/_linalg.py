"""Closed-form algebra of symmetric 2x2 matrices for the compiled filter steps: every
innovation covariance (S of EKF-SLAM, 3.17; L of FastSLAM, 3.31, 3.40) is 2x2, so its inverse,
determinant and Mahalanobis distance need no LAPACK call. A symmetric S travels as a
:class:`Symmetric2x2` of its three distinct entries."""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit


class Symmetric2x2(NamedTuple):
    """The symmetric 2x2 matrix [[s00, s01], [s01, s11]]."""

    s00: float
    s01: float
    s11: float


@njit(cache=True, inline="always")
def inverse_2x2(S):
    """S^-1 (:class:`Symmetric2x2`) of a symmetric positive definite 2x2 S."""
    inverse_det = 1.0 / (S.s00 * S.s11 - S.s01 * S.s01)
    return Symmetric2x2(S.s11 * inverse_det, -S.s01 * inverse_det, S.s00 * inverse_det)


@njit(cache=True, inline="always")
def inverse_2x2_log_det(S):
    """(S^-1, log |S|) of a symmetric positive definite 2x2 S (:class:`Symmetric2x2`)."""
    det = S.s00 * S.s11 - S.s01 * S.s01
    inverse_det = 1.0 / det
    inverse = Symmetric2x2(S.s11 * inverse_det, -S.s01 * inverse_det, S.s00 * inverse_det)
    return inverse, math.log(det)


@njit(cache=True, inline="always")
def quadratic_form(S_inverse, nu_r, nu_phi):
    """d^2 = nu^T S^-1 nu from S^-1 (:class:`Symmetric2x2`)."""
    i00, i01, i11 = S_inverse
    return i00 * nu_r * nu_r + 2.0 * i01 * nu_r * nu_phi + i11 * nu_phi * nu_phi
