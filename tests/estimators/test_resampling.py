"""Resampling schemes: unbiased (expected copies = M w), deterministic under a seed, and
N_eff (5.5)."""

from __future__ import annotations

import numpy as np
import pytest

from estimators.resampling import SCHEMES, effective_sample_size

WEIGHTS = np.random.default_rng(7).dirichlet(np.full(12, 0.7))


@pytest.mark.parametrize("name", sorted(SCHEMES))
def test_scheme_is_unbiased(name):
    scheme = SCHEMES[name]
    m = WEIGHTS.size
    rng = np.random.default_rng(1)
    draws = 3000
    copies = np.zeros(m)
    for _ in range(draws):
        index = scheme(WEIGHTS, rng)
        assert index.shape == (m,) and index.dtype == np.int64
        assert index.min() >= 0 and index.max() < m
        copies += np.bincount(index, minlength=m)
    expected = m * WEIGHTS
    # multinomial standard error bounds every scheme's (the others have lower variance)
    standard_error = np.sqrt(m * WEIGHTS * (1 - WEIGHTS) / draws)
    assert np.all(np.abs(copies / draws - expected) <= 5 * standard_error + 1e-9)


@pytest.mark.parametrize("name", sorted(SCHEMES))
def test_scheme_is_deterministic_under_a_seed(name):
    scheme = SCHEMES[name]
    first = scheme(WEIGHTS, np.random.default_rng(42))
    again = scheme(WEIGHTS, np.random.default_rng(42))
    other = [scheme(WEIGHTS, np.random.default_rng(seed)) for seed in range(43, 53)]
    assert np.array_equal(first, again)
    assert any(not np.array_equal(first, index) for index in other)


@pytest.mark.parametrize("name", sorted(SCHEMES))
def test_scheme_handles_degenerate_weights(name):
    weights = np.zeros(9)
    weights[4] = 1.0
    assert SCHEMES[name](weights, np.random.default_rng(0)).tolist() == [4] * 9
    uniform = np.full(9, 1 / 9)
    index = SCHEMES[name](uniform, np.random.default_rng(0))
    assert index.shape == (9,)
    if name != "multinomial":  # low-variance schemes keep every particle of equal weights
        assert sorted(index.tolist()) == list(range(9))


@pytest.mark.parametrize("seed", range(5))
def test_low_variance_schemes_stay_near_the_expected_copies(seed):
    """Systematic copies floor(M w) or ceil(M w) of each particle; stratified, with one draw
    per stratum, within 2 of M w; residual at least floor(M w)."""
    m = WEIGHTS.size
    expected = m * WEIGHTS
    copies = {
        name: np.bincount(SCHEMES[name](WEIGHTS, np.random.default_rng(seed)), minlength=m)
        for name in ("stratified", "systematic", "residual")
    }
    assert np.all(np.abs(copies["systematic"] - expected) < 1.0)
    assert np.all(np.abs(copies["stratified"] - expected) < 2.0)
    assert np.all(copies["residual"] >= np.floor(expected))


def test_effective_sample_size():
    assert effective_sample_size(np.full(50, 1 / 50)) == pytest.approx(50)
    assert effective_sample_size(np.array([1.0, 0.0, 0.0])) == pytest.approx(1)
    assert effective_sample_size(WEIGHTS) == pytest.approx(1 / np.sum(WEIGHTS**2))
