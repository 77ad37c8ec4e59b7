"""Compiled algebra: closed-form symmetric 2x2 matrices for the filter steps (every
innovation covariance, S of EKF-SLAM, 3.17, L of FastSLAM, 3.31, 3.40, is 2x2, so its inverse,
determinant and Mahalanobis distance need no LAPACK call; a symmetric S travels as a
:class:`Symmetric2x2` of its three distinct entries), and the diagonal blocks of the inverse of
a block-tridiagonal matrix, the factor graphs' pose marginals."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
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


@njit(cache=True)
def block_tridiagonal_inverse_diagonal(D, E):
    """The diagonal blocks (n, b, b) of A^-1 for the symmetric positive definite
    block-tridiagonal A with diagonal blocks ``D`` (n, b, b) and blocks ``E`` (n - 1, b, b),
    E_i = A[i, i + 1]: (F_i + G_i - D_i)^-1 with the Schur complements of the blocks before,
    F_i = D_i - E_{i-1}^T F_{i-1}^-1 E_{i-1}, and after, G_i = D_i - E_i G_{i+1}^-1 E_i^T."""
    n = D.shape[0]
    F = np.empty_like(D)
    G = np.empty_like(D)
    F[0] = D[0]
    for i in range(1, n):
        F[i] = D[i] - E[i - 1].T @ np.linalg.solve(F[i - 1], E[i - 1])
    G[n - 1] = D[n - 1]
    for i in range(n - 2, -1, -1):
        G[i] = D[i] - E[i] @ np.linalg.solve(G[i + 1], E[i].T)
    inverse = np.empty_like(D)
    for i in range(n):
        inverse[i] = np.linalg.inv(F[i] + G[i] - D[i])
    return inverse
