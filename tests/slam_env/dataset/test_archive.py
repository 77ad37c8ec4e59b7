"""The bytes of a dataset file: deterministic atomic writes, a file that opens without
slam-env, and a clear error for every file that is not a readable dataset archive."""

from __future__ import annotations

import json
import re
import zipfile

import numpy as np
import pytest

from slam_env.dataset import load
from slam_env.errors import DatasetError, DatasetFormatError, OutputPathError
from tests.slam_env.dataset.dataset_helpers import rewrite_archive, small_episode


def test_same_content_gives_the_same_bytes(tmp_path):
    first = small_episode(seed=2).save(tmp_path / "first.npz")
    second = small_episode(seed=2).save(tmp_path / "second.npz")
    assert first.read_bytes() == second.read_bytes()
    third = small_episode(seed=3).save(tmp_path / "third.npz")
    assert first.read_bytes() != third.read_bytes()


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


def test_metadata_that_is_not_json(tmp_path):
    path = tmp_path / "bad.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("metadata.json", b"{not json")
    with pytest.raises(DatasetFormatError, match="not valid JSON"):
        load(path)


def test_missing_file(tmp_path):
    with pytest.raises(DatasetError, match="no such dataset file"):
        load(tmp_path / "absent.npz")


def test_pickled_object_array_is_refused(saved, tmp_path):
    damaged = tmp_path / "damaged.npz"
    objects = np.array([{"evil": 1}] * 6, dtype=object)
    rewrite_archive(saved, damaged, replace={"landmarks/ids.npy": objects})
    with pytest.raises(DatasetFormatError, match="'landmarks/ids' cannot be read"):
        load(damaged)
