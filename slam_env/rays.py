"""The classes of an observation ray, by what the sensor reported against the truth, and their
colours: the one classification the Rerun viewer (``slam_env.viz``) and the ``rgb_array``
picture (``slam_env.render``) both draw. Needs numpy only.
"""

from __future__ import annotations

import numpy as np

from slam_env.sensing_errors import CLUTTER_SIGNATURE

RAY_CLASSES = ("unidentified", "unverified", "correct", "misidentified", "clutter")
"""The classes of an observation ray, in the order of their codes (:func:`ray_codes`)."""

RAY_COLORS: dict[str, tuple[int, int, int]] = {
    "correct": (100, 200, 100),
    "misidentified": (255, 0, 0),
    "unidentified": (150, 150, 150),
    "unverified": (190, 150, 0),
    "clutter": (170, 90, 220),
}
"""8-bit RGB of each class: the reported signature equals the true one (light green), differs
from it (red), is -1 (grey), the truth is unknown, as in real logs (ochre), or there is no
landmark at all, a false detection of the clutter model (violet)."""


def ray_codes(signatures: np.ndarray, true_signatures: np.ndarray) -> np.ndarray:
    """Indices into :data:`RAY_CLASSES` of detections with reported and true signatures of the
    same shape; a true signature of -1 on a detection means the truth is unknown, -2
    (``CLUTTER_SIGNATURE``) that it is a false detection, whatever it reported."""
    conditions = [
        true_signatures == CLUTTER_SIGNATURE,
        signatures < 0,
        true_signatures < 0,
        signatures == true_signatures,
    ]
    return np.select(conditions, [4, 0, 1, 2], 3)


def ray_classes(signatures: np.ndarray, true_signatures: np.ndarray) -> np.ndarray:
    """Class names (:data:`RAY_CLASSES`, the keys of :data:`RAY_COLORS`) of detections, see
    :func:`ray_codes`."""
    return np.array(RAY_CLASSES)[ray_codes(signatures, true_signatures)]


def ray_palette() -> np.ndarray:
    """(5, 3) uint8 the colours of :data:`RAY_CLASSES` in code order."""
    return np.array([RAY_COLORS[name] for name in RAY_CLASSES], dtype=np.uint8)
