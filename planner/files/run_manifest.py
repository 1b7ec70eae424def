"""What a run folder holds: `manifest.json` records, per step, the files the step wrote and the files it
was made from (both with their SHA-256), so that a later step can clear the outputs an older run left.

A step's record goes stale when one of its inputs is no longer the file it was made from (planned again,
missions written again) or is gone; the files of a stale record are then removed, and so are the files
the step itself wrote last time and did not write again (UAV4-6's missions after a 3-UAV plan replaced a
6-UAV one). Removal cascades: a removed flight.json makes the replay stale too.

Only files the manifest names, inside the folder, that are still byte for byte what cmpio wrote are
removed: a file someone edited since is left in place (and reported), and a name that leaves the folder
(`../x`, `/etc/x`, a link) is never touched. The manifest is a cleanup aid, not the safety check: every
reader still checks that its inputs belong together (schedules and flight.json carry the plan's
SHA-256, flight.json its outputs'), so an unreadable manifest is only a warning, and a folder written
before manifests existed is cleared from the next step on.

Order of a step: its outputs are written (atomically, each file whole), then the stale files are
removed, then the manifest is replaced. A kill between the last two leaves records naming files that are
gone; they are stale at the next step and dropped.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import stat
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from planner.files.atomic import write_json_atomic
from planner.files.safe_read import decode_utf8, loads_json, read_regular_bytes

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "cmpio-run-manifest"
MANIFEST_VERSION = 1
# A name in the folder or one level below it (figures/map.png): letters, digits, '.', '_', '-'.
ABSENT = "0" * 64  # the digest recorded for an input that was not there (its appearance makes the record stale)
_NAME = re.compile(r"^[A-Za-z0-9_-][A-Za-z0-9._-]{0,199}(/[A-Za-z0-9_-][A-Za-z0-9._-]{0,199})?$")


class ManifestError(Exception):
    """manifest.json is not one cmpio wrote (the message is one line naming the file)."""


def file_sha256(path: Path) -> str | None:
    """SHA-256 of the regular file at `path` (not followed through a link), or None if there is none."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        with os.fdopen(os.dup(fd), "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError:
        return None
    finally:
        os.close(fd)


def _safe_name(folder: Path, name: Any) -> bool:
    """Whether `name` is a plain relative name inside `folder` (no '..', no absolute path, no link on
    the way out of the folder)."""
    if not isinstance(name, str) or not _NAME.match(name) or ".." in name.split("/"):
        return False
    parent = (folder / name).parent
    return not parent.is_symlink() and (parent == folder or parent.parent == folder)


def _check(obj: Any, path: Path) -> dict[str, dict[str, dict[str, str]]]:
    if not isinstance(obj, dict) or obj.get("format") != MANIFEST_FORMAT or obj.get("version") != MANIFEST_VERSION:
        raise ManifestError(
            f"{path}: not a cmpio run manifest (format {MANIFEST_FORMAT!r}, version {MANIFEST_VERSION})"
        )
    steps = obj.get("steps")
    if not isinstance(steps, dict):
        raise ManifestError(f"{path}: steps: must be an object of step records")
    hexdigest = re.compile(r"^[0-9a-f]{64}$")
    for step, rec in steps.items():
        if not isinstance(rec, dict) or set(rec) != {"inputs", "outputs"}:
            raise ManifestError(f"{path}: steps.{step}: must hold exactly 'inputs' and 'outputs'")
        for part in ("inputs", "outputs"):
            files = rec[part]
            if not isinstance(files, dict) or not all(
                isinstance(k, str) and isinstance(v, str) and hexdigest.match(v) for k, v in files.items()
            ):
                raise ManifestError(f"{path}: steps.{step}.{part}: must map file names to SHA-256 digests")
    return steps


def read_manifest(folder: Path) -> dict[str, dict[str, dict[str, str]]]:
    """The folder's step records ({} if it has no manifest); ManifestError if the manifest is not one
    cmpio wrote."""
    path = Path(folder) / MANIFEST_NAME
    if not path.exists() and not path.is_symlink():
        return {}
    data = read_regular_bytes(path, "run manifest", "json", ManifestError)
    return _check(loads_json(decode_utf8(data, path, ManifestError), path, ManifestError), path)


def _digests(folder: Path, names: Iterable[str], absent: bool) -> dict[str, str]:
    """name -> SHA-256 of the file; a missing file is left out, or recorded as ABSENT if `absent`."""
    out = {}
    for name in names:
        digest = file_sha256(folder / name)
        if digest is not None or absent:
            out[name] = digest or ABSENT
    return out


def _relative(folder: Path, paths: Iterable[str | Path]) -> list[str]:
    names = []
    for p in paths:
        p = Path(p)
        names.append(p.relative_to(folder).as_posix() if p.is_absolute() else p.as_posix())
    return names


def record_step(
    folder: str | Path,
    step: str,
    outputs: Iterable[str | Path],
    inputs: Iterable[str | Path] = (),
    warn: Callable[[str], None] | None = None,
) -> list[str]:
    """Record that `step` wrote `outputs` from `inputs` (paths in `folder`, absolute or relative to it),
    and remove the outputs older runs left that no longer belong (see the module docstring).
    Returns the names removed, in order. Call it after the step's files are written and while the
    folder is locked."""
    folder = Path(folder).absolute()
    say = warn or (lambda text: None)
    try:
        steps = read_manifest(folder)
    except ManifestError as err:
        say(f"{err}; not used (outputs of older runs are not cleared this time), written again")
        steps = {}
    written = set(_relative(folder, outputs))
    new = {
        "inputs": _digests(folder, _relative(folder, inputs), absent=True),
        "outputs": _digests(folder, sorted(written), absent=False),
    }

    removed: list[str] = []
    doomed: dict[str, str] = {}  # name -> the SHA-256 cmpio wrote it with
    old = steps.pop(step, None)
    if old is not None:
        doomed.update({n: h for n, h in old["outputs"].items() if n not in written})
    steps[step] = new
    changed = True
    while changed:  # a stale record's outputs go, which can make further records stale
        changed = False
        for other, rec in list(steps.items()):
            if other == step:
                continue
            if any(
                (file_sha256(folder / n) or ABSENT) != h or n in doomed
                for n, h in rec["inputs"].items()
                if _safe_name(folder, n)
            ):
                del steps[other]
                doomed.update({n: h for n, h in rec["outputs"].items() if n not in written})
                changed = True
    kept = {n for rec in steps.values() for n in rec["outputs"]}  # another step's current output stays
    for name in sorted(doomed):
        if name in kept or not _safe_name(folder, name):
            continue
        path = folder / name
        digest = file_sha256(path)
        if digest is None:
            continue
        if digest != doomed[name]:
            say(f"{path}: belongs to an older run but was changed since cmpio wrote it: left in place")
            continue
        try:
            path.unlink()
            removed.append(name)
        except OSError as err:
            say(f"{path}: belongs to an older run, cannot remove it ({err.strerror})")
    for sub in sorted({Path(n).parent for n in removed} - {Path(".")}):
        with contextlib.suppress(OSError):  # figures/ once its last figure went; left if not empty
            (folder / sub).rmdir()
    write_json_atomic(folder / MANIFEST_NAME, {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION, "steps": steps})
    return removed


def step_outputs(folder: str | Path, step: str) -> list[str]:
    """The names `step` last recorded as its outputs ([] without a record or a readable manifest)."""
    try:
        rec = read_manifest(Path(folder)).get(step)
    except ManifestError:
        return []
    return sorted(rec["outputs"]) if rec else []
