"""End to end in a real browser: a recording made as the main command makes it (``log_runs``
with the default blueprint) served by the Rerun web viewer (bound to 127.0.0.1), opened in
headless Chromium. Its first screen tells the run's story: the field with its coloured poles;
the error plots over the whole run; the NEES plot with its 95% band in view although one step
has an NEES of 10^5 (as FastSLAM 2.0 reaches on gutmann); an event log without the gated
filters' stream of gate rejections. The screenshot is kept in the test's temporary directory.

Skips where Chromium or Playwright is missing. One viewer launch; about 30-90 s on 2 cores
(the viewer's WebAssembly runs on Chromium's software renderer).
"""

from __future__ import annotations

import dataclasses
import io
import itertools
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
from slam_env.evaluation import GroundTruth, chi2_band, evaluate
from slam_env.experiments.loop import collect
from slam_env.viz.blueprint import COLUMN_SHARES, ROW_SHARES
from slam_env.viz.recorded import log_runs
from slam_env.viz.session import APPLICATION_ID
from slam_env.viz.style import ESTIMATOR_COLORS, NEES_BAND_COLOR, POLE_COLORS
from tests.slam_env.viz.viz_helpers import read_rrd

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
LOAD_DEADLINE_S = 240.0
SETTLE_MS = 8000
VIEWPORT = {"width": 1400, "height": 850}
POLE_BAND_COLORS = ("magenta", "blue", "green", "yellow")
COLOR_TOLERANCE = 40  # per channel, for anti-aliasing and blending
MIN_PIXELS = 20
STEPS = 3000
NEES_SPIKE = 1e5
# the viewer's own chrome around the blueprint's panels: top bar, collapsed time panel [px]
TOP_BAR, TIME_PANEL = 36, 30
# the viewer's text colours of the log levels (light theme)
LEVEL_COLORS = {"WARN": (255, 122, 12), "DEBUG": (45, 120, 224), "INFO": (10, 142, 82)}

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine")
sync_api = pytest.importorskip("playwright.sync_api")


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def story_recording(path: Path) -> Path:
    """The first 3,000 steps of gutmann with EKF-SLAM, FastSLAM 2.0 (M = 30) and the
    dead-reckoning baseline, logged as ``compare --save`` logs them; one EKF step gets an
    NEES of 10^5."""
    full = scenarios.load("gutmann")
    text = re.sub(r"(?m)^max_episode_steps\s*=.*$", f"max_episode_steps = {STEPS}", full.text)
    scenario = scenarios.loads(text)
    dataset = record(scenario, 0)
    truth = GroundTruth.from_dataset(dataset)
    histories, evaluations = {}, {}
    for name, params in (("ekf", {}), ("fastslam2", {"n_particles": 30}), ("dead_reckoning", {})):
        tuned = {**scenario.estimators.get(name, {}), **params}
        histories[name] = collect(estimators.make(name, **tuned), dataset.steps(), seed=0)
        evaluations[name] = evaluate(histories[name], truth)
    nees = evaluations["ekf"].nees.copy()
    nees[STEPS // 2] = NEES_SPIKE
    evaluations["ekf"] = dataclasses.replace(evaluations["ekf"], nees=nees)
    recording = rr.RecordingStream(APPLICATION_ID)
    recording.save(path)
    log_runs(dataset, histories, evaluations=evaluations, recording=recording, send_blueprint=True)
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
    recording = story_recording(tmp_path / "run.rrd")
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


class Panels:
    """Where the default blueprint's panels lie in a screenshot (rows, columns as slices):
    the field view on the left; beside it the error plots, the NEES plot and the event log,
    after the shares of ``slam_env.viz.blueprint``, each shrunk by a margin (titles, axes)."""

    def __init__(self, height: int, width: int) -> None:
        self.side = slice(round(width * COLUMN_SHARES[0] / sum(COLUMN_SHARES)) + 10, width - 10)
        self.field = slice(0, self.side.start - 20)
        content = height - TOP_BAR - TIME_PANEL
        edges = TOP_BAR + content * np.cumsum([0, *ROW_SHARES]) / sum(ROW_SHARES)
        self.errors, self.nees, self.events = (
            slice(round(top) + 30, round(bottom) - 5) for top, bottom in itertools.pairwise(edges)
        )
        self.events_rows = slice(self.events.start + 35, self.events.stop)  # below the header


def horizontal_lines(region: np.ndarray, color, fill: float = 0.5) -> list[int]:
    """Rows of ``region`` where pixels of ``color`` cover ``fill`` of the width, one per line
    (neighbouring rows merged)."""
    covered = np.abs(region[..., :3].astype(int) - np.array(color)).max(axis=-1) <= 30
    rows = np.flatnonzero(covered.mean(axis=1) >= fill)
    return [
        int(group[0])
        for group in np.split(rows, np.flatnonzero(np.diff(rows) > 2) + 1)
        if len(group)
    ]


def test_the_web_viewer_tells_the_runs_story(served_viewer, tmp_path):
    recording_rows, _ = read_rrd(tmp_path / "run.rrd")
    assert recording_rows.get("/events/gate_rejections/ekf"), "the run has gate rejections"
    screenshot = tmp_path / "viewer.png"
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(served_viewer)
            deadline = time.monotonic() + LOAD_DEADLINE_S
            while True:
                page.wait_for_timeout(2000)
                image = decode_png(page.screenshot(timeout=120_000))
                if field_is_drawn(image) or time.monotonic() > deadline:
                    break
            page.wait_for_timeout(SETTLE_MS)  # let the plots draw all the data
            data = page.screenshot(timeout=120_000)
            image = decode_png(data)
        finally:
            browser.close()
    screenshot.write_bytes(data)
    assert field_is_drawn(image), f"no poles on the page after {LOAD_DEADLINE_S} s: {screenshot}"
    panels = Panels(*image.shape[:2])
    # The field view is the left part of the layout, and the poles sit where the field puts
    # them: blue-banded ones at x = -1.5 m, green at 0, yellow at +1.5 m.
    field = image[:, panels.field]
    columns = {
        name: pixels_of(field, POLE_COLORS[name])[:, 1].mean()
        for name in ("blue", "green", "yellow")
    }
    assert columns["blue"] < columns["green"] < columns["yellow"], (columns, screenshot)

    # the error plots span the whole run: the EKF's curve runs from the left edge to the right
    errors = image[panels.errors, panels.side]
    ekf = pixels_of(errors, ESTIMATOR_COLORS["ekf"])[:, 1]
    width = errors.shape[1]
    assert ekf.size and ekf.min() < 0.12 * width and ekf.max() > 0.88 * width, screenshot

    # the NEES plot shows its 95% band (two lines across it, far apart) on [0, 3 x upper]:
    # the upper bound a third of the way up, whatever the spike
    nees = image[panels.nees, panels.side]
    lines = horizontal_lines(nees, NEES_BAND_COLOR)
    assert len(lines) >= 2, (lines, screenshot)
    upper, lower = lines[0], lines[-1]
    height = nees.shape[0]
    assert lower - upper > 0.2 * height, (lines, screenshot)
    assert 0.3 * height < upper < 0.8 * height, (lines, screenshot)
    assert chi2_band(3)[1] < NEES_SPIKE

    # the event log shows INFO events (new landmarks, marked points), no gate-rejection
    # warnings and, until asked for, no DEBUG events
    events = image[panels.events_rows, panels.side]
    assert len(pixels_of(events, LEVEL_COLORS["INFO"])) >= MIN_PIXELS, screenshot
    for level in ("WARN", "DEBUG"):
        assert len(pixels_of(events, LEVEL_COLORS[level])) < MIN_PIXELS, (level, screenshot)
