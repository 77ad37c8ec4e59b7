"""The bytes of a dataset file: a numpy ``.npz`` archive (a zip of ``.npy`` files,
deflate-compressed) with one extra member, ``metadata.json``, so that it opens without this
package (docs/dataset.md).

Writes are atomic and deterministic: members in sorted order, a fixed timestamp and mode, no
creation time, so the same content always gives the same bytes. Reads recognise what a file
is before they open it (empty, a single ``.npy``, a text log, not a zip), check the format
and version before they read any array, and never load a pickled object.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slam_env import files, resources
from slam_env.dataset.schema import check_format_and_version
from slam_env.errors import DatasetFormatError

METADATA_ENTRY = "metadata.json"

READ_COPIES = 3
"""Peak copies of a dataset's arrays while it is read: a member's bytes, its array and the
dataset's own copy."""
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # the earliest a zip can say: no creation time in the bytes
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a local file header; an empty archive's end
_NPY_MAGIC = b"\x93NUMPY"
_TEXT_BYTES = frozenset(range(0x20, 0x7F)) | {0x09, 0x0A, 0x0D}
_IMPORT_HINT = (
    "a recorded log must be converted into a dataset first: "
    "`slam-env import gutmann LOG --output FILE.npz` (a Gutmann AIBO log) or "
    "`slam-env import mrclam DIR --robot N --output FILE.npz` (a UTIAS MRCLAM directory)"
)


def write_archive(
    path: str | os.PathLike[str], metadata: Mapping[str, Any], arrays: Mapping[str, np.ndarray]
) -> Path:
    """Write ``metadata`` (JSON, keys sorted) and ``arrays`` (as ``<name>.npy``, names sorted)
    to ``path`` atomically and return the path; the bytes depend only on the content."""
    target = Path(path)
    text = json.dumps(metadata, indent=1, sort_keys=True, allow_nan=False)
    with files.atomic_path(target) as temporary:
        with zipfile.ZipFile(temporary, "w", allowZip64=True) as archive:
            with archive.open(_member_info(METADATA_ENTRY), "w") as member:
                member.write(text.encode("utf-8"))
            for name in sorted(arrays):
                with archive.open(_member_info(f"{name}.npy"), "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, arrays[name], allow_pickle=False)
    return target


def read_archive(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays (by member name without ``.npy``) and the metadata of the dataset file
    ``path``, checked as far as the bytes go: what the arrays hold is for
    :func:`~slam_env.dataset.schema.validate`.

    Raises:
        DatasetError: the file does not exist or cannot be read.
        DatasetFormatError: not an .npz of ours, truncated or corrupted, a member that is
            neither the metadata nor an ``.npy`` array, or an array that needs pickle.
        DatasetVersionError: written in a format version newer than this slam-env reads.
    """
    if path.is_dir():
        raise DatasetFormatError(
            f"{path}: is a directory, not a slam-env dataset file; {_IMPORT_HINT}"
        )
    head = files.read_input(path, "dataset file", limit=8)
    if not head:
        raise DatasetFormatError(f"{path}: is empty, not a slam-env dataset")
    if head.startswith(_NPY_MAGIC):
        raise DatasetFormatError(
            f"{path}: is a single .npy array, not a slam-env dataset (an .npz archive)"
        )
    if not head.startswith(_ZIP_MAGIC):
        hint = f"; it looks like text: {_IMPORT_HINT}" if _looks_like_text(head) else ""
        raise DatasetFormatError(
            f"{path}: is not a slam-env dataset: not an .npz (zip) archive "
            f"(it starts with {head[:4]!r}){hint}"
        )
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, EOFError, OSError) as error:
        raise DatasetFormatError(
            f"{path}: is truncated or corrupted: the zip archive cannot be opened ({error})"
        ) from None
    with archive:
        members = archive.namelist()
        if METADATA_ENTRY not in members:
            arrays = ", ".join(m.removesuffix(".npy") for m in members[:8]) or "none"
            raise DatasetFormatError(
                f"{path}: is an .npz/zip archive but not a slam-env dataset: it has no "
                f"'{METADATA_ENTRY}' entry (entries: {arrays})"
            )
        raw = _read_member(archive, METADATA_ENTRY, path)
        try:
            metadata = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as error:
            raise DatasetFormatError(
                f"{path}: '{METADATA_ENTRY}' is not valid JSON (corrupted?): {error}"
            ) from None
        check_format_and_version(metadata, str(path))
        size = sum(info.file_size for info in archive.infolist())
        resources.require(
            READ_COPIES * size,
            f"reading {path} ({resources.format_bytes(size)} of arrays uncompressed)",
        )
        arrays: dict[str, np.ndarray] = {}
        for member in members:
            if member == METADATA_ENTRY:
                continue
            name = member.removesuffix(".npy")
            if name == member:
                raise DatasetFormatError(
                    f"{path}: unexpected entry '{member}' (a dataset holds only "
                    f"'{METADATA_ENTRY}' and .npy arrays)"
                )
            data = _read_member(archive, member, path)
            try:
                arrays[name] = np.lib.format.read_array(io.BytesIO(data), allow_pickle=False)
            except (ValueError, OSError, EOFError) as error:
                raise DatasetFormatError(
                    f"{path}: array '{name}' cannot be read (corrupted?): {error}"
                ) from None
    return arrays, metadata


def _member_info(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.external_attr = 0o644 << 16
    return info


def _read_member(archive: zipfile.ZipFile, member: str, path: Path) -> bytes:
    try:
        return archive.read(member)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as error:
        raise DatasetFormatError(
            f"{path}: is truncated or corrupted: entry '{member}' cannot be read ({error})"
        ) from None


def _looks_like_text(head: bytes) -> bool:
    """Whether the first bytes of a file are plain ASCII text (a log, not a binary file)."""
    return all(byte in _TEXT_BYTES for byte in head)
