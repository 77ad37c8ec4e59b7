"""The Gutmann AIBO log importer on fixtures written from the format's description (no
original log is available): conversions, pole identities, marks, and malformed lines."""

from __future__ import annotations

import numpy as np
import pytest

import scenarios
from slam_env.dataset import import_gutmann, load
from slam_env.dataset.importers.gutmann import COLORS_BY_CODE
from slam_env.errors import DatasetError, LogParseError
from tests.slam_env.dataset.dataset_helpers import FIXTURES, assert_same_dataset

LOG = FIXTURES / "gutmann_small.log"


@pytest.fixture(scope="module")
def imported():
    return import_gutmann(LOG)


def test_steps_and_detections(imported):
    assert imported.kind == "gutmann" and len(imported) == 5
    assert imported.max_detections == 3
    obs = imported.observations
    np.testing.assert_array_equal(obs["valid"].sum(axis=1), [0, 2, 1, 3, 0])
    np.testing.assert_allclose(obs["range"][1, :2], [1.8028, 1.4142])
    np.testing.assert_allclose(obs["bearing"][1, :2], np.radians([-33.7, -45.0]))
    np.testing.assert_allclose(obs["bearing"][3], np.radians([10.0, -170.0, 5.0]))
    np.testing.assert_array_equal(imported.extras["frame"], [1, 2, 3, 4, 5])
    np.testing.assert_allclose(imported.infos["time"], np.arange(5) * imported.scenario.dt)
    assert imported.ground_truth == {
        "pose": "sparse",
        "heading": False,
        "landmarks": True,
        "detection_pose": False,
        "true_signature": "measured",
        "time": "nominal",
    }
    assert np.isnan(obs["head_pan"]).all() and np.isnan(imported.actions).all()
    occupied = obs["valid"] == 1
    assert np.isnan(imported.infos["detection_pose"][occupied]).all()
    assert np.isnan(imported.infos["detection_pan"][occupied]).all()
    np.testing.assert_array_equal(imported.infos["detection_pose"][~occupied], 0.0)


def test_pole_identity_from_the_colour_pair(imported):
    signatures = imported.observations["signature"]
    # the reader's table: 3:1 at (-1.5, -1), 1:0 at (0, -1), 0:1 at (0, 1), 2:1 at (1.5, -1),
    # 1:2 at (1.5, 1); 0:0 is no pole, an unidentified detection
    np.testing.assert_array_equal(signatures[1, :2], [0, 2])
    np.testing.assert_array_equal(signatures[2, :1], [3])
    np.testing.assert_array_equal(signatures[3], [4, 5, -1])
    assert imported.source["unidentified_colour_pairs"] == {"0:0": 1}
    field = scenarios.load("gutmann").field
    for pair, pole in imported.source["pole_of_colour_pair"].items():
        reader_position = READER[pair]
        assert field.poles[pole].position == reader_position
    np.testing.assert_array_equal(imported.landmark_ids, [p.id for p in field.poles])
    np.testing.assert_array_equal(imported.landmark_positions, [p.position for p in field.poles])


READER = {
    "3:1": (-1.5, -1.0),
    "1:3": (-1.5, 1.0),
    "1:0": (0.0, -1.0),
    "0:1": (0.0, 1.0),
    "2:1": (1.5, -1.0),
    "1:2": (1.5, 1.0),
}
CODES = {"green": 0, "magenta": 1, "yellow": 2, "blue": 3}


def test_mirrored_reading():
    flipped = import_gutmann(LOG, mapping="reader_flipped")
    np.testing.assert_array_equal(flipped.observations["signature"][1, :2], [1, 3])
    np.testing.assert_array_equal(flipped.observations["signature"][3], [5, 4, -1])


def test_colour_reading_matches_top_and_bottom_bands():
    by_colours = import_gutmann(LOG, mapping="colours")
    field = scenarios.load("gutmann").field
    mapping = by_colours.source["pole_of_colour_pair"]
    assert len(mapping) == 6
    for pole in field.poles:
        top, bottom = (CODES[c] for c in pole.colors)
        assert mapping[f"{top}:{bottom}"] == pole.id
    with pytest.raises(DatasetError, match="mapping: expected one of"):
        import_gutmann(LOG, mapping="guess")


