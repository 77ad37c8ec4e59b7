"""Where a recording goes: :func:`rerun_session` for a command's Rerun flags (Rerun's own
``script_setup`` / ``script_teardown`` convention; the flags are :mod:`slam_env.viz.flags`),
:func:`file_recording` for code that logs to a file without a command line.

``--serve`` does not use the SDK's serve functions, which listen on every interface and take
no address: it starts the bundled ``rerun`` binary as ``rerun --serve-web --bind ADDRESS``
(:class:`WebServer`), connects the recording to it and prints the URL to open.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb
import rerun_cli

from slam_env import files
from slam_env.errors import VizError
from slam_env.processes import exit_with_parent
from slam_env.viz.flags import (
    DEFAULT_CONNECT_URL,
    GRPC_PORT,
    bind_address,
    check_viewer_answers,
    rerun_requested,
)

APPLICATION_ID = "slam_env"
"""The Rerun application id of every recording the project makes."""
WEB_VIEWER_PORT = 9090
"""The port of the web viewer ``--serve`` hosts (the ``rerun`` binary's default; its gRPC
server listens on :data:`~slam_env.viz.flags.GRPC_PORT`)."""
SERVER_START_TIMEOUT_S = 20.0
_ESCAPES = re.compile(r"\x1b\[[0-9;]*m")  # the terminal colours of the server's log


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
        server = None
        if args.stdout:
            stack.enter_context(contextlib.redirect_stdout(sys.stderr))
        elif args.serve:  # rr.script_setup's order: --stdout, then --serve, then --connect
            server = stack.enter_context(WebServer(getattr(args, "bind", "127.0.0.1")))
            print(f"Rerun web viewer: open {server.viewer_url}", flush=True)
            setup.serve, setup.connect, setup.url = False, True, server.grpc_url
        elif args.connect:
            check_viewer_answers(args.url or DEFAULT_CONNECT_URL)
        recording = rr.script_setup(setup, APPLICATION_ID, default_blueprint=blueprint)
        stack.callback(recording.disconnect)
        yield recording
        recording.flush()
        if server is not None:
            server.serve_until_interrupted()


class WebServer(contextlib.AbstractContextManager):
    """The bundled ``rerun`` binary serving the web viewer and its gRPC server on ``bind``
    (ports :data:`WEB_VIEWER_PORT` and :data:`GRPC_PORT`), from ``__enter__`` (which waits
    until it accepts connections) to ``__exit__`` (which stops it). It dies with this process
    (:func:`slam_env.processes.exit_with_parent`). ``grpc_url`` is where this process sends
    the recording, ``viewer_url`` the page to open (on another machine too, with a ``bind``
    of every interface).

    Raises:
        VizError: ``bind`` is no IP address, or the server does not start (a port in use).
    """

    def __init__(self, bind: str) -> None:
        address = bind_address(bind)
        self.bind = bind
        # where this process reaches the server, and where others are told to open it
        local = "::1" if address.version == 6 else "127.0.0.1"
        self._reach = local if address.is_unspecified else bind
        shown = socket.gethostname() if address.is_unspecified else bind
        viewer_grpc = _grpc_url(shown)
        self.grpc_url = _grpc_url(self._reach)
        self.viewer_url = (
            f"http://{_url_host(shown)}:{WEB_VIEWER_PORT}/"
            f"?url={urllib.parse.quote(viewer_grpc, safe='')}"
        )
        self._process: subprocess.Popen[bytes] | None = None
        self._log = tempfile.TemporaryFile()

    def __enter__(self) -> WebServer:
        for port in (GRPC_PORT, WEB_VIEWER_PORT):
            if _answers(self._reach, port):
                raise VizError(
                    f"--serve: port {port} on {self._reach} is in use (another Rerun viewer or "
                    "server?); stop it, or log to it with --connect"
                )
        command = [
            str(_rerun_binary()),
            "--serve-web",
            "--bind",
            self.bind,
            "--port",
            str(GRPC_PORT),
            "--web-viewer-port",
            str(WEB_VIEWER_PORT),
        ]
        self._process = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            preexec_fn=exit_with_parent if os.name == "posix" else None,
            start_new_session=True,  # Ctrl-C reaches this process, which stops the server last
        )
        deadline = time.monotonic() + SERVER_START_TIMEOUT_S
        while not self._answers():
            if self._process.poll() is not None or time.monotonic() > deadline:
                problem = VizError(
                    f"--serve: the Rerun server did not start on {self.bind} (ports "
                    f"{GRPC_PORT} and {WEB_VIEWER_PORT}): {self._last_words()}"
                )
                self.__exit__(None, None, None)
                raise problem
            time.sleep(0.05)
        return self

    def serve_until_interrupted(self) -> None:
        """Keep serving (viewers may still connect) until Ctrl-C or until the server stops."""
        print("serving until Ctrl-C", file=sys.stderr, flush=True)
        try:
            while self._process is not None and self._process.poll() is None:
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("stopped serving", file=sys.stderr)

    def __exit__(self, *exc_info: object) -> None:
        process, self._process = self._process, None
        if process is not None and process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        self._log.close()

    def _answers(self) -> bool:
        return _answers(self._reach, GRPC_PORT)

    def _last_words(self) -> str:
        """The last line the server logged (why it stopped), without its terminal colours."""
        self._log.seek(0)
        lines = self._log.read().decode("utf-8", "replace").strip().splitlines()
        return _ESCAPES.sub("", lines[-1]) if lines else "it logged nothing"


def _answers(host: str, port: int) -> bool:
    """Whether something accepts TCP connections at ``host``:``port``."""
    try:
        socket.create_connection((host, port), timeout=0.2).close()
    except OSError:
        return False
    return True


def _grpc_url(host: str) -> str:
    return f"rerun+http://{_url_host(host)}:{GRPC_PORT}/proxy"


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _rerun_binary() -> Path:
    """The ``rerun`` binary of rerun-sdk (``RERUN_CLI_PATH`` overrides it, as for the
    ``rerun`` command)."""
    if "RERUN_CLI_PATH" in os.environ:
        return Path(os.environ["RERUN_CLI_PATH"])
    binary = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if not binary.exists():
        raise VizError(f"--serve: rerun-sdk's rerun binary is missing ({binary})")
    return binary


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
