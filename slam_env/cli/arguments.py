"""Arguments several verbs share: ``KEY=VALUE`` settings (scenario overrides, estimator
parameters) and the value parsing behind them, the paths a verb reads and writes
(:func:`declare_paths`, checked for every verb by :func:`check_paths` before any work), and the
joint between a verb's printing and its Rerun logging (:func:`print_and_log`).

Rerun's script flags come from :mod:`slam_env.viz.flags`, which imports no rerun, so building
the parser (every start of ``slam-env``, ``--help`` included) stays light; the rest of
:mod:`slam_env.viz`, and with it rerun, is imported only when one of the flags is used.
"""

from __future__ import annotations

import argparse
import dataclasses
import re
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


_ROLE = re.compile(r":[a-z]+:`(~?)([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")
_STRONG = re.compile(r"\*\*([^*]+)\*\*")

REPLACED = "an existing file is replaced"
"""What the help of every output says: scripts rely on outputs being replaced."""


@dataclasses.dataclass(frozen=True)
class PathRoles:
    """Which of a verb's options name the files it reads and writes, each as its ``argparse``
    destination and its label in messages (``--json``, or the metavar of a positional)."""

    outputs: tuple[tuple[str, str], ...] = ()
    inputs: tuple[tuple[str, str], ...] = ()
    output_directories: tuple[tuple[str, str], ...] = ()


def declare_paths(
    parser: argparse.ArgumentParser,
    *,
    outputs: tuple[str, ...] = (),
    inputs: tuple[str, ...] = (),
    output_directories: tuple[str, ...] = (),
) -> None:
    """Record on ``parser`` (after its arguments are added) which destinations are output
    files, inputs (files or directories it reads) and output directories, for
    :func:`check_paths`."""
    labels = {
        action.dest: action.option_strings[-1] if action.option_strings else str(action.metavar)
        for action in parser._actions
    }

    def labelled(names: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
        return tuple((name, labels[name]) for name in names)

    parser.set_defaults(
        path_roles=PathRoles(labelled(outputs), labelled(inputs), labelled(output_directories))
    )


def check_paths(args: argparse.Namespace) -> None:
    """Refuse, before any work starts, the outputs of the verb that cannot be written or that
    are the same file as one of its inputs or another of its outputs
    (:func:`slam_env.files.check_command_paths`; ``OutputPathError`` names both flags), and
    remember which outputs exist, so that :func:`written` says ``replaced`` for them."""
    roles = getattr(args, "path_roles", PathRoles())

    def given(labelled: tuple[tuple[str, str], ...]) -> dict[str, str | None]:
        return {label: getattr(args, name, None) for name, label in labelled}

    replacing = files.check_command_paths(
        given(roles.outputs),
        given(roles.inputs),
        output_directories=given(roles.output_directories),
    )
    args.replacing = frozenset(name for name, label in roles.outputs if label in replacing)


def written(args: argparse.Namespace, name: str) -> str:
    """``wrote PATH``, or ``replaced PATH`` where the output ``name`` (a destination) existed
    before the verb started (:func:`check_paths`)."""
    verb = "replaced" if name in getattr(args, "replacing", ()) else "wrote"
    return f"{verb} {getattr(args, name)}"


def plain_help(docstring: str | None) -> str:
    """A module docstring as plain help text: reST roles (``:class:`~a.B```), literals and
    strong emphasis without their markup (a role keeps its target's last name when it had a
    ``~``, else the whole target)."""

    def role(match: re.Match[str]) -> str:
        short, target = match.groups()
        return target.rsplit(".", 1)[-1] if short else target

    text = _ROLE.sub(role, docstring or "")
    return _STRONG.sub(r"\1", _LITERAL.sub(r"\1", text))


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
