"""Reading scenarios (shipped names, paths, text), writing them back to TOML, and dotted-key
overrides."""

from __future__ import annotations

import dataclasses
import numbers
import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.kinds import Context, build, document
from scenarios.schema import Scenario

_DIRECTORY = Path(__file__).resolve().parent
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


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
    return _build(data, text=text, source=source)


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
    return _toml(document(scenario))


def override(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """See :meth:`Scenario.with_overrides`."""
    source = f"{scenario.source} (with overrides)"
    if not isinstance(overrides, Mapping):
        raise ScenarioError(f"{source}: overrides: expected a mapping of dotted keys to values")
    data = document(scenario)
    for key, value in overrides.items():
        plain = _plain(value)
        try:
            _value(plain)
        except ScenarioError:
            raise ScenarioError(
                f"{source}: {key}: expected a number, boolean, string, array or table, "
                f"got {value!r}"
            ) from None
        _assign(data, key, plain, source)
    header = [f"# Scenario {scenario.name!r} from {scenario.source} with overrides:"]
    header += [f"#   {key} = {_value(_plain(value))}" for key, value in overrides.items()]
    text = "\n".join(header) + "\n\n" + _toml(data)
    return _build(data, text=text, source=source)


def _build(data: dict, *, text: str, source: str) -> Scenario:
    scenario = build(Scenario, data, "", Context(source))
    return dataclasses.replace(scenario, text=text, source=source)


def _plain(value: Any) -> Any:
    """Python (and numpy) values as the plain data TOML parsing yields."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, Mapping):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(item) for item in value]
    if hasattr(value, "tolist"):
        return _plain(value.tolist())
    return value


def _assign(data: dict, dotted: str, value: Any, source: str) -> None:
    if not isinstance(dotted, str) or not dotted:
        raise ScenarioError(
            f"{source}: {dotted!r}: expected a dotted key such as 'sensor.max_range'"
        )
    parts = dotted.split(".")
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        where = ".".join(parts[: depth + 1])
        if isinstance(node, dict):
            node = node.setdefault(part, {})
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            raise ScenarioError(f"{source}: {where}: no such key or array index")
    last = parts[-1]
    if isinstance(node, dict):
        node[last] = value
    elif isinstance(node, list) and last.isdigit() and int(last) < len(node):
        node[int(last)] = value
    else:
        raise ScenarioError(f"{source}: {dotted}: no such key or array index")


def _key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _string(key)


def _string(text: str) -> str:
    escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f"}
    escapes["\r"] = "\\r"
    out = []
    for char in text:
        if char in escapes:
            out.append(escapes[char])
        elif ord(char) < 0x20 or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04x}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise ScenarioError(f"cannot write {value!r} as TOML")


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _toml(data: dict) -> str:
    lines: list[str] = []

    def table(path: list[str], node: dict, header: str | None) -> None:
        plain = {
            k: v
            for k, v in node.items()
            if not isinstance(v, dict | list) or (isinstance(v, list) and not _is_table_array(v))
        }
        nested = {k: v for k, v in node.items() if k not in plain}
        if header is not None and (plain or not nested):
            lines.extend(["", header])
        lines.extend(f"{_key(key)} = {_value(value)}" for key, value in plain.items())
        for key, value in nested.items():
            child = [*path, _key(key)]
            if isinstance(value, dict):
                table(child, value, f"[{'.'.join(child)}]")
            else:
                for item in value:
                    lines.extend(["", f"[[{'.'.join(child)}]]"])
                    table(child, item, None)

    table([], data, None)
    return "\n".join(lines).lstrip("\n") + "\n"
