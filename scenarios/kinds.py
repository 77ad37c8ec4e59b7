"""Value kinds of the scenario schema: each kind parses one TOML value (raising a
:class:`~scenarios.errors.ScenarioError` that names the source, the dotted key and the
expectation), describes itself for error messages and dumps a value back to plain TOML data.

A schema field is declared with :func:`option`, which stores its kind and documentation in the
dataclass field's metadata.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import math
from collections.abc import Iterator, Mapping
from typing import Any

import estimators
from estimators import registry
from scenarios.errors import ScenarioError

REQUIRED = dataclasses.MISSING


def show(value: Any) -> str:
    """A value as it would look in TOML, for error messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show(item) for item in value) + "]"
    return repr(value)


class Context:
    """Where the values being parsed come from (a file path, ``<string>``, an override)."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, expected: str, got: Any = REQUIRED) -> ScenarioError:
        """The error to raise for ``key``; ``got`` omitted means the key is missing."""
        if got is REQUIRED:
            return ScenarioError(f"{self.source}: {key}: missing; expected {expected}")
        return ScenarioError(f"{self.source}: {key}: expected {expected}, got {show(got)}")

    def invalid(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: {key}: {message}")


def join(prefix: str, key: str | int) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _bound(value: float) -> str:
    return f"{value:g}"


@dataclasses.dataclass(frozen=True)
class Real:
    """A finite number, optionally within an interval (closed, or open at ``low``); TOML
    integers are accepted."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False

    def describe(self) -> str:
        if self.low is None and self.high is None:
            return "a number"
        if self.high is None:
            return f"a number {'>' if self.low_open else '>='} {_bound(self.low)}"
        if self.low is None:
            return f"a number <= {_bound(self.high)}"
        return (
            f"a number in {'(' if self.low_open else '['}{_bound(self.low)}, {_bound(self.high)}]"
        )

    def accepts(self, value: float) -> bool:
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or value <= self.high

    def parse(self, value: Any, key: str, context: Context) -> float:
        if not _is_number(value) or not math.isfinite(value) or not self.accepts(float(value)):
            raise context.fail(key, self.describe(), value)
        return float(value)

    def dump(self, value: float) -> float:
        return value


INT64_MAX = 2**63 - 1
"""The largest integer TOML promises to hold (64-bit signed) and the arrays keep (int64)."""


@dataclasses.dataclass(frozen=True)
class Integer:
    """An integer (not a boolean), optionally bounded below, and always above (inclusive):
    by ``high``, at most :data:`INT64_MAX` (Python's TOML reader accepts larger ones)."""

    low: int | None = None
    high: int = INT64_MAX

    def describe(self) -> str:
        high = "2^63 - 1" if self.high == INT64_MAX else f"{self.high:,}"
        return f"an integer from {'-2^63' if self.low is None else self.low} to {high}"

    def parse(self, value: Any, key: str, context: Context) -> int:
        if (
            not isinstance(value, int)
            or isinstance(value, bool)
            or (self.low is not None and value < self.low)
            or not -INT64_MAX - 1 <= value <= self.high
        ):
            raise context.fail(key, self.describe(), value)
        return value

    def dump(self, value: int) -> int:
        return value


@dataclasses.dataclass(frozen=True)
class Text:
    """A string, optionally one of a fixed set of choices, or non-empty."""

    choices: tuple[str, ...] = ()
    non_empty: bool = False

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(json.dumps(choice) for choice in self.choices)
        return "a non-empty string" if self.non_empty else "a string"

    def parse(self, value: Any, key: str, context: Context) -> str:
        if (
            not isinstance(value, str)
            or (self.choices and value not in self.choices)
            or (self.non_empty and not value.strip())
        ):
            raise context.fail(key, self.describe(), value)
        return value

    def dump(self, value: str) -> str:
        return value


@dataclasses.dataclass(frozen=True)
class Flag:
    """A boolean."""

    def describe(self) -> str:
        return "true or false"

    def parse(self, value: Any, key: str, context: Context) -> bool:
        if not isinstance(value, bool):
            raise context.fail(key, self.describe(), value)
        return value

    def dump(self, value: bool) -> bool:
        return value


@dataclasses.dataclass(frozen=True)
class Array:
    """An array of values of one kind, of a fixed length or at least ``min_items`` long;
    parsed into a tuple."""

    item: Any
    length: int | None = None
    min_items: int = 0

    def describe(self) -> str:
        items = self.item.describe()
        if self.length is not None:
            return f"an array of {self.length} items, each {items}"
        if self.min_items:
            return f"an array of at least {self.min_items} items, each {items}"
        return f"an array whose items are each {items}"

    def parse(self, value: Any, key: str, context: Context) -> tuple:
        if (
            not isinstance(value, list | tuple)
            or (self.length is not None and len(value) != self.length)
            or len(value) < self.min_items
        ):
            raise context.fail(key, self.describe(), value)
        return tuple(self.item.parse(item, join(key, i), context) for i, item in enumerate(value))

    def dump(self, value: tuple) -> list:
        return [self.item.dump(item) for item in value]


