"""The rules of a dataset, checked on every read and every construction: format and version,
the array inventory, the env contract's shapes and values, JSON metadata."""

from __future__ import annotations

import numpy as np
import pytest

from slam_env.dataset import FORMAT_VERSION, load
from slam_env.errors import DatasetError, DatasetFormatError, DatasetVersionError
from tests.slam_env.dataset.dataset_helpers import rewrite_archive, small_episode


@pytest.mark.parametrize("version", [FORMAT_VERSION + 1, 99, 0])
def test_unknown_version(saved, tmp_path, version):
    future = tmp_path / "future.npz"
    rewrite_archive(saved, future, metadata=lambda md: md.update(format_version=version))
    with pytest.raises(DatasetVersionError, match=f"version {version}") as caught:
        load(future)
    assert str(future) in str(caught.value)


def test_someone_elses_metadata(saved, tmp_path):
    other = tmp_path / "other.npz"
    rewrite_archive(saved, other, metadata=lambda md: md.update(format="minari"))
    with pytest.raises(DatasetFormatError, match="not a slam-env dataset"):
        load(other)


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
