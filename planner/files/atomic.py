"""Atomic file output: write to a temporary file in the same folder, then rename over the target.

A failed run therefore never leaves half a file behind, and a file that was already there is only
replaced once its successor is complete.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path


def _umask_mode() -> int:
    """The mode an ordinary new file gets (0666 less the umask); mkstemp would make it 0600."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _stage(path: Path, data: bytes) -> str:
    """A complete temporary sibling of `path` holding `data` (created exclusively: never through a link).
    An OSError names `path`, the file the user asked for, not the temporary one (which is removed)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise OSError(err.errno, err.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _umask_mode())
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(err.errno, err.strerror, str(path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    tmp = _stage(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Text with LF line endings, UTF-8."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def json_bytes(obj: object) -> bytes:
    """Deterministic JSON as cmpio writes it (sorted keys are not used: key order is the writer's, which
    is fixed), indented, LF, UTF-8."""
    return (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode("utf-8")


def write_json_atomic(path: str | Path, obj: object) -> Path:
    return write_bytes_atomic(path, json_bytes(obj))


def write_many_atomic(files: Iterable[tuple[str | Path, bytes]]) -> list[Path]:
    """Write several files so that either all appear or none of the new ones do.

    Every file is first written to a temporary sibling; only when all are complete are they renamed
    into place. If a rename fails midway, the files renamed so far stay (each is whole)."""
    staged: list[tuple[str, Path]] = []
    try:
        for path, data in files:
            path = Path(path)
            staged.append((_stage(path, data), path))
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise
    for tmp, path in staged:
        os.replace(tmp, path)
    return [p for _, p in staged]
