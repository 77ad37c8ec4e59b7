"""A strict, fast reader of whitespace-separated numeric tables (the MRCLAM ``.dat`` files).

Windows line endings and leading/trailing blanks are stripped, blank lines and ``#`` comment
lines are skipped; every other line must hold exactly the expected number of finite numbers,
or :class:`~slam_env.errors.LogParseError` names the file and the 1-based line.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slam_env.errors import LogParseError
from slam_env.files import read_input


@dataclass(frozen=True)
class LogTable:
    """The data rows of one table file.

    Attributes:
        path: the file.
        values: (N, C) float64, one row per data line.
        lines: (N,) int64 1-based line number of each row in the file.
        sha256: hex digest of the file's bytes (provenance).
    """

    path: Path
    values: np.ndarray
    lines: np.ndarray
    sha256: str

    def column(self, index: int) -> np.ndarray:
        return self.values[:, index]

    def fail(self, row: int, problem: str) -> LogParseError:
        """A LogParseError at data row ``row``."""
        return LogParseError(self.path, int(self.lines[row]), problem)

    def check_non_decreasing(self, index: int, name: str) -> None:
        """Raise at the first row whose column ``index`` is smaller than the row before."""
        backwards = np.flatnonzero(np.diff(self.values[:, index]) < 0)
        if backwards.size:
            row = int(backwards[0]) + 1
            raise self.fail(
                row,
                f"{name} {self.values[row, index]!r} is earlier than the previous line's "
                f"{self.values[row - 1, index]!r}",
            )


def read_table(
    path: Path, names: tuple[str, ...], integer_columns: tuple[int, ...] = ()
) -> LogTable:
    """Read ``path`` as a table whose columns are ``names``.

    Columns listed in ``integer_columns`` must hold integral values. Raises DatasetError when
    the file is missing or unreadable, LogParseError (file, line) for a malformed line.
    """
    data = read_input(path)
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise LogParseError(path, line, "not ASCII text") from None
    rows: list[str] = []
    numbers: list[int] = []
    for number, line in enumerate(text.split("\n"), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            rows.append(stripped)
            numbers.append(number)
    columns = len(names)
    lines = np.asarray(numbers, dtype=np.int64)
    digest = hashlib.sha256(data).hexdigest()
    if not rows:
        return LogTable(path, np.empty((0, columns)), lines, digest)
    try:
        values = np.loadtxt(rows, dtype=np.float64, ndmin=2, comments=None)
    except ValueError as error:
        raise _first_bad_line(path, rows, numbers, names) or LogParseError(
            path, None, str(error)
        ) from None
    if values.shape[1] != columns:
        raise _first_bad_line(path, rows, numbers, names) or LogParseError(
            path, None, f"expected {columns} columns, found {values.shape[1]}"
        )
    table = LogTable(path, values, lines, digest)
    finite = np.isfinite(values)
    if not finite.all():
        row, col = np.argwhere(~finite)[0]
        raise table.fail(int(row), f"{names[col]} is {rows[row].split()[col]!r}, not finite")
    for col in integer_columns:
        fractional = np.flatnonzero(values[:, col] != np.round(values[:, col]))
        if fractional.size:
            row = int(fractional[0])
            raise table.fail(row, f"{names[col]} is {rows[row].split()[col]!r}, not an integer")
    return table


def _first_bad_line(
    path: Path, rows: list[str], numbers: list[int], names: tuple[str, ...]
) -> LogParseError | None:
    """The error at the first line that numpy cannot read as ``len(names)`` numbers (the slow
    path, taken only once a file is known to be malformed)."""
    expected = f"{len(names)} numbers ({', '.join(names)})"
    for row, number in zip(rows, numbers, strict=True):
        tokens = row.split()
        if len(tokens) != len(names):
            return LogParseError(path, number, f"expected {expected}, found {len(tokens)}: {row!r}")
        for token, name in zip(tokens, names, strict=True):
            try:
                np.loadtxt([token], dtype=np.float64, comments=None)
            except ValueError:
                return LogParseError(path, number, f"{name} is {token!r}, not a number")
    return None
