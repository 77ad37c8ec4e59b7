"""Writing TOML text: every value kind, quoted keys and escapes, tables and arrays of tables,
read back by ``tomllib`` as written."""

from __future__ import annotations

import tomllib

import pytest

from scenarios import ScenarioError
from scenarios.toml_text import format_document, format_value


def test_values_are_written_inline():
    assert format_value(True) == "true" and format_value(False) == "false"
    assert format_value(3) == "3" and format_value(0.1) == "0.1"
    assert format_value(1e-300) == "1e-300"
    assert format_value([1, [2.5, "a"]]) == '[1, [2.5, "a"]]'
    assert format_value({"a b": 1, "c": [True]}) == '{"a b" = 1, c = [true]}'


def test_strings_are_escaped():
    text = 'quote " backslash \\ tab \t newline \n bell \x07 delete \x7f é'
    assert tomllib.loads(f"s = {format_value(text)}")["s"] == text
    assert format_value("\x07") == '"\\u0007"'


def test_anything_else_is_refused():
    with pytest.raises(ScenarioError, match="cannot write None as TOML"):
        format_value(None)
    with pytest.raises(ScenarioError, match="cannot write"):
        format_value({"a": object()})


def test_a_document_reads_back_as_written():
    data = {
        "name": "x",
        "odd key": 1.5,
        "empty": {},
        "table": {"a": [1, 2], "inner": {"b": "c"}, "points": [[0.0, 1.0]]},
        "items": [{"id": 0, "sub": {"k": True}}, {"id": 1}],
        "only_nested": {"deeper": {"v": 2}},
    }
    text = format_document(data)
    assert tomllib.loads(text) == data
    assert text.splitlines()[:2] == ['name = "x"', '"odd key" = 1.5']
    assert "[[items]]" in text and "[table.inner]" in text and "[only_nested]" not in text
