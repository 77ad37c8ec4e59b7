"""The rules of a dataset, checked on every read and every construction: format and version,
the array inventory, the env contract's shapes and values, JSON metadata."""

from __future__ import annotations

import numpy as np
import pytest

from slam_env.dataset import FORMAT_VERSION, load
from slam_env.errors import (
    DatasetError,
    DatasetFormatError,
    DatasetVersionError,
    ResourceLimitError,
)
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


def _occupied_slot(path) -> tuple[int, int]:
    valid = load(path).observations["valid"]
    step, slot = np.argwhere(valid == 1)[0]
    return int(step), int(slot)


@pytest.mark.parametrize("bearing", [100.0, -np.pi, 3.2])
def test_a_bearing_outside_minus_pi_pi_is_refused_on_reading(saved, tmp_path, bearing):
    step, slot = _occupied_slot(saved)
    bearings = np.array(load(saved).observations["bearing"])
    bearings[step, slot] = bearing
    damaged = tmp_path / "damaged.npz"
    rewrite_archive(saved, damaged, replace={"observations/bearing.npy": bearings})
    with pytest.raises(DatasetFormatError) as caught:
        load(damaged)
    assert str(caught.value) == (
        f"{damaged}: array 'observations/bearing' holds {bearing!r} rad at step {step}, slot "
        f"{slot}; bearings are wrapped to (-pi, pi]"
    )
    bearings[step, slot] = np.pi  # the upper end is in
    rewrite_archive(saved, damaged, replace={"observations/bearing.npy": bearings})
    assert load(damaged).observations["bearing"][step, slot] == np.pi


@pytest.mark.parametrize("array", ["observations/signature", "infos/true_signature"])
def test_a_signature_that_is_no_landmark_id_is_refused_on_reading(saved, tmp_path, array):
    step, slot = _occupied_slot(saved)
    group, key = array.split("/")
    signatures = np.array(getattr(load(saved), group)[key])
    signatures[step, slot] = 17
    damaged = tmp_path / "damaged.npz"
    rewrite_archive(saved, damaged, replace={f"{array}.npy": signatures})
    with pytest.raises(DatasetFormatError) as caught:
        load(damaged)
    clutter = " nor -2 (clutter)" if group == "infos" else ""
    assert str(caught.value) == (
        f"{damaged}: array '{array}' holds 17 at step {step}, slot {slot}, which is no landmark "
        f"id of the file (0, 1, 2, 3, 4, 5) nor -1 (unidentified){clutter}"
    )
    signatures[step, slot] = -1
    rewrite_archive(saved, damaged, replace={f"{array}.npy": signatures})
    assert load(damaged).landmark_ids.tolist() == [0, 1, 2, 3, 4, 5]
    # A false detection (the clutter model) really saw no landmark: -2, in the truth only.
    signatures[step, slot] = -2
    rewrite_archive(saved, damaged, replace={f"{array}.npy": signatures})
    if group == "infos":
        assert load(damaged).infos["true_signature"][step, slot] == -2
    else:
        with pytest.raises(DatasetFormatError, match="holds -2"):
            load(damaged)


def test_a_dataset_too_large_for_the_memory_budget_is_refused_before_its_arrays(saved, monkeypatch):
    monkeypatch.setenv("SLAM_ENV_MEMORY_LIMIT", "1K")
    with pytest.raises(ResourceLimitError, match=rf"^reading {saved} \(.* of arrays unc"):
        load(saved)


def test_dropped_detections_in_the_metadata_agree_with_the_info(saved, tmp_path):
    base = small_episode(steps=5, slots=2)
    infos = {**base.infos, "dropped_detections": np.array([0, 2, 0, 1, 0])}
    assert small_episode(steps=5, slots=2, infos=infos).dropped_detections == 3
    assert base.dropped_detections is None
    damaged = tmp_path / "damaged.npz"
    small_episode(steps=5, slots=2, infos=infos).save(tmp_path / "counted.npz")

    def miscount(md):
        md["counts"]["dropped_detections"] = 4

    rewrite_archive(tmp_path / "counted.npz", damaged, metadata=miscount)
    with pytest.raises(DatasetFormatError, match=r"counts 4 dropped detections, .* sums to 3"):
        load(damaged)


@pytest.mark.parametrize(
    ("variance", "message"),
    [
        (np.full((5, 3), 1e-4), None),
        (np.full((5, 3), -1e-4), "not finite and >= 0"),
        (np.full((5, 2), 1e-4), r"\(T, 3\)"),
    ],
)
def test_the_optional_odometry_uncertainty_is_checked_where_present(variance, message):
    base = small_episode(steps=5, slots=2)
    observations = {**base.observations, "odometry_extra_variance": variance}
    if message is None:
        ds = small_episode(steps=5, slots=2, observations=observations)
        assert ds[1][0]["odometry_extra_variance"].shape == (3,)
        return
    with pytest.raises(DatasetFormatError, match=message):
        small_episode(steps=5, slots=2, observations=observations)
