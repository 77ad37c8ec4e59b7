"""An independent composition of planar motions for the tests that check the simulator's and
the odometers' motion against one written from the definition."""

from __future__ import annotations

import numpy as np


def compose(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(N, 3) motion ``first`` followed by ``second`` (N, 3), both in their start frames."""
    cos, sin = np.cos(first[:, 2]), np.sin(first[:, 2])
    return np.stack(
        [
            first[:, 0] + cos * second[:, 0] - sin * second[:, 1],
            first[:, 1] + sin * second[:, 0] + cos * second[:, 1],
            first[:, 2] + second[:, 2],
        ],
        axis=1,
    )
