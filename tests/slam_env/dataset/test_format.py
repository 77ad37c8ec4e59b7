"""The Dataset in memory and through load: bit-exact round trips, replay in the env's types,
the attributes of the contract, pickling for worker processes."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pytest

from slam_env import dataset
from slam_env.dataset import FORMAT_VERSION, Dataset, load
from tests.slam_env.dataset.dataset_helpers import assert_same_dataset, small_episode


def test_round_trip_is_bit_exact(tmp_path):
    original = small_episode(steps=9, slots=3, seed=1)
    path = original.save(tmp_path / "a.npz")
    loaded = load(path)
    assert_same_dataset(original, loaded)
    assert len(loaded) == 9
    for (obs_a, info_a), (obs_b, info_b) in zip(original.steps(), loaded.steps(), strict=True):
        for key in obs_a:
            np.testing.assert_array_equal(obs_a[key], obs_b[key])
        for key in info_a:
            np.testing.assert_array_equal(info_a[key], info_b[key])


def test_replay_hands_out_env_types_and_fresh_arrays():
    ds = small_episode(steps=5, slots=2)
    pairs = list(ds.steps())
    assert len(pairs) == len(ds) == 5
    observation, info = pairs[3]
    assert list(observation) == ["odometry", "range", "bearing", "signature", "valid", "head_pan"]
    expected = {"odometry": (3,), "range": (2,), "signature": (2,), "valid": (2,), "head_pan": (1,)}
    for key, shape in expected.items():
        assert observation[key].shape == shape
    assert observation["signature"].dtype == np.int64
    assert observation["valid"].dtype == np.int8
    assert type(info["time"]) is float and type(info["marker"]) is int
    assert info["pose"].shape == (3,) and info["detection_pose"].shape == (2, 3)
    observation["range"][:] = 99.0  # a consumer may scribble on what it is handed
    np.testing.assert_array_equal(ds[3][0]["range"], ds.observations["range"][3])
    assert not ds.observations["range"].flags.writeable
    with pytest.raises(IndexError):
        ds[5]


def test_attributes_follow_the_contract():
    ds = small_episode(steps=4, slots=2, seed=9)
    assert ds.kind == "simulated" and ds.seed == 9 and ds.dt == 0.25
    assert ds.scenario is None
    assert ds.observations["range"].shape == (4, 2)
    assert ds.infos["pose"].shape == (4, 3)
    assert ds.actions.shape == (4, 3) and np.isnan(ds.actions[0]).all()
    assert ds.landmark_ids.shape == (6,) and ds.landmark_positions.shape == (6, 2)
    assert ds.estimator_defaults["ekf"]["association"] == "gated"
    md = ds.metadata
    assert md["format"] == dataset.FORMAT_NAME and md["format_version"] == FORMAT_VERSION
    assert md["counts"]["steps"] == 4
    json.dumps(md, allow_nan=False)
    assert "4 steps" in ds.describe()


def test_loaded_dataset_is_a_dataset(saved):
    assert isinstance(load(saved), Dataset)
    assert "episode.npz" in repr(load(saved))


def test_pickles_for_worker_processes():
    original = small_episode(steps=5, slots=2, seed=6)
    for clone in (pickle.loads(pickle.dumps(original)), copy.deepcopy(original)):
        assert_same_dataset(original, clone)
        assert not clone.infos["pose"].flags.writeable
