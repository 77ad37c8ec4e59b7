"""Dotted-key overrides of a scenario's TOML data, e.g. ``{"sensor.max_range": 2.5,
"field.poles.0.radius": 0.04}``: a key names a table entry or, by number, an array entry.
``Scenario.with_overrides`` applies them to the scenario's data and validates the result as
a file would be."""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

from scenarios.errors import ScenarioError
from scenarios.toml_text import format_document, format_value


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


def apply_overrides(data: dict, overrides: Mapping[str, Any], *, header: str, source: str) -> str:
    """Set each dotted key of ``overrides`` in the TOML ``data`` (in place; numpy values become
    plain numbers and lists) and return the text of the result: the comment ``header`` with
    the overrides listed below it, then ``data`` as TOML.

    Raises :class:`ScenarioError` naming ``source`` for overrides that are not a mapping, a
    key that names no table or array entry, or a value TOML cannot hold. The result is not
    validated here: that is the schema's work."""
    if not isinstance(overrides, Mapping):
        raise ScenarioError(f"{source}: overrides: expected a mapping of dotted keys to values")
    for key, value in overrides.items():
        plain = _plain(value)
        try:
            format_value(plain)
        except ScenarioError:
            raise ScenarioError(
                f"{source}: {key}: expected a number, boolean, string, array or table, "
                f"got {value!r}"
            ) from None
        _assign(data, key, plain, source)
    lines = [f"# {header}"]
    lines += [f"#   {key} = {format_value(_plain(value))}" for key, value in overrides.items()]
    return "\n".join(lines) + "\n\n" + format_document(data)
