"""The MRCLAM importer on a small hand-written fixture (every number checkable by hand) and on
the shared MRCLAM 6 recording where it is present."""

from __future__ import annotations

import itertools
import math
import re
import shutil
import time

import numpy as np
import pytest

from slam_env.dataset import import_mrclam, load
from slam_env.dataset.importers.mrclam_models import NO_RANGE_BIAS, RAW_COMMANDS
from slam_env.errors import DatasetError, LogParseError, ResourceLimitError
from slam_env.se2 import wrap_angles
from tests.slam_env.dataset.dataset_helpers import (
    MRCLAM_FIXTURE,
    SHARED_MRCLAM,
    assert_same_arrays,
    assert_same_dataset,
)

T0 = 1000.0
COMMANDS = [(0.0, 0.1, 0.2), (0.35, 0.2, -0.5), (0.6, 0.0, 0.0), (1.0, 0.0, 0.0)]


def true_pose(tau):
    """The fixture's Vicon trajectory: straight, heading turning at 2 rad/s through pi."""
    return (1.0 + 0.5 * tau, -2.0 + 0.25 * tau, float(wrap_angles(3.0 + 2.0 * tau)))


def expected_odometry(start, end):
    """Motion from ``start`` to ``end`` [s] under COMMANDS, in the start frame, composed from
    closed-form unicycle arcs."""
    pose = (0.0, 0.0, 0.0)
    for (t_a, v, omega), (t_b, _, _) in itertools.pairwise(COMMANDS):
        lo, hi = max(start, t_a), min(end, t_b)
        if hi <= lo:
            continue
        h = hi - lo
        if omega == 0.0:
            local = (v * h, 0.0, 0.0)
        else:
            local = (
                v / omega * math.sin(omega * h),
                v / omega * (1 - math.cos(omega * h)),
                omega * h,
            )
        x, y, theta = pose
        pose = (
            x + math.cos(theta) * local[0] - math.sin(theta) * local[1],
            y + math.sin(theta) * local[0] + math.cos(theta) * local[1],
            theta + local[2],
        )
    return pose


AS_LOGGED = {"commands": RAW_COMMANDS, "range_bias": NO_RANGE_BIAS}
"""The commands integrated as logged and the ranges as recorded: what these tests check by hand
(the calibrated models are tested in test_mrclam_models)."""


@pytest.fixture(scope="module")
def imported():
    return import_mrclam(MRCLAM_FIXTURE, 1, **AS_LOGGED)


def test_counts(imported):
    assert imported.kind == "mrclam" and imported.scenario is None and imported.seed is None
    assert len(imported) == 11  # 1.0 s of odometry in 0.1 s steps, plus the reset pair
    assert imported.max_detections == 3
    counts = imported.source["measurements"]
    assert counts == {
        "total": 12,
        "landmark": 9,
        "robot_barcodes": {"5": 1, "14": 1},
        "robot_barcodes_total": 2,
        "unknown_barcodes": {"99": 1},
        "unknown_barcodes_total": 1,
        "before_start": 1,
        "after_end": 1,
        "overflow": 0,
        "imported": 7,
    }
    assert int(imported.observations["valid"].sum()) == 7
    np.testing.assert_array_equal(imported.landmark_ids, [6, 7, 8])


@pytest.fixture(scope="module")
def as_recorded():
    return import_mrclam(MRCLAM_FIXTURE, 1, motion_compensation=False, **AS_LOGGED)


def test_measurements_binned_into_their_steps(imported, as_recorded):
    obs = as_recorded.observations
    assert as_recorded.source["motion_compensation"] is False
    assert imported.source["motion_compensation"] is True
    np.testing.assert_array_equal(obs["valid"].sum(axis=1), [1, 2, 3, 0, 0, 0, 0, 1, 0, 0, 0])
    np.testing.assert_array_equal(obs["signature"][2], [6, 7, 8])
    np.testing.assert_array_equal(obs["range"][2], [1.4, 2.1, 2.6])
    np.testing.assert_array_equal(obs["range"][0], [1.5, 0.0, 0.0])
    np.testing.assert_array_equal(obs["signature"][0], [6, -1, -1])
    np.testing.assert_array_equal(obs["signature"][1], [7, 8, -1])  # 1000.100 ends step 1
    np.testing.assert_allclose(obs["bearing"][1, :2], [-0.2, 3.2 - 2 * np.pi])
    np.testing.assert_array_equal(obs["signature"][7], [7, -1, -1])
    np.testing.assert_array_equal(as_recorded.infos["true_signature"], obs["signature"])
    np.testing.assert_allclose(
        as_recorded.extras["measurement_time"][2], [0.12, 0.13, 0.15], atol=1e-9
    )
    np.testing.assert_array_equal(obs["head_pan"], 0.0)
    # Compensation changes the values only, not where they are.
    for key in ("signature", "valid"):
        np.testing.assert_array_equal(imported.observations[key], obs[key])
    np.testing.assert_array_equal(
        imported.extras["measurement_time"], as_recorded.extras["measurement_time"]
    )