@dataclasses.dataclass(frozen=True)
class Table:
    """A TOML table parsed into the schema dataclass ``cls``."""

    cls: type

    def describe(self) -> str:
        return "a table"

    def parse(self, value: Any, key: str, context: Context) -> Any:
        return build(self.cls, value, key, context)

    def dump(self, value: Any) -> dict:
        return document(value)


@dataclasses.dataclass(frozen=True)
class OptionalTable(Table):
    """A table that may be left out (its value is then ``None``)."""

    def parse(self, value: Any, key: str, context: Context) -> Any:
        return None if value is None else build(self.cls, value, key, context)

    def dump(self, value: Any) -> dict | None:
        return None if value is None else document(value)


@dataclasses.dataclass(frozen=True)
class OptionalValue:
    """A value of ``kind`` that may be left out (its value is then ``None``, and a scenario
    written back leaves the key out)."""

    kind: Any

    def describe(self) -> str:
        return self.kind.describe()

    def parse(self, value: Any, key: str, context: Context) -> Any:
        return self.kind.parse(value, key, context)

    def dump(self, value: Any) -> Any:
        return None if value is None else self.kind.dump(value)


@dataclasses.dataclass(frozen=True)
class Tables:
    """An array of tables (``[[key]]``) parsed into a tuple of ``cls`` instances."""

    cls: type
    min_items: int = 0

    def describe(self) -> str:
        return "an array of tables"

    def parse(self, value: Any, key: str, context: Context) -> tuple:
        if not isinstance(value, list | tuple) or len(value) < self.min_items:
            expected = self.describe()
            if self.min_items:
                expected += f" with at least {self.min_items} entries"
            raise context.fail(key, expected, value)
        return tuple(build(self.cls, item, join(key, i), context) for i, item in enumerate(value))

    def dump(self, value: tuple) -> list:
        return [document(item) for item in value]


class FrozenMap(Mapping):
    """An immutable, hashable, picklable mapping (the estimator parameter tables)."""

    def __init__(self, items: Mapping | None = None) -> None:
        self._data = dict(items or {})

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(frozenset(self._data.items()))

    def __repr__(self) -> str:
        return f"FrozenMap({self._data!r})"


def _is_scalar(value: Any) -> bool:
    return isinstance(value, bool | int | str) or (
        isinstance(value, float) and math.isfinite(value)
    )


def _check_estimator_parameter(name: str, value: Any, default: Any) -> str | None:
    """Why ``value`` does not fit an estimator ``name`` parameter whose default is ``default``
    (None when it fits)."""
    if (
        isinstance(value, int)
        and not isinstance(value, bool)
        and not -INT64_MAX - 1 <= value <= INT64_MAX
    ):
        return f"an integer from -2^63 to 2^63 - 1 (estimator {name!r})"
    if default is inspect.Parameter.empty or default is None:
        return None
    if isinstance(default, bool) or isinstance(value, bool):
        fits = isinstance(default, bool) and isinstance(value, bool)
    elif isinstance(default, int | float):
        fits = _is_number(value) and (isinstance(default, float) or isinstance(value, int))
    elif isinstance(default, str):
        fits = isinstance(value, str)
    else:
        return None
    if fits:
        return None
    return f"a value of the type of its default {default!r} (estimator {name!r})"


def _check_estimator_values(
    name: str, table: dict[str, Any], accepted: Mapping[str, Any], key: str, context: Context
) -> None:
    """Check the values of estimator ``name``'s ``table`` (:func:`_estimator_problem`) and turn
    what it refuses into a ScenarioError naming ``key.<parameter>`` where the estimator's
    message starts with a parameter of the table, else ``key``.

    A table that leaves out a parameter without a default cannot build a plug-in alone (the
    experiment supplies the rest) and is left to the experiment."""
    if any(
        default is inspect.Parameter.empty and parameter not in table
        for parameter, default in accepted.items()
    ):
        return
    # The types are part of the cache key: True == 1 == 1.0 would share an entry.
    problem = _estimator_problem(
        name, tuple((parameter, type(value), value) for parameter, value in sorted(table.items()))
    )
    if problem is None:
        return
    parameter, separator, rest = problem.partition(":")
    if separator and parameter.strip() in table:
        raise context.invalid(join(key, parameter.strip()), f"{rest.strip()} (estimator {name!r})")
    raise context.invalid(key, f"estimator {name!r} refuses these values: {problem}")


