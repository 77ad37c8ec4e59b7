"""What the importers share: the step-length check, detection slots, and the assembly of a
log into a dataset under the real-data convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slam_env.dataset.importers.common import DetectionSlots, assemble_dataset, check_step_length
from slam_env.errors import DatasetError


def test_step_length_is_a_positive_finite_number_of_seconds():
    assert check_step_length(2) == 2.0 and type(check_step_length(2)) is float
    for bad in (0, -0.1, math.inf, math.nan, True, "0.1", None):
        with pytest.raises(DatasetError, match="max_gap: expected a positive number of seconds"):
            check_step_length(bad, "max_gap")


def test_detections_in_order_fill_the_first_slots_of_their_step():
    slots = DetectionSlots.in_order([0, 2, 1, 0])
    assert (slots.steps, slots.width) == (4, 2)
    np.testing.assert_array_equal(slots.step, [1, 1, 2])
    np.testing.assert_array_equal(slots.slot, [0, 1, 0])
    spread = slots.spread([10, 11, 12], -1, np.int64)
    assert spread.dtype == np.int64
    np.testing.assert_array_equal(spread, [[-1, -1], [10, 11], [12, -1], [-1, -1]])
    poses = slots.spread(np.ones((3, 3)))
    assert poses.shape == (4, 2, 3) and poses.sum() == 9 and poses[0].sum() == 0
    assert DetectionSlots.in_order([0, 0]).width == 0


def test_a_log_is_assembled_with_measured_signatures_and_wrapped_bearings():
    slots = DetectionSlots.in_order([0, 2])
    ds = assemble_dataset(
        kind="gutmann",
        name="two steps",
        slots=slots,
        ranges=np.array([1.0, 2.0]),
        bearings=np.array([3 * math.pi / 2, -0.5]),
        signatures=np.array([4, -1]),
        detection_poses=np.full((2, 3), np.nan),
        detection_pans=np.full(2, np.nan),
        odometry=np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.2]]),
        head_pan=np.zeros((2, 1)),
        poses=np.full((2, 3), np.nan),
        times=np.array([0.0, 0.1]),
        markers=np.array([-1, -1]),
        actions=np.full((2, 3), np.nan),
        landmark_ids=np.array([4], dtype=np.int64),
        landmark_positions=np.zeros((1, 2)),
        dt=0.1,
        ground_truth={"pose": "none", "landmarks": False},
        source={"importer": "tests"},
        estimator_defaults={},
        extras={},
    )
    assert ds.ground_truth == {"pose": "none", "landmarks": False, "true_signature": "measured"}
    np.testing.assert_array_equal(ds.observations["valid"], [[0, 0], [1, 1]])
    np.testing.assert_allclose(ds.observations["bearing"][1], [-math.pi / 2, -0.5])
    np.testing.assert_array_equal(ds.observations["signature"], [[-1, -1], [4, -1]])
    np.testing.assert_array_equal(ds.infos["true_signature"], ds.observations["signature"])
    assert (
        np.isnan(ds.infos["detection_pose"][1]).all() and (ds.infos["detection_pose"][0] == 0).all()
    )
    assert ds.scenario is None
