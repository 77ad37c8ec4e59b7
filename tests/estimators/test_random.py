"""The particle kernels' counter-based random streams (``estimators._random``): the normals'
distribution by goodness-of-fit tests at fixed keys (deterministic, so never flaky), the
ziggurat's construction, and the determinism that makes the parallel kernels repeat the
serial ones bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import stats

from estimators import _random

KEY = np.uint64(0x243F6A8885A308D3)


@njit(cache=True)
def uniforms(key, m, count):
    out = np.empty((m, count))
    for k in range(m):
        counter = _random.stream_start(k)
        for i in range(count):
            out[k, i], counter = _random.uniform(key, counter)
    return out


@pytest.fixture(scope="module")
def normals() -> np.ndarray:
    return _random.standard_normals(KEY, 100_000, 3)


def test_ziggurat_layers_have_equal_area():
    """Layer i >= 1 is the rectangle [0, x_i] x [f(x_i), f(x_(i-1))] with x_i = w_i 2^52;
    all have area V, the top one closes at f = 1, and k_i / 2^52 = x_(i-1) / x_i."""
    edges = _random.ZIGGURAT_W * 2.0**_random.ABSCISSA_BITS
    heights = _random.ZIGGURAT_F
    areas = edges[1:] * (heights[:-1] - heights[1:])
    assert np.allclose(areas, _random.V, rtol=1e-10, atol=0)
    assert heights[0] == 1.0 and edges[-1] == _random.R
    ratios = _random.ZIGGURAT_K[2:] / 2.0**_random.ABSCISSA_BITS
    assert np.allclose(ratios, edges[1:-1] / edges[2:], rtol=1e-12)
    # the base layer: the rectangle R f(R) plus the tail, sampled as one of width V / f(R)
    tail = math.sqrt(math.pi / 2) * math.erfc(_random.R / math.sqrt(2))
    assert _random.V == pytest.approx(_random.R * heights[-1] + tail, rel=1e-14)


def test_normals_are_standard_normal(normals):
    x = normals.ravel()
    n = x.size
    assert abs(x.mean()) < 5 / math.sqrt(n)
    assert abs(x.var() - 1.0) < 5 * math.sqrt(2 / n)
    assert abs(stats.skew(x)) < 5 * math.sqrt(6 / n)
    assert abs(stats.kurtosis(x)) < 5 * math.sqrt(24 / n)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    edges = np.linspace(-4.0, 4.0, 65)
    counts = np.histogram(x, edges)[0]
    expected = n * np.diff(stats.norm.cdf(edges))
    chi_square = np.sum((counts - expected) ** 2 / expected)
    assert stats.chi2.sf(chi_square, edges.size - 2) > 1e-3


def test_the_tails_beyond_the_base_layer(normals):
    """The 0.026% of draws beyond R come from the tail algorithm, on both sides alike."""
    x = normals.ravel()
    for side in (x > _random.R, x < -_random.R):
        expected = x.size * stats.norm.sf(_random.R)
        assert abs(side.sum() - expected) < 5 * math.sqrt(expected)
    assert np.abs(x).max() < 7.0


def test_uniforms_are_uniform_on_the_unit_interval():
    u = uniforms(KEY, 50_000, 2).ravel()
    assert u.min() >= 0.0 and u.max() < 1.0
    assert stats.kstest(u, "uniform").pvalue > 1e-3


def test_draws_are_uncorrelated_within_and_across_particles(normals):
    n = normals.shape[0]
    bound = 5 / math.sqrt(n)
    within = np.corrcoef(normals.T)[np.triu_indices(3, 1)]
    across = np.corrcoef(normals[:-1, 0], normals[1:, 0])[0, 1]
    assert np.all(np.abs(within) < bound) and abs(across) < bound


def test_a_particles_stream_depends_on_the_key_and_its_index_only():
    """Whatever the number of particles (or the block a thread runs), particle k draws the
    same numbers; another key draws others."""
    few = _random.standard_normals(KEY, 10, 4)
    many = _random.standard_normals(KEY, 1000, 4)
    assert np.array_equal(few, many[:10])
    assert np.array_equal(few, _random.standard_normals(KEY, 10, 4))
    other = _random.standard_normals(KEY + np.uint64(1), 10, 4)
    assert not np.any(few == other)
    assert len(np.unique(many)) == many.size
