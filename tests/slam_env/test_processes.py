"""A process that called ``exit_with_parent`` does not outlive its parent, killed outright
(prctl on Linux, and the watcher thread used where prctl is missing)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.slam_env.process_helpers import REPO, alive, kill_all, wait_for

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

CHILD = (
    "import time, slam_env.processes as p\n"
    "if {without_prctl}: p._PRCTL = None\n"
    "p.exit_with_parent()\n"
    "print('ready', flush=True)\n"
    "time.sleep(60)\n"
)
PARENT = (
    "import subprocess, sys, time\n"
    "child = subprocess.Popen([sys.executable, '-c', {child!r}], stdout=subprocess.PIPE)\n"
    "child.stdout.readline()\n"
    "print(child.pid, flush=True)\n"
    "time.sleep(60)\n"
)


@pytest.mark.parametrize("without_prctl", [False, True], ids=["prctl", "watcher thread"])
def test_a_child_exits_when_its_parent_is_killed(without_prctl):
    child = CHILD.format(without_prctl=without_prctl)
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT.format(child=child)], cwd=REPO, stdout=subprocess.PIPE
    )
    pid = int(parent.stdout.readline())
    try:
        assert alive(pid)
        parent.kill()
        parent.wait()
        assert wait_for(lambda: not alive(pid), timeout=10)
    finally:
        kill_all([parent.pid, pid])
