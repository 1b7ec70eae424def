"""Atomic file output: write to a temporary file in the same folder, then rename over the target.

A failed run therefore never leaves half a file behind, and a file that was already there is only
replaced once its successor is complete.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def _umask_mode() -> int:
    """The mode an ordinary new file gets (0666 less the umask); mkstemp would make it 0600."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _stage(path: Path, data: bytes, sync: bool = True) -> str:
    """A complete temporary sibling of `path` holding `data` (created exclusively: never through a link),
    on the disk unless `sync` is False (the caller then syncs it: `_sync_all`). An OSError names `path`,
    the file the user asked for, not the temporary one (which is removed)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise OSError(err.errno, err.strerror, str(path)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if sync:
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
            staged.append((_stage(path, data, sync=False), path))
        _sync_all(staged)
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise
    for tmp, path in staged:
        os.replace(tmp, path)
    return [p for _, p in staged]


# fsync one file after another costs a journal commit each (ext4 here: 101 files of a 24-UAV plan
# folder, 0.36-0.41 s); issued together, the commits are shared (0.02-0.03 s with 8 at a time).
SYNC_THREADS = 8


def _sync_all(staged: list[tuple[str, Path]]) -> None:
    """Every staged file on the disk before any is renamed: fsync from a few threads at once (fsync
    leaves the interpreter free, and the file system commits concurrent syncs together). An OSError
    names the file the user asked for."""

    def sync(item: tuple[str, Path]) -> None:
        tmp, path = item
        try:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as err:
            raise OSError(err.errno, err.strerror, str(path)) from None

    if len(staged) <= 1:
        for item in staged:
            sync(item)
        return
    with ThreadPoolExecutor(min(SYNC_THREADS, len(staged))) as pool:
        for _ in pool.map(sync, staged):  # the first failure is raised, after every sync has ended
            pass
