"""The classes of observation rays against an independent reading of the signatures."""

from __future__ import annotations

import numpy as np

from slam_env.rays import RAY_CLASSES, RAY_COLORS, ray_classes, ray_codes, ray_palette


def test_each_class_from_reported_and_true_signatures():
    reported = np.array([3, 3, -1, 4, 2, -1, 5])
    true = np.array([3, 1, 3, -1, -2, -2, -1])
    expected = [
        "correct",
        "misidentified",
        "unidentified",
        "unverified",
        "clutter",  # a false detection is clutter whatever it reported
        "clutter",
        "unverified",
    ]
    assert ray_classes(reported, true).tolist() == expected
    assert [RAY_CLASSES[code] for code in ray_codes(reported, true)] == expected


def test_the_palette_follows_the_codes():
    palette = ray_palette()
    assert palette.shape == (len(RAY_CLASSES), 3) and palette.dtype == np.uint8
    for code, name in enumerate(RAY_CLASSES):
        assert tuple(palette[code]) == RAY_COLORS[name]
    assert len(set(RAY_COLORS.values())) == len(RAY_CLASSES)
