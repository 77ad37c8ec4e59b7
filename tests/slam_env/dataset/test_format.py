"""The dataset file: bit-exact round trips, replay types, atomic deterministic writes, and a
clear error for every kind of bad file."""

from __future__ import annotations

import copy
import json
import pickle
import re
import zipfile

import numpy as np
import pytest

from slam_env import dataset
from slam_env.dataset import FORMAT_VERSION, Dataset, load
from slam_env.errors import (
    DatasetError,
    DatasetFormatError,
    DatasetVersionError,
    OutputPathError,
)
from tests.slam_env.dataset.dataset_helpers import (
    assert_same_dataset,
    rewrite_archive,
    small_episode,
)


@pytest.fixture
def saved(tmp_path):
    path = tmp_path / "episode.npz"
    small_episode(steps=7, slots=3, seed=4).save(path)
    return path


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


def test_same_content_gives_the_same_bytes(tmp_path):
    first = small_episode(seed=2).save(tmp_path / "first.npz")
    second = small_episode(seed=2).save(tmp_path / "second.npz")
    assert first.read_bytes() == second.read_bytes()
    third = small_episode(seed=3).save(tmp_path / "third.npz")
    assert first.read_bytes() != third.read_bytes()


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


def test_file_opens_without_slam_env(saved):
    with np.load(saved) as archive:
        metadata = json.loads(archive["metadata.json"])
        ranges = archive["observations/range"]
        valid = archive["observations/valid"]
    assert metadata["counts"]["steps"] == ranges.shape[0] == 7
    assert ranges.dtype == np.float64 and valid.dtype == np.int8
    with zipfile.ZipFile(saved) as archive:  # even without numpy
        assert json.loads(archive.read("metadata.json"))["format"] == "slam-env-dataset"


def test_interrupted_write_leaves_no_file(tmp_path, monkeypatch):
    target = tmp_path / "out.npz"
    write_array = np.lib.format.write_array
    calls = []

    def failing(stream, array, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            stream.write(b"half an array")
            raise KeyboardInterrupt
        write_array(stream, array, **kwargs)

    monkeypatch.setattr(np.lib.format, "write_array", failing)
    with pytest.raises(KeyboardInterrupt):
        small_episode().save(target)
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(np.lib.format, "write_array", write_array)
    small_episode(seed=1).save(target)
    before = target.read_bytes()
    monkeypatch.setattr(np.lib.format, "write_array", failing)
    calls.clear()
    with pytest.raises(KeyboardInterrupt):
        small_episode(seed=2).save(target)
    assert target.read_bytes() == before
    assert list(tmp_path.iterdir()) == [target]


def test_saving_onto_a_directory_fails_clearly_and_leaves_nothing(tmp_path):
    with pytest.raises(OutputPathError, match=f"{tmp_path}: is a directory"):
        small_episode().save(tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.05])
def test_truncated_file(saved, keep):
    data = saved.read_bytes()
    saved.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(DatasetFormatError, match="truncated or corrupted") as caught:
        load(saved)
    assert str(saved) in str(caught.value)


