"""Atomic writes: a file appears complete under its final name or not at all; the checks
that let a command refuse an output path it could not write, or one that would overwrite its own
input or another of its outputs, before it starts any work (:func:`check_command_paths`); and
:func:`read_input`, the reading of an input file (a dataset, a log) with an error that names
it."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from slam_env.errors import DatasetError, OutputPathError

_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``, on any
    exception it is removed and ``path`` is left untouched.

    ``suffix`` is the temporary file's suffix, for writers that insist on one (numpy appends
    ``.npz`` to names without it); it defaults to ``path``'s own suffix.
    """
    target = check_output_file(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        descriptor, temporary = tempfile.mkstemp(
            dir=target.parent,
            prefix=f".{target.name}.",
            suffix=target.suffix if suffix is None else suffix,
        )
    except OSError as error:
        raise OutputPathError(f"{target}: cannot be written: {error.strerror or error}") from None
    os.close(descriptor)
    temporary_path = Path(temporary)
    # mkstemp creates the file private (0600); a finished file gets the usual umask mode.
    temporary_path.chmod(0o666 & ~_UMASK)
    try:
        yield temporary_path
        os.replace(temporary_path, target)
    except BaseException:
        temporary_path.unlink(missing_ok=True)
        raise


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_path(path) as temporary:
        temporary.write_bytes(data)


def write_text(path: str | os.PathLike[str], text: str) -> None:
    write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike[str], value: Any) -> None:
    write_text(path, json.dumps(value, indent=2, allow_nan=False) + "\n")


def check_output_file(path: str | os.PathLike[str], *, flag: str | None = None) -> Path:
    """``path`` as a ``Path`` if :func:`atomic_path` can write a file there: it is not a
    directory, and its parent directory exists, or can be created, and is writable. Creates
    nothing.

    Raises:
        OutputPathError: naming ``path`` (after ``flag``, the option that gave it, if any)
            and what was expected.
    """
    target = Path(path)
    where = _where(target, flag)
    if _is_directory(target, where):
        raise OutputPathError(f"{where}: is a directory; expected the path of a file to write")
    _check_writable_directory(target.parent, where, "the file")
    return target


def check_output_directory(path: str | os.PathLike[str], *, flag: str | None = None) -> Path:
    """``path`` as a ``Path`` if files can be written inside it: it is a writable directory,
    or it does not exist and can be created. Creates nothing.

    Raises:
        OutputPathError: naming ``path`` (after ``flag``, if any) and what was expected.
    """
    target = Path(path)
    where = _where(target, flag)
    if _exists(target, where) and not _is_directory(target, where):
        raise OutputPathError(
            f"{where}: is a file; expected a directory (an existing one, or one to create)"
        )
    _check_writable_directory(target, where, "the directory")
    return target


PathArgument = str | os.PathLike[str]
"""A path as a command line or a caller gives it."""


def check_command_paths(
    outputs: Mapping[str, PathArgument | None],
    inputs: Mapping[str, PathArgument | None] | None = None,
    *,
    output_directories: Mapping[str, PathArgument | None] | None = None,
) -> frozenset[str]:
    """The one check of a command's paths before any work: every output file can be written
    (:func:`check_output_file`), every output directory can hold files
    (:func:`check_output_directory`), and no output is, after symbolic links (and hard links),
    the same file as an input or as another output, which the command would destroy or
    write twice. Each mapping goes from the flag that gave a path (``"--json"``) to the path,
    None where the flag was not given. Inputs that do not exist are no files to protect (a
    shipped scenario's name). Creates nothing.

    Returns:
        The flags of the output files that exist now, which the command will replace.

    Raises:
        OutputPathError: naming both flags and paths where two coincide.
    """
    given = {flag: Path(path) for flag, path in outputs.items() if path}
    directories = {flag: Path(path) for flag, path in (output_directories or {}).items() if path}
    sources = {flag: Path(path) for flag, path in (inputs or {}).items() if path}
    for flag, path in given.items():
        check_output_file(path, flag=flag)
    for flag, path in directories.items():
        check_output_directory(path, flag=flag)
    protected = [
        (flag, path, "the input") for flag, path in sources.items() if os.path.lexists(path)
    ]
    for flag, path in {**given, **directories}.items():
        for other_flag, other_path, role in protected:
            if _same_file(path, other_path):
                consequence = (
                    "writing it would destroy the input"
                    if role == "the input"
                    else "both outputs would be written there, one over the other"
                )
                raise OutputPathError(
                    f"{flag} {path}: the same file as {other_flag} {other_path} ({role}); "
                    f"{consequence}: give {flag} another path"
                )
        protected.append((flag, path, "another output"))
    return frozenset(flag for flag, path in given.items() if os.path.lexists(path))


def _same_file(first: Path, second: Path) -> bool:
    """Whether two paths name one file: the same path once symbolic links are resolved, or
    (both existing) the same inode."""
    if os.path.realpath(first) == os.path.realpath(second):
        return True
    try:
        return os.path.samefile(first, second)
    except OSError:  # one of them does not exist (yet)
        return False


def read_input(path: Path, what: str = "file", *, limit: int | None = None) -> bytes:
    """The bytes of the input file ``path`` (the first ``limit`` of them, if given), or a
    DatasetError naming it: ``<path>: no such <what>`` or ``<path>: cannot read: <why>``."""
    try:
        with path.open("rb") as handle:
            return handle.read() if limit is None else handle.read(limit)
    except FileNotFoundError:
        raise DatasetError(f"{path}: no such {what}") from None
    except OSError as error:
        raise DatasetError(f"{path}: cannot read: {error.strerror or error}") from None


def _where(path: Path, flag: str | None) -> str:
    return f"{flag} {path}" if flag else str(path)


def _exists(path: Path, where: str) -> bool:
    try:
        return path.exists()
    except OSError as error:
        raise OutputPathError(f"{where}: cannot be inspected: {error.strerror or error}") from None


def _is_directory(path: Path, where: str) -> bool:
    try:
        return path.is_dir()
    except OSError as error:
        raise OutputPathError(f"{where}: cannot be inspected: {error.strerror or error}") from None


def _check_writable_directory(directory: Path, where: str, what: str) -> None:
    """Raise unless ``directory`` is, or can be created as, a writable directory: its nearest
    existing ancestor must be a directory, writable (and searchable) by this process."""
    existing = directory
    while not _exists(existing, where):
        existing = existing.parent
    if not _is_directory(existing, where):
        raise OutputPathError(
            f"{where}: {existing} is not a directory; expected {what} to be inside a directory"
        )
    # access() also answers EROFS (a read-only file system) for root, whom modes do not stop.
    if not os.access(existing, os.W_OK | os.X_OK):
        created = "" if existing == directory else f" (to create {directory} in)"
        raise OutputPathError(
            f"{where}: cannot write in directory {existing}{created}: it is not writable"
        )
