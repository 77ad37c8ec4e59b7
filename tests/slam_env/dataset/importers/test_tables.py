"""The strict reader of numeric table files on its own: what it skips, what it keeps of each
row, and the file and line of every malformed one."""

from __future__ import annotations

import hashlib
import re

import numpy as np
import pytest

from slam_env.dataset.importers.tables import LogTable, read_table
from slam_env.errors import DatasetError, LogParseError

NAMES = ("time", "barcode", "range")


def test_rows_keep_their_line_numbers_and_the_file_its_digest(tmp_path):
    path = tmp_path / "Robot1_Measurement.dat"
    data = b"# header\r\n1.0 5 2.5\r\n\r\n   \r\n 2.0 6 0.5  \r\n# end\r\n"
    path.write_bytes(data)
    table = read_table(path, NAMES, (1,))
    assert isinstance(table, LogTable) and table.path == path
    np.testing.assert_array_equal(table.values, [[1.0, 5.0, 2.5], [2.0, 6.0, 0.5]])
    np.testing.assert_array_equal(table.lines, [2, 5])
    np.testing.assert_array_equal(table.column(2), [2.5, 0.5])
    assert table.sha256 == hashlib.sha256(data).hexdigest()


def test_a_file_of_comments_is_an_empty_table(tmp_path):
    path = tmp_path / "empty.dat"
    path.write_text("# nothing here\n\n")
    table = read_table(path, NAMES)
    assert table.values.shape == (0, 3) and table.lines.shape == (0,)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("2.0 6", "expected 3 numbers (time, barcode, range), found 2"),
        ("2.0 6 0.5 1", "expected 3 numbers (time, barcode, range), found 4"),
        ("2.0 six 0.5", "barcode is 'six', not a number"),
        ("2.0 6 nan", "range is 'nan', not finite"),
        ("2.0 6.5 0.5", "barcode is '6.5', not an integer"),
    ],
)
def test_a_malformed_line_is_named(tmp_path, line, message):
    path = tmp_path / "table.dat"
    path.write_text(f"1.0 5 2.5\n# note\n{line}\n")
    with pytest.raises(LogParseError, match=re.escape(message)) as caught:
        read_table(path, NAMES, (1,))
    assert caught.value.line == 3 and caught.value.path == str(path)


def test_text_that_is_not_ascii_names_its_line(tmp_path):
    path = tmp_path / "table.dat"
    path.write_bytes(b"1.0 5 2.5\n2.0 5 \xc3\xa9\n")
    with pytest.raises(LogParseError, match="not ASCII text") as caught:
        read_table(path, NAMES)
    assert caught.value.line == 2


def test_time_going_backwards_is_named_at_its_line(tmp_path):
    path = tmp_path / "table.dat"
    path.write_text("1.0 5 2.5\n\n3.0 5 2.5\n2.0 5 2.5\n")
    table = read_table(path, NAMES)
    with pytest.raises(
        LogParseError, match=r"time \S*2\.0\S* is earlier than the previous line's \S*3\.0"
    ):
        table.check_non_decreasing(0, "time")
    assert table.fail(2, "x").line == 4


def test_a_missing_table_is_a_dataset_error(tmp_path):
    with pytest.raises(DatasetError, match=re.escape("Barcodes.dat: no such file")):
        read_table(tmp_path / "Barcodes.dat", ("subject", "barcode"))
