"""Where recordings go: the command-line session (nothing without a flag, atomic ``--save``) and
file recordings."""

from __future__ import annotations

import pytest

from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.flags import rerun_requested
from slam_env.viz.recorded import log_dataset
from slam_env.viz.session import file_recording, rerun_session
from tests.slam_env.viz.viz_helpers import STEPS, read_rrd, rerun_parser


def test_without_rerun_flags_the_session_does_nothing(tmp_path):
    args = rerun_parser().parse_args([])
    assert not rerun_requested(args)
    with rerun_session(args) as recording:
        assert recording is None
    assert list(tmp_path.iterdir()) == []


def test_save_writes_the_recording_atomically(tmp_path, dataset):
    target = tmp_path / "out.rrd"
    args = rerun_parser().parse_args(["--save", str(target)])
    assert rerun_requested(args)
    with rerun_session(args, blueprint=default_blueprint()) as recording:
        log_dataset(dataset, recording=recording)
        assert not target.exists()
    rows, static = read_rrd(target)
    assert "/field/poles/top" in static and len(rows["/field/truth/body"]) == STEPS

    failing = tmp_path / "failing.rrd"
    args = rerun_parser().parse_args(["--save", str(failing)])
    with pytest.raises(RuntimeError), rerun_session(args):
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == [target]


def test_a_file_recording_holds_everything_once_closed(tmp_path, dataset):
    path = tmp_path / "file.rrd"
    with file_recording(path) as recording:
        log_dataset(dataset, recording=recording)
    rows, static = read_rrd(path)
    assert "/field/poles/top" in static and len(rows["/field/truth/body"]) == STEPS


def test_an_interrupted_file_recording_leaves_no_file(tmp_path, dataset):
    with pytest.raises(RuntimeError), file_recording(tmp_path / "file.rrd") as recording:
        log_dataset(dataset, recording=recording)
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []
