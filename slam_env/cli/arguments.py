"""Arguments several verbs share: ``KEY=VALUE`` settings (scenario overrides, estimator
parameters) and the value parsing behind them, output-file checks, and the joint between a
verb's printing and its Rerun logging (:func:`print_and_log`).

Rerun's script flags come from :mod:`slam_env.viz.flags`, which imports no rerun, so building
the parser (every start of ``slam-env``, ``--help`` included) stays light; the rest of
:mod:`slam_env.viz`, and with it rerun, is imported only when one of the flags is used.
"""

from __future__ import annotations

import argparse
import tomllib
from collections.abc import Callable
from types import ModuleType
from typing import TYPE_CHECKING, Any

from slam_env import files
from slam_env.viz.flags import rerun_requested

if TYPE_CHECKING:
    import rerun as rr


def parse_value(text: str) -> Any:
    """A value from the command line: ``true``/``false`` in any case, an integer, a float, any
    other TOML value (an array such as ``[0.0, 0.75]``, a quoted string), or else the text
    itself (stripped)."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text.strip()


def setting(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` as ``(key, parse_value(value))``; an ``argparse`` type."""
    key, separator, value = text.partition("=")
    if not separator or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), parse_value(value)


def add_settings_argument(
    parser: argparse.ArgumentParser, flag: str, *, dest: str, help: str
) -> None:
    """A repeatable ``flag KEY=VALUE``, collected in ``dest`` as ``(key, value)`` pairs."""
    parser.add_argument(
        flag, action="append", default=[], type=setting, metavar="KEY=VALUE", dest=dest, help=help
    )


def check_output_files(args: argparse.Namespace, *names: str) -> None:
    """Refuse, before any work starts, every output file among the options ``names``
    (attribute names such as ``"json"``, ``"save"``) that was given and could not be written
    (:func:`slam_env.files.check_output_file`; raises ``OutputPathError`` naming the flag)."""
    for name in names:
        value = getattr(args, name, None)
        if value:
            files.check_output_file(value, flag="--" + name.replace("_", "-"))


def _int_at_least(text: str, least: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < least:
        raise argparse.ArgumentTypeError(f"expected an integer >= {least}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1; an ``argparse`` type."""
    return _int_at_least(text, 1)


def seed(text: str) -> int:
    """A seed: an integer >= 0, as ``numpy.random.default_rng`` and ``Env.reset`` take; an
    ``argparse`` type."""
    return _int_at_least(text, 0)


def print_and_log(
    args: argparse.Namespace,
    text: str,
    log: Callable[[ModuleType, rr.RecordingStream], None] | None = None,
) -> None:
    """Print ``text`` (unless empty). When a Rerun flag was given, that happens inside
    ``slam_env.viz.session.rerun_session(args)``, after ``log(recorded, recording)`` with the
    module :mod:`slam_env.viz.recorded` (so ``--stdout`` moves the printing to stderr); only
    then are the viewer's modules and rerun imported."""
    if log is None or not rerun_requested(args):
        if text:
            print(text)
        return
    # Deferred: rerun costs most of a second to import and is needed only with a Rerun flag.
    from slam_env.viz import recorded, session

    with session.rerun_session(args) as recording:
        log(recorded, recording)
        if text:
            print(text)
