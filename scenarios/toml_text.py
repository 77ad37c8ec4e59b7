"""Writing plain TOML data (the dicts, lists and scalars ``tomllib`` yields) back as TOML
text: what ``scenarios.dumps`` and ``Scenario.with_overrides`` write. Tables are written as
``[a.b]`` sections, arrays of tables as ``[[a.b]]``, every other value inline."""

from __future__ import annotations

import re
from typing import Any

from scenarios.errors import ScenarioError

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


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


def format_value(value: Any) -> str:
    """``value`` (a boolean, number, string, list or dict of such) as an inline TOML value.
    Raises :class:`ScenarioError` for anything else."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list):
        return "[" + ", ".join(format_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {format_value(v)}" for k, v in value.items()) + "}"
    raise ScenarioError(f"cannot write {value!r} as TOML")


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def format_document(data: dict) -> str:
    """The TOML document whose parsing gives ``data`` back: its plain keys first, then a
    section per table and per entry of each array of tables, in ``data``'s order."""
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
        lines.extend(f"{_key(key)} = {format_value(value)}" for key, value in plain.items())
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
