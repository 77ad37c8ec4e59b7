"""Resampling schemes of particle filters (thesis 3.23, 5.1.3) and the effective number of
particles (5.5).

Every scheme maps normalised weights w (M,) and a ``numpy.random.Generator`` to the indices
(M,) int64 of the particles to copy, is unbiased (particle k is copied M w[k] times in
expectation) and deterministic given the generator's state. Stratified, systematic and residual
resampling have lower variance than multinomial resampling (Douc, Cappe & Moulines 2005).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Scheme = Callable[[np.ndarray, np.random.Generator], np.ndarray]


def effective_sample_size(weights: np.ndarray) -> float:
    """N_eff = 1 / sum_k (w^[k])^2 (5.5) of normalised weights (M,)."""
    return float(1.0 / np.dot(weights, weights))


def _select(weights: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The index of the cumulative-weight interval holding each position in [0, 1)."""
    cumulative = np.cumsum(weights)
    cumulative[-1] = 1.0  # rounding must not push a position past the last particle
    return np.searchsorted(cumulative, positions, side="right").astype(np.int64)


def multinomial(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """M independent draws with probabilities w (M,): indices (M,)."""
    return np.sort(_select(weights, rng.random(weights.shape[0])))


def stratified(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One draw in each stratum [k/M, (k+1)/M), independently: indices (M,)."""
    m = weights.shape[0]
    return _select(weights, (np.arange(m) + rng.random(m)) / m)


def systematic(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One uniform offset shared by all strata: positions (k + U)/M: indices (M,)."""
    m = weights.shape[0]
    return _select(weights, (np.arange(m) + rng.random()) / m)


def residual(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """floor(M w[k]) deterministic copies of each particle, the remaining R = M - sum floor(M w)
    drawn multinomially from the residual weights M w - floor(M w): indices (M,)."""
    m = weights.shape[0]
    scaled = m * weights
    copies = np.floor(scaled).astype(np.int64)
    deterministic = np.repeat(np.arange(m, dtype=np.int64), copies)
    remaining = m - deterministic.shape[0]
    if remaining == 0:
        return deterministic
    remainder = scaled - copies
    drawn = _select(remainder / remainder.sum(), rng.random(remaining))
    return np.sort(np.concatenate([deterministic, drawn]))


SCHEMES: dict[str, Scheme] = {
    "stratified": stratified,
    "systematic": systematic,
    "multinomial": multinomial,
    "residual": residual,
}