# (step, slot, time [s since t0], range, bearing) of the fixture's landmark measurements made
# before their step's end; the others (at t0, at 0.100 and at 0.700) are reported unchanged.
EARLY = [
    (1, 0, 0.05, 2.0, -0.2),
    (2, 0, 0.12, 1.4, 0.05),
    (2, 1, 0.13, 2.1, -0.15),
    (2, 2, 0.15, 2.6, 0.4),
]


def test_measurements_are_compensated_to_their_step_end(imported, as_recorded):
    """Closed form: the point measured at time t, seen from the pose the commands reach at the
    step's end (the unicycle arcs of ``expected_odometry``)."""
    obs = imported.observations
    for step, slot, t, r, phi in EARLY:
        dx, dy, dtheta = expected_odometry(t, step * 0.1)
        seen_x, seen_y = r * math.cos(phi) - dx, r * math.sin(phi) - dy
        bearing = math.atan2(seen_y, seen_x) - dtheta
        assert obs["range"][step, slot] == pytest.approx(math.hypot(seen_x, seen_y), abs=1e-12)
        assert float(wrap_angles(obs["bearing"][step, slot] - bearing)) == pytest.approx(
            0, abs=1e-12
        )
        # the robot moved 5 to 8 mm and turned 0.01 to 0.016 rad in between
        assert 0.004 < math.hypot(dx, dy) < 0.009 and 0.009 < dtheta < 0.017
        assert abs(obs["bearing"][step, slot] - phi) > 0.005
    unchanged = np.ones(obs["valid"].shape, dtype=bool)
    for step, slot, *_ in EARLY:
        unchanged[step, slot] = False
    for key in ("range", "bearing"):
        np.testing.assert_allclose(
            obs[key][unchanged], as_recorded.observations[key][unchanged], rtol=0, atol=1e-12
        )
    np.testing.assert_array_equal(obs["range"][0], as_recorded.observations["range"][0])
    with pytest.raises(DatasetError, match="motion_compensation: expected"):
        import_mrclam(MRCLAM_FIXTURE, 1, motion_compensation="yes")


def test_odometry_is_the_exact_integral_of_the_commands(imported):
    odometry = imported.observations["odometry"]
    np.testing.assert_array_equal(odometry[0], 0.0)
    for k in range(1, len(imported)):
        expected = expected_odometry((k - 1) * 0.1, k * 0.1)
        np.testing.assert_allclose(odometry[k], expected, atol=1e-12, err_msg=f"step {k}")
    # step 4 straddles the command change at 0.35 s: mean commanded velocities
    np.testing.assert_allclose(imported.actions[4], [0.15, 0.0, -0.15], atol=1e-12)
    assert np.isnan(imported.actions[0]).all()


def test_ground_truth_interpolated_on_the_circle_and_nan_where_unknown(imported):
    poses = imported.infos["pose"]
    for k in range(4):
        np.testing.assert_allclose(poses[k], true_pose(k * 0.1), atol=1e-7, err_msg=f"step {k}")
    assert poses[1, 2] < 0  # 3.2 rad is reported wrapped, reached through +pi
    assert np.isnan(poses[4:10]).all()  # inside the 0.59 s Vicon gap
    assert np.isnan(poses[10]).all()  # after the last Vicon sample: not extrapolated
    detection = imported.infos["detection_pose"]
    np.testing.assert_allclose(detection[1, 0], true_pose(0.05), atol=1e-7)
    assert np.isnan(detection[7, 0]).all()  # measured inside the Vicon gap
    np.testing.assert_array_equal(detection[0, 1], 0.0)  # an empty slot, as the env has it
    np.testing.assert_array_equal(imported.infos["detection_pan"], 0.0)  # the camera is fixed
    np.testing.assert_allclose(imported.infos["time"], np.arange(11) * 0.1)
    assert imported.ground_truth["pose"] == "dense"
    assert imported.source["steps_with_ground_truth"] == 4