def test_odometry_from_the_cumulative_pose(imported):
    expected = [
        [0.0, 0.0, 0.0],
        [0.1, 0.0, 0.0],
        [0.1, 0.0, np.pi / 2],
        [0.1, 0.0, 0.0],  # 100 mm along y is straight ahead at 90 deg
        [0.0, 0.0, np.pi / 2],
    ]
    np.testing.assert_allclose(imported.observations["odometry"], expected, atol=1e-12)
    np.testing.assert_allclose(imported.extras["odometry_pose"][3], [0.2, 0.1, np.pi / 2])


def test_marks_are_sparse_ground_truth(imported):
    points = scenarios.load("gutmann").field.marked_points
    route = scenarios.load("gutmann").pilot.waypoints.route
    markers = imported.infos["marker"]
    np.testing.assert_array_equal(markers, [-1, route[0], -1, route[1], route[2]])
    poses = imported.infos["pose"]
    for step in (1, 3, 4):
        np.testing.assert_array_equal(poses[step, :2], points[markers[step]])
        assert np.isnan(poses[step, 2])  # the heading at a mark is unknown
    assert np.isnan(poses[[0, 2]]).all()
    assert imported.source["marks"] == 3 and imported.source["repeated_marks"] == 1


def test_mark_sequence_argument():
    ds = import_gutmann(LOG, mark_sequence=[4, 3])
    np.testing.assert_array_equal(ds.infos["marker"], [-1, 4, -1, 3, 4])
    with pytest.raises(DatasetError, match="mark_sequence"):
        import_gutmann(LOG, mark_sequence=[7])


def test_round_trip(imported, tmp_path):
    loaded = load(imported.save(tmp_path / "gutmann.npz"))
    assert_same_dataset(imported, loaded)
    assert loaded.scenario.name == "gutmann"


VALID = "obs: 1 0.0 0.0 0.0 1 (3:1 1000.0 10.0)"


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("obs: 2 0.0 0.0 0.0 2 (3:1 1000.0 10.0)", "announces k=2 detections but holds 1"),
        ("obs: 2 0.0 0.0 0.0 1 (3:7 1000.0 10.0)", "colour code 7 is not one of"),
        ("obs: 2 0.0 0.0 zero 0", "malformed 'obs:' line"),
        ("obs: 2 0.0 0.0 0.0 1 (3:1 -5.0 10.0)", "distance -5.0 mm is negative"),
        ("obs: 2 0.0 0.0 0.0 1 (3:1 1000.0 10.0", "detection group 1: expected"),
        ("obs: 2 0.0 0.0 0.0 1 (3:1 1000.0 10.0) junk", "detection group 2: expected"),
        ("obs: 2 1e999 0.0 0.0 0", "x 1e999 is not a finite number"),
        ("observation 2 0 0 0 0", "expected an 'obs: ...' or 'mark' line"),
        ("marker", "expected an 'obs: ...' or 'mark' line"),
        ("obs: 1 10.0 0.0 0.0 0", "frame number 1 repeats that of line 2"),
    ],
)
def test_malformed_lines(tmp_path, line, message):
    log = tmp_path / "dlog.dat"
    log.write_text(f"# header\n{VALID}\n{line}\nmark\n")
    with pytest.raises(LogParseError, match=message) as caught:
        import_gutmann(log)
    assert caught.value.line == 3
    assert "dlog.dat, line 3" in str(caught.value)


def test_lenient_with_blank_lines_comments_and_line_endings(tmp_path):
    log = tmp_path / "dlog.dat"
    log.write_bytes(b"\r\n  \r\n# c\r\n% m\r\n" + VALID.encode() + b"  \r\n\r\nmark   \r\n")
    ds = import_gutmann(log)
    assert (
        len(ds) == 1 and ds.infos["marker"][0] == scenarios.load("gutmann").pilot.waypoints.route[0]
    )


def test_empty_or_missing_log(tmp_path):
    log = tmp_path / "empty.dat"
    log.write_text("# nothing\nmark\n")
    with pytest.raises(LogParseError, match="no 'obs:' lines"):
        import_gutmann(log)
    with pytest.raises(DatasetError, match="no such log file"):
        import_gutmann(tmp_path / "absent.dat")


def test_colour_codes_of_the_log_name_the_band_colours():
    assert COLORS_BY_CODE == {code: colour for colour, code in CODES.items()}
    assert import_gutmann(LOG).source["colour_codes"] == {
        "0": "green",
        "1": "magenta",
        "2": "yellow",
        "3": "blue",
    }
