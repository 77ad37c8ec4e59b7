"""Fixtures of the dataset tests."""

from __future__ import annotations

import pytest

from tests.slam_env.dataset.dataset_helpers import small_episode


@pytest.fixture
def saved(tmp_path):
    """The path of a saved small episode: 7 pairs, 3 detection slots."""
    path = tmp_path / "episode.npz"
    small_episode(steps=7, slots=3, seed=4).save(path)
    return path
