"""Counter-based random numbers for the compiled particle kernels.

Every step a filter draws one 64-bit ``key`` from its own ``numpy.random.Generator``; particle
k then reads its random words from its own stretch of the SplitMix64 sequence seeded with that
key (Steele, Lea & Flood 2014): word i of particle k is the generator's output at position
k 2^32 + i, w = mix(key + (k 2^32 + i + 1) gamma). What a particle draws thus depends on
(key, k, i) alone, not on which thread runs it or in what order, so the kernels give the same
bits on any number of threads, and a seeded filter repeats itself exactly. Drawing inside the
(parallel) kernels also spares filling an (M, 3) buffer of normals in numpy on one thread.

Standard normals come from the words by the ziggurat method (Marsaglia & Tsang 2000) with
256 layers, taking the layer, the sign and the 52-bit abscissa from disjoint bits of one word
(Doornik 2005), as numpy does: one word, a multiplication and a comparison for 99% of draws.

A stream is a ``(key, counter)`` pair of uint64; every draw returns the value and the counter
of the next one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# SplitMix64: the Weyl increment (2^64 / golden ratio) and the output mixer's constants
GAMMA = np.uint64(0x9E3779B97F4A7C15)
MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
MIX_2 = np.uint64(0x94D049BB133111EB)
STREAM_SHIFT = np.uint64(32)  # room for 2^32 words per particle and step
ONE = np.uint64(1)
TO_UNIT = 2.0**-53  # a 53-bit integer to [0, 1)

# the ziggurat of 256 layers of equal area V under f(x) = exp(-x^2 / 2) (Marsaglia & Tsang
# 2000); the base layer is the rectangle R f(R) plus the tail beyond R
LAYERS = 256
R = 3.6541528853610088
V = R * math.exp(-0.5 * R * R) + math.sqrt(0.5 * math.pi) * math.erfc(R / math.sqrt(2.0))
ABSCISSA_BITS = 52
ABSCISSA_MASK = np.int64((1 << ABSCISSA_BITS) - 1)


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k, w, f) (256,) each: a draw in layer i is x = j w[i] for a 52-bit integer j, inside
    the part of the layer under the curve when j < k[i]; f[i] = f(x_i) at the layer's right
    edge x_i (x_255 = R, decreasing upwards)."""
    scale = float(2**ABSCISSA_BITS)
    k = np.zeros(LAYERS, dtype=np.int64)
    w = np.zeros(LAYERS)
    f = np.zeros(LAYERS)
    edge = R
    q = V / math.exp(-0.5 * R * R)  # the base layer as a rectangle of width q
    k[0] = int((R / q) * scale)
    w[0] = q / scale
    w[LAYERS - 1] = R / scale
    f[0] = 1.0
    f[LAYERS - 1] = math.exp(-0.5 * R * R)
    for i in range(LAYERS - 2, 0, -1):
        inner = math.sqrt(-2.0 * math.log(V / edge + math.exp(-0.5 * edge * edge)))
        k[i + 1] = int((inner / edge) * scale)
        edge = inner
        f[i] = math.exp(-0.5 * edge * edge)
        w[i] = edge / scale
    return k, w, f


ZIGGURAT_K, ZIGGURAT_W, ZIGGURAT_F = _ziggurat_tables()


@njit(cache=True, inline="always")
def stream_start(k):
    """The counter of particle k's first word."""
    return np.uint64(k) << STREAM_SHIFT


@njit(cache=True, inline="always")
def random_word(key, counter):
    """(w, next counter): the SplitMix64 output, a uniform uint64, at ``counter``."""
    z = key + (counter + ONE) * GAMMA
    z = (z ^ (z >> np.uint64(30))) * MIX_1
    z = (z ^ (z >> np.uint64(27))) * MIX_2
    return z ^ (z >> np.uint64(31)), counter + ONE


@njit(cache=True, inline="always")
def uniform(key, counter):
    """(u, next counter): u uniform in [0, 1), 53 random bits."""
    word, counter = random_word(key, counter)
    return np.float64(word >> np.uint64(11)) * TO_UNIT, counter


@njit(cache=True)
def _normal_tail(key, counter, sign):
    """(x, next counter): x from the normal's tail beyond R on the side of ``sign`` (+-1)
    (Marsaglia 1964)."""
    while True:
        u, counter = uniform(key, counter)
        v, counter = uniform(key, counter)
        x = -math.log1p(-u) / R
        y = -math.log1p(-v)
        if y + y > x * x:
            return sign * (R + x), counter


@njit(cache=True, inline="always")
def standard_normal(key, counter):
    """(x, next counter): x ~ N(0, 1) by the ziggurat (module docstring)."""
    while True:
        word, counter = random_word(key, counter)
        layer = np.intp(word & np.uint64(LAYERS - 1))
        sign = 1.0 - 2.0 * np.float64((word >> np.uint64(8)) & ONE)  # no branch to mispredict
        j = np.int64(word >> np.uint64(9)) & ABSCISSA_MASK
        x = np.float64(j) * ZIGGURAT_W[layer]
        if j < ZIGGURAT_K[layer]:
            return sign * x, counter  # inside the rectangle under the curve
        if layer == 0:
            return _normal_tail(key, counter, sign)
        u, counter = uniform(key, counter)
        low, high = ZIGGURAT_F[layer], ZIGGURAT_F[layer - 1]
        if low + u * (high - low) < math.exp(-0.5 * x * x):
            return sign * x, counter  # in the wedge, under the curve


@njit(cache=True)
def standard_normals(key, m, count):
    """(m, count) standard normals, row k from particle k's stream (for tests and users)."""
    out = np.empty((m, count))
    for k in range(m):
        counter = stream_start(k)
        for i in range(count):
            out[k, i], counter = standard_normal(key, counter)
    return out