def test_landmark_truth(imported):
    np.testing.assert_array_equal(imported.landmark_positions[:2], [[1.0, 2.0], [-1.5, 0.5]])
    assert np.isnan(imported.landmark_positions[2]).all()  # subject 8 has no ground truth
    np.testing.assert_array_equal(
        imported.extras["landmark_position_std"][:2], [[0.001, 0.002], [0.003, 0.004]]
    )


def test_round_trip_and_deterministic(imported, tmp_path):
    path = imported.save(tmp_path / "robot1.npz")
    assert_same_dataset(imported, load(path))
    again = import_mrclam(MRCLAM_FIXTURE, 1, **AS_LOGGED).save(tmp_path / "again.npz")
    assert path.read_bytes() == again.read_bytes()


def test_step_length_and_cap():
    coarse = import_mrclam(MRCLAM_FIXTURE, 1, dt=0.25)
    assert len(coarse) == 5
    assert coarse.observations["valid"].sum(axis=1).tolist() == [1, 5, 0, 1, 0]
    capped = import_mrclam(MRCLAM_FIXTURE, 1, dt=0.25, max_detections=2)
    assert capped.max_detections == 2
    assert capped.source["measurements"]["overflow"] == 3
    np.testing.assert_array_equal(capped.observations["signature"][1], [7, 8])


@pytest.fixture
def fixture_copy(tmp_path):
    directory = tmp_path / "mrclam"
    shutil.copytree(MRCLAM_FIXTURE, directory)
    return directory


def replace_line(path, number, text):
    lines = path.read_bytes().split(b"\r\n")
    lines[number - 1] = text.encode("latin-1")
    path.write_bytes(b"\r\n".join(lines))


@pytest.mark.parametrize(
    ("file", "line", "text", "message"),
    [
        ("Robot1_Odometry.dat", 4, "1000.350 \t abc \t -0.5", "v is 'abc', not a number"),
        ("Robot1_Odometry.dat", 5, "1000.600 \t 0.0", "expected 3 numbers"),
        ("Robot1_Odometry.dat", 5, "1000.100 \t 0.0 \t 0.0", "earlier than the previous"),
        ("Robot1_Measurement.dat", 6, "1000.050 \t 6.5 \t 1.0 \t 0.0", "barcode is '6.5'"),
        ("Robot1_Measurement.dat", 7, "1000.050 \t 63 \t -1.0 \t 0.0", "range is negative"),
        ("Robot1_Measurement.dat", 3, "999.990 \t 63 \t 1.0 \t 0.0 # seen", "expected 4"),
        ("Robot1_Groundtruth.dat", 4, "1000.040 \t nan \t 1.0 \t 0.0", "x is 'nan', not finite"),
        ("Robot1_Groundtruth.dat", 3, "999.930 \t 1.0 \t 2.0 \t 0.5 \xb0", "not ASCII"),
        ("Landmark_Groundtruth.dat", 4, "  9 \t 1.0 \t 2.0 \t 0.1 \t 0.1", "not a landmark"),
        ("Barcodes.dat", 10, "  6 \t  82", "subject 6 is listed twice"),
    ],
)
def test_malformed_lines(fixture_copy, file, line, text, message):
    replace_line(fixture_copy / file, line, text)
    with pytest.raises(LogParseError, match=message) as caught:
        import_mrclam(fixture_copy, 1)
    assert caught.value.line == line
    assert f"{file}, line {line}" in str(caught.value)


def test_blank_and_comment_lines_are_skipped(fixture_copy):
    path = fixture_copy / "Robot1_Measurement.dat"
    path.write_bytes(path.read_bytes().replace(b"\r\n1000.120", b"\r\n   \r\n# note\r\n1000.120"))
    assert_same_arrays(import_mrclam(fixture_copy, 1), import_mrclam(MRCLAM_FIXTURE, 1))


def test_missing_files_and_bad_arguments(fixture_copy, tmp_path):
    with pytest.raises(DatasetError, match=re.escape("Robot2_Odometry.dat: no such file")):
        import_mrclam(fixture_copy, 2)
    with pytest.raises(DatasetError, match="robot: expected"):
        import_mrclam(fixture_copy, 9)
    with pytest.raises(DatasetError, match="not a directory"):
        import_mrclam(tmp_path / "nowhere", 1)
    with pytest.raises(DatasetError, match="dt: expected"):
        import_mrclam(fixture_copy, 1, dt=0.0)
    for max_gap in (True, float("inf"), float("nan"), 0.0):
        with pytest.raises(DatasetError, match="max_gap: expected a positive number of seconds"):
            import_mrclam(fixture_copy, 1, max_gap=max_gap)
    (fixture_copy / "Barcodes.dat").unlink()
    with pytest.raises(DatasetError, match=re.escape("Barcodes.dat: no such file")):
        import_mrclam(fixture_copy, 1)