def test_corrupted_array_data(saved):
    with zipfile.ZipFile(saved) as archive:
        info = archive.getinfo("observations/range.npy")
    data = bytearray(saved.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    data[start + info.compress_size // 2] ^= 0xFF
    saved.write_bytes(bytes(data))
    with pytest.raises(DatasetFormatError, match="corrupted") as caught:
        load(saved)
    assert str(saved) in str(caught.value) and "observations/range" in str(caught.value)


@pytest.mark.parametrize("version", [FORMAT_VERSION + 1, 99, 0])
def test_unknown_version(saved, tmp_path, version):
    future = tmp_path / "future.npz"
    rewrite_archive(saved, future, metadata=lambda md: md.update(format_version=version))
    with pytest.raises(DatasetVersionError, match=f"version {version}") as caught:
        load(future)
    assert str(future) in str(caught.value)


def test_not_an_archive(tmp_path):
    path = tmp_path / "notes.npz"
    path.write_bytes(b"\x00\x01binary junk")
    with pytest.raises(DatasetFormatError, match=re.escape("not an .npz")) as caught:
        load(path)
    assert str(path) in str(caught.value) and "slam-env import" not in str(caught.value)


def test_a_text_log_is_pointed_at_the_importers(tmp_path):
    path = tmp_path / "dlog.dat"
    path.write_text("obs: 1 0 0 0 0\nmark\n")
    with pytest.raises(DatasetFormatError, match=re.escape("not an .npz")) as caught:
        load(path)
    message = str(caught.value)
    assert str(path) in message
    assert "slam-env import gutmann" in message and "slam-env import mrclam" in message


def test_empty_file_and_directory(tmp_path):
    path = tmp_path / "empty.npz"
    path.touch()
    with pytest.raises(DatasetFormatError, match="is empty"):
        load(path)
    with pytest.raises(DatasetError, match="is a directory") as caught:
        load(tmp_path)
    assert str(tmp_path) in str(caught.value) and "slam-env import mrclam" in str(caught.value)


def test_a_single_npy_array(tmp_path):
    path = tmp_path / "array.npy"
    np.save(path, np.arange(3))
    with pytest.raises(DatasetFormatError, match=re.escape("single .npy array")):
        load(path)


def test_an_npz_that_is_not_ours(tmp_path):
    path = tmp_path / "plain.npz"
    np.savez(path, poses=np.zeros((3, 3)))
    with pytest.raises(DatasetFormatError, match=re.escape("no 'metadata.json'")) as caught:
        load(path)
    assert str(path) in str(caught.value) and "poses" in str(caught.value)


def test_someone_elses_metadata(saved, tmp_path):
    other = tmp_path / "other.npz"
    rewrite_archive(saved, other, metadata=lambda md: md.update(format="minari"))
    with pytest.raises(DatasetFormatError, match="not a slam-env dataset"):
        load(other)


def test_metadata_that_is_not_json(tmp_path):
    path = tmp_path / "bad.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("metadata.json", b"{not json")
    with pytest.raises(DatasetFormatError, match="not valid JSON"):
        load(path)


def test_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="no such dataset file"):
        load(tmp_path / "absent.npz")


def test_missing_array(saved, tmp_path):
    damaged = tmp_path / "damaged.npz"
    rewrite_archive(saved, damaged, drop={"observations/range.npy"})
    with pytest.raises(DatasetFormatError, match=r"missing array 'observations/range'.*\(7, 3\)"):
        load(damaged)


def test_ill_shaped_array(saved, tmp_path):
    damaged = tmp_path / "damaged.npz"

    def relabel(md):
        md["arrays"]["observations/range"]["shape"] = [7, 2]

    rewrite_archive(
        saved,
        damaged,
        metadata=relabel,
        replace={"observations/range.npy": np.zeros((7, 2))},
    )
    with pytest.raises(
        DatasetFormatError, match=r"'observations/range'.*\(7, 2\).*\(T, K\) = \(7, 3\)"
    ):
        load(damaged)


def test_array_disagreeing_with_the_inventory(saved, tmp_path):
    damaged = tmp_path / "damaged.npz"
    rewrite_archive(saved, damaged, replace={"infos/pose.npy": np.zeros((7, 3), np.float32)})
    with pytest.raises(DatasetFormatError, match=r"'infos/pose'.*metadata lists"):
        load(damaged)


def test_pickled_object_array_is_refused(saved, tmp_path):
    damaged = tmp_path / "damaged.npz"
    objects = np.array([{"evil": 1}] * 6, dtype=object)
    rewrite_archive(saved, damaged, replace={"landmarks/ids.npy": objects})
    with pytest.raises(DatasetFormatError, match="'landmarks/ids' cannot be read"):
        load(damaged)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"observations": "range", "dtype": np.float32}, r"'observations/range'.*float32"),
        ({"observations": "valid", "value": 2}, "other than 0 and 1"),
        ({"observations": "signature", "value": -5}, "signature and true_signature -1"),
        ({"observations": "odometry", "value": np.nan}, "odometry"),
        ({"infos": "time", "value": np.nan}, "infos/time"),
    ],
)
def test_construction_validates_the_contract(change, message):
    base = small_episode(steps=5, slots=2)
    group = "observations" if "observations" in change else "infos"
    key = change[group]
    arrays = {k: np.array(v) for k, v in getattr(base, group).items()}
    if "dtype" in change:
        arrays[key] = arrays[key].astype(change["dtype"])
    else:
        arrays[key][1:] = change["value"]
    with pytest.raises(DatasetFormatError, match=message):
        small_episode(steps=5, slots=2, **{group: arrays})


def test_metadata_must_be_json(tmp_path):
    with pytest.raises(DatasetError, match="JSON"):
        small_episode(source={"value": float("nan")})


def test_construction_rejects_unknown_kind():
    with pytest.raises(DatasetFormatError, match="'kind'"):
        small_episode(kind="video")


def test_loaded_dataset_is_a_dataset(saved):
    assert isinstance(load(saved), Dataset)
    assert "episode.npz" in repr(load(saved))


def test_pickles_for_worker_processes():
    original = small_episode(steps=5, slots=2, seed=6)
    for clone in (pickle.loads(pickle.dumps(original)), copy.deepcopy(original)):
        assert_same_dataset(original, clone)
        assert not clone.infos["pose"].flags.writeable
