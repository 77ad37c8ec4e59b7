"""Where a recording goes: :func:`rerun_session` for a command's Rerun flags (Rerun's own
``script_setup`` / ``script_teardown`` convention; the flags are :mod:`slam_env.viz.flags`),
:func:`file_recording` for code that logs to a file without a command line."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from slam_env import files
from slam_env.viz.flags import rerun_requested

APPLICATION_ID = "slam_env"
"""The Rerun application id of every recording the project makes."""


@contextlib.contextmanager
def rerun_session(
    args: argparse.Namespace,
    *,
    blueprint: rrb.Blueprint | None = None,
) -> Iterator[rr.RecordingStream | None]:
    """Around a command's work: ``rr.script_setup`` / ``rr.script_teardown`` for the flags of
    :func:`~slam_env.viz.flags.add_rerun_args`, yielding the recording; yields None and does
    nothing at all when no Rerun flag was given.

    ``--save`` writes atomically (a temporary file renamed when the work succeeded);
    ``--stdout`` moves the command's own printing to stderr so that stdout carries only the
    Rerun stream (``slam-env ... --stdout | rerun -``).
    """
    if not rerun_requested(args):
        yield None
        return
    setup = argparse.Namespace(**vars(args))
    with contextlib.ExitStack() as stack:
        if args.save:
            setup.save = str(stack.enter_context(files.atomic_path(args.save)))
        if args.stdout:
            stack.enter_context(contextlib.redirect_stdout(sys.stderr))
        recording = rr.script_setup(setup, APPLICATION_ID, default_blueprint=blueprint)
        stack.callback(recording.disconnect)
        yield recording
        recording.flush()
        rr.script_teardown(setup)  # with --serve: keeps serving until Ctrl-C


@contextlib.contextmanager
def file_recording(path: str | Path) -> Iterator[rr.RecordingStream]:
    """A recording that saves to the ``.rrd`` file ``path``, flushed and closed at the end (for
    code that logs without a command line, such as the benchmarks; commands use
    :func:`rerun_session`).

    The recording streams into a temporary file beside ``path``, renamed to ``path`` when the
    block succeeds; on an exception it is removed and ``path`` is left untouched.
    """
    with files.atomic_path(path) as temporary:
        recording = rr.RecordingStream(APPLICATION_ID)
        recording.save(temporary)
        try:
            yield recording
            recording.flush()
        finally:
            recording.disconnect()
