"""Child processes that do not outlive the process that started them: local workers of the
experiments and the Rerun server of ``--serve`` call :func:`exit_with_parent` as they start, so
that a parent killed by a signal (even SIGKILL) leaves no orphan behind."""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal the kernel sends this process when its parent thread exits."""
WATCH_INTERVAL_S = 1.0
"""Where prctl is missing (not Linux): how often a watcher thread looks for the parent."""


def _load_prctl() -> Callable[..., int] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


# Loaded at import, so that a child between fork and exec (a preexec_fn) only calls it.
_PRCTL = _load_prctl()


def exit_with_parent(parent: int | None = None) -> None:
    """Have this process receive SIGTERM when its parent dies: prctl(PR_SET_PDEATHSIG) on
    Linux, else a daemon thread that watches the parent's pid.

    Args:
        parent: the pid of the parent this process must not outlive (default: its parent
            now). If that parent is already gone (it died before this call), SIGTERM comes at
            once.
    """
    parent = os.getppid() if parent is None else parent
    if _PRCTL is not None and _PRCTL(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) == 0:
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGTERM)
        return
    threading.Thread(target=_watch, args=(parent,), name="exit-with-parent", daemon=True).start()


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_INTERVAL_S)
    os.kill(os.getpid(), signal.SIGTERM)
