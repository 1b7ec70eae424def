"""A small on-disk cache for values that are slow to compute and fully determined by their inputs.

Used for the terrain's slope bound (planner/world/terrain.py `slope_bound`): a 25 m grid of the terrain
formula over the whole flight space, 0.15-0.35 s of every plan's start-up for one number.

The folder is `$CMPIO_CACHE_DIR`, else `$XDG_CACHE_HOME/cmpio`, else `~/.cache/cmpio`; `CMPIO_CACHE_DIR=off`
turns the cache off. A value is stored under the SHA-256 of its key: the caller's inputs (frozen
dataclasses, whose repr writes every float to the bit), a format version, and what else changes the
computed number -- numpy's version and the machine (numpy's sin and exp differ in the last bit between
versions and instruction sets). Entries are written atomically (temporary file + rename) in a folder
only the user may write; anything unreadable, malformed or not finite is ignored and recomputed, so a
damaged or planted file can cost time but never change a plan.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

FORMAT = 1


def cache_dir() -> Path | None:
    """The cache folder, or None when turned off."""
    configured = os.environ.get("CMPIO_CACHE_DIR")
    if configured is not None:
        if configured.strip().lower() in {"", "0", "off", "no", "false"}:
            return None
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "cmpio"


def _path(kind: str, key: object) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    text = repr((FORMAT, kind, key, np.__version__, platform.machine()))
    return folder / f"{kind}-{hashlib.sha256(text.encode()).hexdigest()[:32]}.json"


def cached_float(kind: str, key: object, compute: Callable[[], float]) -> float:
    """compute(), or the value stored for (kind, key) by an earlier call of this or another process."""
    path = _path(kind, key)
    if path is not None:
        stored = _read(path)
        if stored is not None:
            return stored
    value = float(compute())
    if path is not None:
        _write(path, value)
    return value


def _read(path: Path) -> float | None:
    try:
        if path.is_symlink() or not path.is_file():
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
        value = float.fromhex(data["value"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return value if math.isfinite(value) else None


def _write(path: Path, value: float) -> None:
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump({"value": value.hex()}, f)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        pass  # a read-only home or a full disk: the value is recomputed next time
