"""``estimators.factor_graph``: the marginal covariances read off the information matrix's
structure equal GTSAM's own ``Marginals`` on a smoother's solution."""

from __future__ import annotations

import numpy as np
import pytest

import estimators
from estimators._linalg import block_tridiagonal_inverse_diagonal
from tests.estimators.graph_streams import MATCHED, drive, short_stream

gtsam = pytest.importorskip("gtsam")
factor_graph = pytest.importorskip("estimators.factor_graph")


@pytest.mark.parametrize("steps", [1, 2, 120])
def test_marginal_covariances_are_gtsams(steps):
    smoother = estimators.make("smoother", association="known", **MATCHED)
    drive(smoother, short_stream(120), steps)
    result = smoother.smoothed()
    graph = smoother._graph()
    marginals = gtsam.Marginals(graph, smoother._values)
    keys = [factor_graph.landmark_key(slot) for slot in sorted(smoother._solved_landmarks)]
    assert len(keys) == len(result.landmark_ids) > 0
    graph.remove(0)
    poses = smoother._step + 1
    pose_covs, landmark_covs = factor_graph.marginal_covariances(
        graph, smoother._values, poses, keys
    )
    assert pose_covs.shape == (poses, 3, 3) and not pose_covs[0].any()
    for step in range(1, poses):
        expected = marginals.marginalCovariance(factor_graph.pose_key(step))
        np.testing.assert_allclose(pose_covs[step], expected, rtol=1e-8, atol=1e-14)
    for key, cov in zip(keys, landmark_covs, strict=True):
        np.testing.assert_allclose(cov, marginals.marginalCovariance(key), rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(result.pose_covs, pose_covs, rtol=1e-12, atol=1e-18)


def test_the_block_tridiagonal_inverse_diagonal_is_the_dense_inverses():
    rng = np.random.default_rng(2)
    n, b = 7, 3
    M = rng.standard_normal((n * b, n * b))
    band = np.kron(np.eye(n) + np.eye(n, k=1) + np.eye(n, k=-1), np.ones((b, b)))
    A = (M + M.T) * band
    A += np.diag(np.abs(A).sum(axis=1) + 1.0)  # diagonally dominant: positive definite
    D = np.array([A[i * b : (i + 1) * b, i * b : (i + 1) * b] for i in range(n)])
    E = np.array([A[i * b : (i + 1) * b, (i + 1) * b : (i + 2) * b] for i in range(n - 1)])
    expected = np.linalg.inv(A)
    blocks = block_tridiagonal_inverse_diagonal(D, E)
    for i in range(n):
        np.testing.assert_allclose(blocks[i], expected[i * b : (i + 1) * b, i * b : (i + 1) * b])
