"""Atomic writes, the output path checks that commands run before any work, and the reading
of input files."""

from __future__ import annotations

import os

import pytest

from slam_env import files
from slam_env.errors import DatasetError, OutputPathError

ROOT = os.geteuid() == 0


def test_a_file_in_missing_directories_is_writable_and_they_are_created_on_write(tmp_path):
    target = tmp_path / "new" / "deeper" / "out.json"
    assert files.check_output_file(target) == target
    assert not (tmp_path / "new").exists(), "the check creates nothing"
    files.write_json(target, {"a": 1})
    assert target.read_text() == '{\n  "a": 1\n}\n'


def test_a_directory_is_not_a_file_to_write(tmp_path):
    with pytest.raises(OutputPathError, match="is a directory; expected the path of a file") as e:
        files.check_output_file(tmp_path, flag="--json")
    assert str(e.value).startswith(f"--json {tmp_path}: ")
    with pytest.raises(OutputPathError, match="is a directory"):
        files.write_json(tmp_path, {})
    assert sorted(tmp_path.iterdir()) == []


def test_a_parent_that_is_a_file_is_refused(tmp_path):
    blocker = tmp_path / "plain"
    blocker.write_text("x")
    for target in (blocker / "out.json", blocker / "sub" / "out.json"):
        with pytest.raises(OutputPathError, match=f"{blocker} is not a directory") as caught:
            files.check_output_file(target)
        assert str(target) in str(caught.value)
        with pytest.raises(OutputPathError, match="is not a directory"):
            files.write_text(target, "never")
    assert blocker.read_text() == "x"


def test_an_unwritable_directory_is_refused(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    if ROOT:  # modes do not stop root: stand in for a read-only file system (EROFS)
        access = os.access
        monkeypatch.setattr(
            os, "access", lambda path, mode: access(path, mode) and os.fspath(path) != str(locked)
        )
    try:
        for target in (locked / "out.json", locked / "sub" / "out.json"):
            with pytest.raises(OutputPathError, match=f"cannot write in directory {locked}"):
                files.check_output_file(target)
        with pytest.raises(OutputPathError, match="cannot write in directory"):
            files.check_output_directory(locked / "report")
    finally:
        locked.chmod(0o700)


def test_an_output_directory_exists_or_can_be_created_but_is_no_file(tmp_path):
    assert files.check_output_directory(tmp_path) == tmp_path
    assert files.check_output_directory(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert not (tmp_path / "a").exists()
    existing = tmp_path / "report.md"
    existing.write_text("x")
    with pytest.raises(OutputPathError, match="is a file; expected a directory") as caught:
        files.check_output_directory(existing, flag="--output")
    assert str(caught.value).startswith(f"--output {existing}: ")
    with pytest.raises(OutputPathError, match=f"{existing} is not a directory"):
        files.check_output_directory(existing / "inside")


def test_an_input_file_is_read_whole_or_its_first_bytes(tmp_path):
    path = tmp_path / "log.dat"
    path.write_bytes(b"obs: 1 0 0 0 0\n")
    assert files.read_input(path) == b"obs: 1 0 0 0 0\n"
    assert files.read_input(path, limit=4) == b"obs:"


def test_a_missing_input_file_is_named_with_what_it_should_be(tmp_path):
    absent = tmp_path / "absent.dat"
    with pytest.raises(DatasetError, match=r"no such file$") as caught:
        files.read_input(absent)
    assert str(caught.value) == f"{absent}: no such file"
    with pytest.raises(DatasetError, match=r"no such log file$"):
        files.read_input(absent, "log file")


def test_an_unreadable_input_says_why(tmp_path):
    with pytest.raises(DatasetError, match="cannot read: Is a directory") as caught:
        files.read_input(tmp_path, "dataset file")
    assert str(caught.value).startswith(f"{tmp_path}: cannot read: ")


def test_an_output_that_is_an_input_or_another_output_is_refused_naming_both_flags(tmp_path):
    data = tmp_path / "data.npz"
    data.write_bytes(b"input")
    link = tmp_path / "link.npz"
    link.symlink_to(data)
    hard = tmp_path / "hard.npz"
    os.link(data, hard)
    for output in (data, link, hard, tmp_path / "sub" / ".." / "data.npz"):
        with pytest.raises(OutputPathError) as caught:
            files.check_command_paths({"--json": output}, {"--dataset": data})
        message = str(caught.value)
        assert message.startswith(f"--json {output}: the same file as --dataset {data}")
        assert "would destroy the input" in message
    with pytest.raises(OutputPathError, match=r"--save .* the same file as --output"):
        files.check_command_paths({"--output": tmp_path / "x.npz", "--save": tmp_path / "x.npz"})
    with pytest.raises(OutputPathError, match=r"--output .* the same file as --log"):
        files.check_command_paths({"--output": link}, {"--log": hard})
    assert data.read_bytes() == b"input"


def test_the_path_check_returns_the_outputs_it_will_replace(tmp_path):
    existing = tmp_path / "old.json"
    existing.write_text("{}")
    replacing = files.check_command_paths(
        {"--json": existing, "--save": tmp_path / "new.rrd", "--plot": None},
        {"--scenario": "gutmann", "--dataset": None},  # a name that is no file protects nothing
    )
    assert replacing == {"--json"}
    assert files.check_command_paths({"--output": "gutmann"}, {"--scenario": "gutmann"}) == set()
    with pytest.raises(OutputPathError, match="is a file; expected a directory"):
        files.check_command_paths({}, output_directories={"--output": existing})
