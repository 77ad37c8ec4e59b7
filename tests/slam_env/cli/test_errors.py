"""What goes wrong is one line on stderr, never a traceback: work too large for the machine
(refused before it starts), memory that runs out anyway, Ctrl-C, a malformed scheduler
address, a viewer that is not running."""

from __future__ import annotations

import socket
import time

import pytest

from slam_env.cli import main
from tests.slam_env.cli.test_outputs import MRCLAM, SHORT, _one_line_error


@pytest.fixture
def no_work(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the work started before the arguments were checked")

    monkeypatch.setattr("slam_env.experiments.montecarlo.monte_carlo", refuse)


def test_a_billion_particles_are_refused_with_the_estimate(capsys):
    arguments = ["run", "--estimator", "fastslam2", *SHORT, "--param", "n_particles=1000000000"]
    assert main(arguments) == 2
    err = _one_line_error(capsys, "run")
    assert "running fastslam2 (n_particles=1000000000) on thesis_synthetic (5 steps)" in err
    assert "needs about 4.7 TB of memory, more than the" in err


def test_an_import_at_a_microsecond_step_is_refused_with_the_estimate(tmp_path, capsys):
    arguments = ["import", "mrclam", str(MRCLAM), "--robot", "1", "--dt", "1e-9"]
    assert main([*arguments, "--output", str(tmp_path / "out.npz")]) == 2
    err = _one_line_error(capsys, "import")
    assert f"importing robot 1 of {MRCLAM} at dt = 1e-09 s as " in err and "needs about" in err
    assert list(tmp_path.iterdir()) == []


def test_memory_that_runs_out_anyway_is_one_line(monkeypatch, capsys):
    def exhausted(*args, **kwargs):
        raise MemoryError("Unable to allocate 22.4 GiB for an array with shape (1000000000, 3)")

    monkeypatch.setattr("slam_env.experiments.montecarlo.monte_carlo", exhausted)
    assert main(["run", "--estimator", "ekf", *SHORT]) == 2
    err = _one_line_error(capsys, "run")
    assert err == (
        "slam-env run: error: out of memory: Unable to allocate 22.4 GiB for an array with "
        "shape (1000000000, 3)\n"
    )


def test_ctrl_c_is_one_line_and_status_130(monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("slam_env.experiments.montecarlo.monte_carlo", interrupted)
    assert main(["compare", *SHORT]) == 130
    assert capsys.readouterr().err == "slam-env compare: interrupted\n"


def test_a_malformed_scheduler_address_is_one_line(capsys):
    pytest.importorskip("distributed")
    assert main(["compare", *SHORT, "--scheduler", "not-an-address"]) == 2
    err = _one_line_error(capsys, "compare")
    assert err.startswith("slam-env compare: error: --scheduler not-an-address: cannot connect: ")
    assert "expected an address such as tcp://HOST:8786" in err


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_connect_to_a_viewer_that_is_not_running_fails_at_once(capsys, no_work):
    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    started = time.monotonic()
    assert main(["run", "--estimator", "ekf", *SHORT, "--connect", "--url", url]) == 2
    assert time.monotonic() - started < 10, "not after the SDK's own 13 s"
    err = _one_line_error(capsys, "run")
    assert f"--connect: no Rerun viewer answers at {url} (Connection refused)" in err
    assert main(["run", "--estimator", "ekf", *SHORT, "--connect", "--url", "nowhere"]) == 2
    assert "--url nowhere: expected a Rerun URL" in _one_line_error(capsys, "run")


def test_a_bind_address_that_is_no_ip_is_refused_before_any_work(capsys, no_work):
    assert main(["run", "--estimator", "ekf", *SHORT, "--serve", "--bind", "localhost:80"]) == 2
    assert "--bind localhost:80: expected an IP address" in _one_line_error(capsys, "run")
