"""Where recordings go: the command-line session (nothing without a flag, atomic ``--save``,
``--serve`` on this machine only with the URL printed) and file recordings."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import pytest

from slam_env.errors import VizError
from slam_env.viz import session
from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.flags import rerun_requested
from slam_env.viz.recorded import log_dataset
from slam_env.viz.session import file_recording, rerun_session
from tests.slam_env.process_helpers import wait_for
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


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _listening(port: int) -> set[str]:
    """The local addresses (hex, as /proc/net/tcp writes them) listening on ``port``."""
    addresses = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
            addresses.add(address)
    return addresses


@pytest.fixture
def ports(monkeypatch):
    grpc, web = _free_port(), _free_port()
    monkeypatch.setattr(session, "GRPC_PORT", grpc)
    monkeypatch.setattr(session, "WEB_VIEWER_PORT", web)
    return grpc, web


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_serve_listens_on_this_machine_only_and_says_where(ports, dataset, monkeypatch, capsys):
    grpc, web = ports
    monkeypatch.setattr(session.WebServer, "serve_until_interrupted", lambda self: None)
    args = rerun_parser().parse_args(["--serve"])
    with rerun_session(args, blueprint=default_blueprint()) as recording:
        assert _listening(grpc) == _listening(web) == {"0100007F"}  # 127.0.0.1, nothing else
        log_dataset(dataset, recording=recording)
    url = f"rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
    assert capsys.readouterr().out == (
        f"Rerun web viewer: open http://127.0.0.1:{web}/?url={url}\n"
    )
    assert wait_for(lambda: not _listening(grpc) and not _listening(web), timeout=10)


def test_a_server_that_cannot_start_says_why(ports):
    grpc, _web = ports
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", grpc))
        taken.listen()
        with pytest.raises(VizError, match=rf"--serve: port {grpc} on 127.0.0.1 is in use"):
            session.WebServer("127.0.0.1").__enter__()
