"""End to end in a real browser: a saved recording served by the Rerun web viewer (bound to
127.0.0.1), opened in headless Chromium, shows the field with its coloured poles.

Skips where Chromium or Playwright is missing. One viewer launch; about 20-60 s on 2 cores
(the viewer's WebAssembly runs on Chromium's software renderer).
"""

from __future__ import annotations

import io
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

import estimators
import scenarios
from slam_env.dataset import record
from slam_env.evaluation import GroundTruth, evaluate
from slam_env.experiments.loop import collect
from slam_env.viz.blueprint import default_blueprint
from slam_env.viz.layout import dataset_layout
from slam_env.viz.recorded import log_runs
from slam_env.viz.session import APPLICATION_ID
from slam_env.viz.style import POLE_COLORS

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
RERUN_CLI = Path(sys.executable).with_name("rerun")
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
LOAD_DEADLINE_S = 150.0
SETTLE_MS = 5000
POLE_BAND_COLORS = ("magenta", "blue", "green", "yellow")
COLOR_TOLERANCE = 40  # per channel, for anti-aliasing and blending
MIN_PIXELS = 20

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine")
sync_api = pytest.importorskip("playwright.sync_api")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def short_run_recording(path: Path) -> Path:
    """A real recording: 300 simulated steps of thesis_synthetic and an EKF run over them."""
    full = scenarios.load("thesis_synthetic")
    text = re.sub(r"(?m)^max_episode_steps\s*=.*$", "max_episode_steps = 300", full.text)
    scenario = scenarios.loads(text)
    dataset = record(scenario, 0)
    ekf = estimators.make("ekf", **scenario.estimators.get("ekf", {}))
    history = collect(ekf, dataset.steps(), seed=0)
    evaluation = evaluate(history, GroundTruth.from_dataset(dataset))
    recording = rr.RecordingStream(APPLICATION_ID)
    layout = dataset_layout(dataset)
    recording.save(path, default_blueprint=default_blueprint(layout, ["ekf"]))
    log_runs(dataset, {"ekf": history}, evaluations={"ekf": evaluation}, recording=recording)
    recording.flush()
    recording.disconnect()
    return path


def pixels_of(image: np.ndarray, color: tuple[int, int, int]) -> np.ndarray:
    """(N, 2) (row, column) of the pixels within the tolerance of ``color``."""
    distance = np.abs(image[..., :3].astype(int) - np.array(color)).max(axis=-1)
    return np.argwhere(distance <= COLOR_TOLERANCE)


def decode_png(data: bytes) -> np.ndarray:
    import matplotlib.image

    return (matplotlib.image.imread(io.BytesIO(data), format="png")[..., :3] * 255).round()


def field_is_drawn(image: np.ndarray) -> bool:
    return all(len(pixels_of(image, POLE_COLORS[name])) >= MIN_PIXELS for name in POLE_BAND_COLORS)


@pytest.fixture
def served_viewer(tmp_path):
    """The Rerun web viewer serving a short run on 127.0.0.1; yields its page URL. The viewer
    (a Python wrapper and its binary child) is stopped by its process group."""
    recording = short_run_recording(tmp_path / "run.rrd")
    web_port, grpc_port = free_port(), free_port()
    environment = os.environ | {
        "XDG_CONFIG_HOME": str(tmp_path / "config"),
        "XDG_DATA_HOME": str(tmp_path / "data"),
        "BROWSER": "true",  # the viewer must not try to open a browser of its own
    }
    subprocess.run(
        [str(RERUN_CLI), "analytics", "disable"],
        env=environment,
        check=True,
        capture_output=True,
        timeout=60,
    )
    viewer = subprocess.Popen(
        [
            str(RERUN_CLI),
            str(recording),
            "--web-viewer",
            "--bind",
            "127.0.0.1",
            "--web-viewer-port",
            str(web_port),
            "--port",
            str(grpc_port),
        ],
        env=environment,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        page = f"http://127.0.0.1:{web_port}/"
        deadline = time.monotonic() + 60.0
        while True:
            try:
                with urllib.request.urlopen(page, timeout=2.0):
                    break
            except OSError:
                if viewer.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"the Rerun web viewer did not come up (exit {viewer.poll()})")
                time.sleep(0.2)
        source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
        yield f"{page}?url={source}"
    finally:
        os.killpg(viewer.pid, signal.SIGTERM)
        try:
            viewer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(viewer.pid, signal.SIGKILL)
            viewer.wait(timeout=10)


def test_the_web_viewer_shows_the_field_with_its_poles(served_viewer, tmp_path):
    screenshot = tmp_path / "viewer.png"
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 850})
            page.goto(served_viewer)
            deadline = time.monotonic() + LOAD_DEADLINE_S
            while True:
                page.wait_for_timeout(2000)
                image = decode_png(page.screenshot())
                if field_is_drawn(image) or time.monotonic() > deadline:
                    break
            page.wait_for_timeout(SETTLE_MS)  # let the plots fit their axes to all the data
            data = page.screenshot()
            image = decode_png(data)
        finally:
            browser.close()
    screenshot.write_bytes(data)
    assert field_is_drawn(image), f"no poles on the page after {LOAD_DEADLINE_S} s: {screenshot}"
    # The field view is the left part of the layout, and the poles sit where the field puts
    # them: blue-banded ones at x = -1.5 m, green at 0, yellow at +1.5 m.
    columns = {
        name: pixels_of(image, POLE_COLORS[name])[:, 1].mean()
        for name in ("blue", "green", "yellow")
    }
    width = image.shape[1]
    assert columns["blue"] < columns["green"] < columns["yellow"] < 0.65 * width, columns