@functools.lru_cache(maxsize=64)
def _estimator_problem(name: str, items: tuple[tuple[str, type, Any], ...]) -> str | None:
    """Why estimator ``name`` refuses the parameters ``items`` (``(parameter, type, value)``):
    its EstimatorError's message, or None.

    An estimator with a parameter class (the built-ins) is checked by the registry without
    being built, so that a table such as ``n_particles = 1000000`` allocates nothing; only a
    plug-in with its own constructor, which nothing else can check, is built from the table
    (and dropped at once). Cached: scenarios are loaded often (every env, every worker task)
    and their tables are few."""
    params = {parameter: value for parameter, _type, value in items}
    try:
        if registry.parameter_class(name) is None:
            estimators.make(name, **params)
        else:
            registry.check_parameters(name, params)
    except estimators.EstimatorError as error:
        return str(error)
    except Exception as error:  # a user's plug-in may raise anything on bad values
        return f"{type(error).__name__}: {error}"
    return None


@dataclasses.dataclass(frozen=True)
class EstimatorTables:
    """``[estimators.<name>]`` tables of scalar parameter values, for registered estimator
    names, checked by the registry (``estimators.registry.check_parameters``: the names, then
    the values, without building a built-in estimator)."""

    def describe(self) -> str:
        return "a table of [estimators.<name>] tables"

    def parse(self, value: Any, key: str, context: Context) -> FrozenMap:
        if not isinstance(value, Mapping):
            raise context.fail(key, self.describe(), value)
        if not value:
            return FrozenMap()
        known = estimators.names()
        tables = {}
        for name, table in value.items():
            table_key = join(key, name)
            if name not in known:
                raise context.invalid(
                    table_key,
                    f"unknown estimator {name!r}; registered estimators: "
                    + (", ".join(known) or "none"),
                )
            if not isinstance(table, Mapping):
                raise context.fail(table_key, "a table of parameter values", table)
            accepted = estimators.parameters(name)
            checked = {}
            for parameter, parameter_value in table.items():
                parameter_key = join(table_key, parameter)
                try:
                    registry.check_parameters(name, {parameter: parameter_value}, values=False)
                except estimators.ParameterError as error:
                    raise context.invalid(parameter_key, str(error)) from None
                if not _is_scalar(parameter_value):
                    raise context.fail(
                        parameter_key,
                        "a scalar (number, string or boolean)",
                        parameter_value,
                    )
                mismatch = _check_estimator_parameter(
                    name, parameter_value, accepted.get(parameter, inspect.Parameter.empty)
                )
                if mismatch:
                    raise context.fail(parameter_key, mismatch, parameter_value)
                checked[parameter] = parameter_value
            _check_estimator_values(name, checked, accepted, table_key, context)
            tables[name] = FrozenMap(checked)
        return FrozenMap(tables)

    def dump(self, value: Mapping) -> dict:
        return {name: dict(table) for name, table in value.items()}


def option(kind: Any, default: Any = REQUIRED, doc: str = "") -> Any:
    """A schema field of ``kind`` (required when ``default`` is omitted)."""
    metadata = {"kind": kind, "doc": doc}
    if default is REQUIRED:
        return dataclasses.field(metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def schema_fields(cls: type) -> Iterator[dataclasses.Field]:
    """The fields of a schema dataclass that correspond to TOML keys."""
    return (field for field in dataclasses.fields(cls) if "kind" in field.metadata)


def build(cls: type, table: Any, key: str, context: Context) -> Any:
    """Parse the TOML ``table`` at dotted ``key`` into the schema dataclass ``cls``, then run the
    class's cross-field checks (``cls.check(instance, key, context)`` when defined)."""
    if not isinstance(table, Mapping):
        raise context.fail(key or "<document>", "a table", table)
    fields = {field.name: field for field in schema_fields(cls)}
    for name in table:
        if name not in fields:
            where = key or "the top level"
            raise context.invalid(
                join(key, name),
                f"unknown key; {where} takes: {', '.join(fields)}",
            )
    values = {}
    for name, field in fields.items():
        kind = field.metadata["kind"]
        field_key = join(key, name)
        if name in table:
            values[name] = kind.parse(table[name], field_key, context)
        elif field.default is REQUIRED:
            raise context.fail(field_key, kind.describe())
    instance = cls(**values)
    check = getattr(cls, "check", None)
    if check is not None:
        check(instance, key, context)
    return instance


def document(instance: Any) -> dict:
    """A schema dataclass instance as plain TOML data (every key, defaults included; ``None``
    optional tables left out)."""
    result = {}
    for field in schema_fields(type(instance)):
        value = field.metadata["kind"].dump(getattr(instance, field.name))
        if value is not None:
            result[field.name] = value
    return result
