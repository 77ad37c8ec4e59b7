"""SE(2) Umeyama alignment."""

import numpy as np
import pytest

from slam_env.errors import EvaluationError
from slam_env.evaluation import umeyama_se2
from slam_env.se2 import apply_to_positions


def test_umeyama_recovers_a_known_se2_transform():
    rng = np.random.default_rng(0)
    points = rng.uniform(-2, 2, (30, 2))
    transform = np.array([0.7, -1.2, 2.5])
    moved = apply_to_positions(transform, points) + rng.normal(0, 1e-9, points.shape)
    np.testing.assert_allclose(umeyama_se2(points, moved), transform, atol=1e-8)
    with pytest.raises(EvaluationError, match="at least 2 points"):
        umeyama_se2(points[:1], moved[:1])
