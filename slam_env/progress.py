"""Progress bars on long work (recording an episode, Monte Carlo runs): tqdm on stderr."""

from __future__ import annotations

import threading

from tqdm import tqdm


def progress_bar(
    total: int, description: str, unit: str, show: bool | None, *, leave: bool = True
) -> tqdm:
    """A bar of ``total`` ``unit``s labelled ``description``; ``show`` None shows it only where
    stderr is a terminal. ``leave``: keep the finished bar on the screen."""
    return tqdm(
        total=total,
        desc=description,
        unit=unit,
        disable=None if show is None else not show,
        leave=leave,
    )


def use_thread_lock() -> None:
    """Serialise this process's bars with a thread lock only (for worker processes, whose bars
    need no lock across processes): tqdm's default lock includes a named multiprocessing
    semaphore, which a terminated worker would leave behind (the resource tracker then warns
    of leaked semaphores)."""
    tqdm.set_lock(threading.RLock())
