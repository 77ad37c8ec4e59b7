"""Reading scenarios (shipped names, paths, text), resolving what entry points accept as a
scenario, and writing scenarios back to TOML."""

from __future__ import annotations

import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.kinds import document
from scenarios.schema import Scenario, build_scenario
from scenarios.toml_text import format_document

_DIRECTORY = Path(__file__).resolve().parent


def names() -> list[str]:
    """The names of the shipped scenarios, sorted."""
    return sorted(path.stem for path in _DIRECTORY.glob("*.toml"))


def load(name_or_path: str | Path) -> Scenario:
    """The scenario shipped under ``name_or_path`` (see :func:`names`) or read from that TOML
    file. Raises :class:`ScenarioError` for an unknown name, a missing or unreadable file,
    malformed TOML or an invalid scenario.

    ``Scenario.source`` is the shipped name for a shipped scenario (not the path of this
    installation's file, so that what embeds it, such as a dataset, is the same on every
    machine), else the path given."""
    if isinstance(name_or_path, str) and name_or_path in names():
        path = _DIRECTORY / f"{name_or_path}.toml"
        source = name_or_path
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise ScenarioError(
                f"unknown scenario {str(name_or_path)!r}: neither a shipped scenario "
                f"({', '.join(names())}) nor an existing TOML file"
            )
        source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot be read: {error}") from None
    return loads(text, source=source)


def loads(text: str, *, source: str = "<string>") -> Scenario:
    """The scenario described by the TOML ``text``; ``source`` names it in error messages and
    becomes ``Scenario.source``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{source}: malformed TOML: {error}") from None
    return build_scenario(data, text=text, source=source)


def resolve(
    scenario: str | os.PathLike[str] | Scenario,
    overrides: Mapping[str, Any] | None = None,
    *,
    error: type[Exception] = ScenarioError,
) -> Scenario:
    """A :class:`Scenario` from a shipped name, a TOML path or a scenario, with the dotted
    ``overrides`` applied. Anything else raises ``error`` (the caller's own error class, so
    that the message reaches the user from the layer they called); an invalid name, file or
    override raises :class:`ScenarioError`."""
    if not isinstance(scenario, Scenario):
        if not isinstance(scenario, str | os.PathLike):
            raise error(
                f"scenario: expected a scenario name, a path to a TOML file or a "
                f"scenarios.Scenario, got {scenario!r}"
            )
        scenario = load(scenario)
    if overrides:
        scenario = scenario.with_overrides(overrides)
    return scenario


def dumps(scenario: Scenario) -> str:
    """The scenario as TOML with every key written out (defaults included)."""
    return format_document(document(scenario))