# ------------------------------------------------------------------ the shared recording
needs_mrclam6 = pytest.mark.skipif(
    not SHARED_MRCLAM.is_dir(), reason=f"{SHARED_MRCLAM} is not present"
)
# Counted independently below as well; these are the published files' numbers.
MRCLAM6 = {
    1: {"steps": 8880, "landmark": 1534, "robots": 407, "unknown": {"43": 1}},
    2: {"steps": 8862, "landmark": 3239, "robots": 792, "unknown": {}},
    3: {"steps": 8873, "landmark": 4348, "robots": 1277, "unknown": {"34": 2}},
    4: {"steps": 8841, "landmark": 2023, "robots": 373, "unknown": {"50": 3}},
    5: {"steps": 8858, "landmark": 4239, "robots": 1139, "unknown": {}},
}


@needs_mrclam6
@pytest.mark.parametrize("robot", sorted(MRCLAM6))
def test_mrclam6_robot(robot):
    started = time.perf_counter()
    ds = import_mrclam(SHARED_MRCLAM, robot)
    elapsed = time.perf_counter() - started
    expected = MRCLAM6[robot]
    counts = ds.source["measurements"]
    assert len(ds) == expected["steps"]
    assert counts["imported"] == counts["landmark"] == expected["landmark"]
    assert counts["robot_barcodes_total"] == expected["robots"]
    assert counts["unknown_barcodes"] == expected["unknown"]

    # independent count straight from the file
    raw = np.loadtxt(SHARED_MRCLAM / f"Robot{robot}_Measurement.dat", comments="#")
    barcodes = np.loadtxt(SHARED_MRCLAM / "Barcodes.dat", comments="#").astype(int)
    landmark_codes = barcodes[barcodes[:, 0] >= 6, 1]
    assert counts["total"] == raw.shape[0]
    assert counts["landmark"] == int(np.isin(raw[:, 1], landmark_codes).sum())
    assert int(ds.observations["valid"].sum()) == counts["imported"]
    assert ds.landmark_ids.tolist() == list(range(6, 21))
    assert np.isfinite(ds.landmark_positions).all()
    signatures = ds.observations["signature"][ds.observations["valid"] == 1]
    assert set(signatures.tolist()) <= set(range(6, 21))
    assert elapsed < 5.0, f"importing robot {robot} took {elapsed:.1f} s"


@needs_mrclam6
def test_mrclam6_robot1_truth_stops_early():
    ds = import_mrclam(SHARED_MRCLAM, 1)
    known = np.isfinite(ds.infos["pose"]).all(axis=1)
    last = np.flatnonzero(known)[-1]
    end = ds.source["ground_truth_time_range"][1]
    assert 750 < end < 775 < ds.infos["time"][-1]
    assert ds.infos["time"][last] <= end < ds.infos["time"][last + 1]
    assert not known[last + 1 :].any()
    assert known[: last + 1].mean() > 0.99


def test_a_step_too_short_for_the_machine_is_refused_before_the_timeline_is_made():
    with pytest.raises(ResourceLimitError) as caught:
        import_mrclam(MRCLAM_FIXTURE, 1, dt=1e-12)
    message = str(caught.value)
    assert message.startswith(f"importing robot 1 of {MRCLAM_FIXTURE} at dt = 1e-12 s as ")
    assert "needs about" in message and "choose a longer step (dt)" in message


def test_an_empty_ground_truth_file_is_no_dense_truth(tmp_path):
    copy = tmp_path / "mrclam"
    shutil.copytree(MRCLAM_FIXTURE, copy)
    (copy / "Robot1_Groundtruth.dat").write_text("# Time [s]  x [m]  y [m]  Orientation [rad]\n")
    imported = import_mrclam(copy, 1)
    assert not np.isfinite(imported.infos["pose"]).any()
    assert imported.ground_truth["pose"] == "none"
    assert imported.ground_truth["heading"] is False
    assert imported.ground_truth["detection_pose"] is False
    assert "ground truth: pose none" in imported.describe()
    assert import_mrclam(MRCLAM_FIXTURE, 1).ground_truth["pose"] == "dense"


def test_measurements_over_the_cap_are_counted_as_dropped_detections():
    capped = import_mrclam(MRCLAM_FIXTURE, 1, max_detections=1)
    assert capped.dropped_detections == capped.source["measurements"]["overflow"] > 0
    assert import_mrclam(MRCLAM_FIXTURE, 1).dropped_detections == 0
