"""The plan folder (a run folder): the one object that opens, checks and reads its files, and writes them.

    folder = PlanFolder(Path("plans/plateau"), FlightError)
    plan = folder.plan()                    # plan.json, checked (planner/files/plan_file.py)
    data = folder.read("UAV1.waypoints", "mission")   # bytes, read once and kept
    folder.write([(folder.file("flight.json"), data)])  # one atomic batch
    folder.record("flight", written, inputs)             # manifest.json, stale outputs removed

Every command reads and writes a run folder through this object (tests/planner/files/test_folder.py fails
if another module opens a file itself): plan.json, scenario.toml, the missions (`.waypoints`,
`.plan`), schedules, `.parm`, `timing.json`, `convergence.json`, the flight's outputs
(`flight.json`, trajectories, tlogs), the figures and replay, `manifest.json` and the lock.

It lives in `planner` because it only deals in bytes, the checks every reader shares (planner/files/safe_read.py:
regular files, size limits, strict JSON) and the formats the planner owns (plan.json, the manifest,
the lock). The formats of the other packages are parsed by their own modules from the bytes it hands
out: mission files by `mission/reader.py` (MAVLink stays out of `planner`), trajectories and
flight.json by `flightsim/plan_folder.py`. So the import direction planner <- mission <- flightsim holds
and each format still has one owner.

A file is read once per object: a second `read` of the same name returns the bytes already read, so
a flight hashes exactly the plan.json it parsed. Writing a file through `write` forgets what was read
of it. Errors are one line, of the class the caller gives (`error=`: ScenarioError, MissionError,
FlightError ...), so each package keeps raising its own.
"""

from __future__ import annotations

import copy
import fcntl
import hashlib
import os
import re
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from planner.files.atomic import write_bytes_atomic, write_many_atomic
from planner.files.plan_file import PlanFileError, check_plan, check_scenario_beside
from planner.files.run_manifest import read_manifest, record_step, step_outputs
from planner.files.safe_read import decode_utf8, loads_json, read_regular_bytes

PLAN = "plan.json"
SCENARIO = "scenario.toml"
LOCK_NAME = ".cmpio.lock"
MISSION_SUFFIXES = (".waypoints", ".plan")  # a UAV's mission: the first one present is flown
# The size class of a file by its name's end (planner/files/safe_read.py MAX_BYTES); anything else is JSON.
_KINDS = {
    ".waypoints": "mission",
    ".parm": "parameters",
    ".toml": "scenario",
    ".csv": "trajectory",
    ".jsonl": "journal",
}

# folder -> its lock's descriptor, held until the process ends (`cmpio run` locks --out, then reads it as
# a plan folder: a second flock from this process on the same file would fail)
LOCKED: dict[Path, int] = {}

# A sub-folder's swap (`PlanFolder.replace_folder`) goes through three staging names beside DIR/NAME/,
# each carrying the pid of the command that made it: `.NAME-new-PID-*` (the new folder, being filled),
# `.NAME-old-PID` (the last folder, whole, moved aside for the one rename) and `.NAME-del-PID` (the last
# folder once the new one is in place, being removed). `clean_staging` reads a killed command's leftovers
# by these names.
# (A `-new-` folder of an earlier cmpio, `.NAME-new-` and mkdtemp's 8 characters, has no pid.)
_STAGING = re.compile(r"\.(?P<name>[^/]+?)-(?P<stage>new|old|del)-(?:(?P<pid>\d+)(?:-[^/]*)?|[a-z0-9_]{8})")


class PlanFolderError(Exception):
    """A run folder's file that cannot be read (one line naming the file), when the caller gives no class."""


def kind_of(name: str) -> str:
    """The size class (safe_read.MAX_BYTES) of the file `name`."""
    return _KINDS.get(Path(name).suffix.lower(), "json")


class PlanFolder:
    """One run folder, its files read lazily and kept (see the module docstring)."""

    def __init__(self, path: str | Path, error: type[Exception] = PlanFolderError) -> None:
        self.path = Path(path)
        self.error = error
        self._bytes: dict[str, bytes] = {}
        self._scenario: Any = None
        self._plan: dict[str, Any] | None = None

    def __repr__(self) -> str:
        return f"PlanFolder({str(self.path)!r})"

    # ------------------------------------------------------------ where things are

    def file(self, name: str) -> Path:
        """The path of `name` in the folder (for messages and for the writers' batches)."""
        return self.path / name

    def has(self, name: str) -> bool:
        """Whether `name` is a file here (a regular file, or a link to one)."""
        return (self.path / name).is_file()

    def present(self, name: str) -> bool:
        """Whether anything is at `name` (a broken link or a FIFO too: the reader then says what it is)."""
        p = self.path / name
        return p.exists() or p.is_symlink()

    def names(self, keep: Callable[[str], bool] = lambda name: True) -> list[str]:
        """The names of the regular files here that `keep` accepts, sorted."""
        if not self.path.is_dir():
            return []
        return sorted(p.name for p in self.path.iterdir() if p.is_file() and keep(p.name))

    def mission_name(self, uav: str) -> str | None:
        """`<uav>.waypoints`, else `<uav>.plan`, whichever is here first; None if neither."""
        return next((f"{uav}{ext}" for ext in MISSION_SUFFIXES if self.has(f"{uav}{ext}")), None)

    # ------------------------------------------------------------ reading

    def read(self, name: str, what: str, kind: str | None = None, error: type[Exception] | None = None) -> bytes:
        """The bytes of `name` (read once, then kept); `error` naming the file if it is missing, not a
        regular file or too large for its kind (planner/files/safe_read.py)."""
        data = self._bytes.get(name)
        if data is None:
            data = read_regular_bytes(self.path / name, what, kind or kind_of(name), error or self.error)
            self._bytes[name] = data
        return data

    def text(self, name: str, what: str, kind: str | None = None, error: type[Exception] | None = None) -> str:
        err = error or self.error
        return decode_utf8(self.read(name, what, kind, err), self.path / name, err)

    def json(self, name: str, what: str = "JSON", error: type[Exception] | None = None) -> Any:
        """`name` parsed under safe_read's JSON rules (no NaN, no huge numbers, bounded nesting)."""
        err = error or self.error
        return loads_json(self.text(name, what, "json", err), self.path / name, err)

    def sha256(self, name: str, what: str, error: type[Exception] | None = None) -> str:
        """SHA-256 (hex) of `name`'s bytes, as read."""
        return hashlib.sha256(self.read(name, what, error=error)).hexdigest()

    def plan(self, error: type[Exception] | None = None) -> dict[str, Any]:
        """plan.json, checked (planner/files/plan_file.py): the same one-line answer for every command. A copy:
        the caller may change it."""
        err = error or self.error
        if self._plan is None:
            path = self.path / PLAN
            if not self.present(PLAN):
                raise err(f"{path}: no such file; run `cmpio plan` first to write it")
            try:
                data = self.read(PLAN, "plan", "json", PlanFileError)
                plan = check_plan(loads_json(decode_utf8(data, path, PlanFileError), path, PlanFileError), path)
                beside = (self.path / SCENARIO).exists()
                scenario = self.read(SCENARIO, "scenario", "scenario", PlanFileError) if beside else None
                check_scenario_beside(plan, path, scenario)
            except PlanFileError as e:
                raise err(str(e)) from None
            self._plan = plan
        return copy.deepcopy(self._plan)

    def plan_sha256(self, error: type[Exception] | None = None) -> str:
        """SHA-256 (hex) of plan.json's bytes: what a schedule and a flight record as the plan they come from."""
        return self.sha256(PLAN, "plan", error)

    def plan_sha256_or_none(self) -> str | None:
        """`plan_sha256`, or None where there is no readable plan.json (missions flown on their own)."""
        try:
            return self.plan_sha256(PlanFolderError)
        except PlanFolderError:
            return None

    def scenario(self, error: type[Exception] | None = None) -> Any:
        """The folder's scenario.toml, loaded (planner/world/scenario.py); kept for the object's life."""
        from planner.world.scenario import ScenarioError, load_scenario

        if self._scenario is None:
            try:
                self._scenario = load_scenario(self.path / SCENARIO)
            except ScenarioError as e:
                if error is None or error is ScenarioError:
                    raise
                raise error(str(e)) from None
        return self._scenario

    # ------------------------------------------------------------ the manifest

    def manifest(self) -> dict[str, dict[str, dict[str, str]]]:
        """The step records of manifest.json ({} without one); ManifestError if it is not one cmpio wrote."""
        return read_manifest(self.path)

    def step_outputs(self, step: str) -> list[str]:
        """The names `step` last recorded as its outputs ([] without a record or a readable manifest)."""
        return step_outputs(self.path, step)

    def record(
        self,
        step: str,
        outputs: Iterable[str | Path],
        inputs: Iterable[str | Path] = (),
        warn: Callable[[str], None] | None = None,
    ) -> list[str]:
        """Record `step` in manifest.json and remove the outputs of older runs that no longer belong
        (planner/files/run_manifest.py); the names removed."""
        removed = record_step(self.path, step, outputs, inputs, warn)
        for name in removed:
            self._bytes.pop(name, None)
        return removed

    # ------------------------------------------------------------ writing

    def _forget(self, paths: Iterable[Path]) -> None:
        for p in paths:
            if p.parent == self.path:
                self._bytes.pop(p.name, None)
                if p.name == PLAN:
                    self._plan = None
                if p.name == SCENARIO:
                    self._scenario = None

    def write(self, files: Iterable[tuple[str | Path, bytes]]) -> list[Path]:
        """Write the batch atomically (planner/files/atomic.py: all complete before any is renamed into place);
        a bare name is a file of this folder. The paths written, in order."""
        batch = [(p if isinstance(p, Path) else self.path / p, data) for p, data in files]
        written = write_many_atomic(batch)
        self._forget(written)
        return written

    def write_one(self, name: str | Path, data: bytes) -> Path:
        """One file, atomically (temporary sibling, then rename)."""
        path = name if isinstance(name, Path) else self.path / name
        write_bytes_atomic(path, data)
        self._forget([path])
        return path

    def append(self, name: str, data: bytes) -> None:
        """`data` appended to `name` with one write (a journal's line: a kill leaves at most that line cut
        short); never through a link."""
        fd = os.open(self.path / name, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
        try:
            os.write(fd, data)
        finally:
            os.close(fd)
        self._bytes.pop(name, None)

    def stage_folder(self, name: str) -> Path:
        """A new, empty, private folder `.NAME-new-PID-*` in this one, to be filled and then put in place
        as NAME by `replace_folder` (a kill before that leaves it for the next locked command to remove)."""
        return Path(tempfile.mkdtemp(prefix=f".{name}-new-{os.getpid()}-", dir=self.path))

    def replace_folder(self, name: str, staged: Path) -> Path:
        """The sub-folder `name` becomes `staged` (a complete folder made inside this one, so on the same
        file system, by `stage_folder`) in one rename: the old one is moved aside first (`.NAME-old-PID`)
        and removed after, never before, so a failure before the rename leaves it as it was. Once the new
        one is in place the old one is renamed `.NAME-del-PID` before it is removed: an `-old-` folder is
        always whole, the one `clean_staging` puts back if a kill came between the two renames. The path
        of the folder now in place."""
        final = self.path / name
        old = None
        if final.exists():
            old = final.with_name(f".{final.name}-old-{os.getpid()}")
            final.rename(old)
        try:
            staged.rename(final)
        except OSError:
            if old is not None:
                old.rename(final)  # the rename failed: the last one back in place
            raise
        if old is not None:
            gone = final.with_name(f".{final.name}-del-{os.getpid()}")
            old.rename(gone)
            shutil.rmtree(gone, ignore_errors=True)
        for key in [k for k in self._bytes if k.startswith(f"{name}/")]:
            self._bytes.pop(key, None)
        return final

    def clean_staging(self) -> list[str]:
        """What killed commands left here, cleared; call it holding the folder's lock (`lock` does), so
        that no other cmpio command is using the folder. The names removed or put back, sorted.

        - `.NAME.*.tmp` here, in ardupilot/ and executions/<time>/ and in their figures/ (`_written_dirs`),
          and `.cmpio-write-test.*`: a file staged by the atomic writer (or the write probe) and never
          renamed; the file it was to replace is still whole. Removed.
        - `.NAME-new-PID-*`: a new sub-folder never put in place. Removed; DIR/NAME/, if any, is the last
          complete one.
        - `.NAME-old-PID` while DIR/NAME/ is missing: killed between moving the last folder aside and
          putting the new one in place. The last folder is put back as DIR/NAME/ (the new one was not
          recorded). With DIR/NAME/ present (killed after the new one was put in place), removed.
        - `.NAME-del-PID`: the last folder being removed after the new one was in place. Removed.

        A staging name of this process's own pid is left alone (a swap of ours under way), as is anything
        that is a link or not of the kind its name says."""
        done: list[str] = []
        stales = [p for d in self._written_dirs() for p in d.glob(".*.tmp")]
        for stale in [*stales, *self.path.glob(".cmpio-write-test.*")]:
            if stale.is_file() and not stale.is_symlink():
                stale.unlink(missing_ok=True)
                done.append(str(stale.relative_to(self.path)))
        staging = []
        for p in self.path.iterdir() if self.path.is_dir() else ():
            m = _STAGING.fullmatch(p.name)
            if m is None or not p.is_dir() or p.is_symlink():
                continue
            if m["pid"] is None and m["stage"] != "new":  # only a new folder was ever made without a pid
                continue
            if m["pid"] is not None and int(m["pid"]) == os.getpid():
                continue
            staging.append((m["stage"], m["name"], p))
        # the last folders first: a missing DIR/NAME/ gets the one moved aside last back
        olds = sorted(((n, p) for st, n, p in staging if st == "old"), key=lambda np: np[1].stat().st_ctime)
        for name, p in reversed(olds):
            final = self.path / name
            if not final.exists() and not final.is_symlink():
                try:
                    p.rename(final)
                except OSError:
                    continue  # left whole where it is, for the next command to try again
                done.append(f"{p.name} -> {name}")
            else:
                shutil.rmtree(p, ignore_errors=True)
                done.append(p.name)
        for stage, _, p in staging:
            if stage != "old":
                shutil.rmtree(p, ignore_errors=True)
                done.append(p.name)
        return sorted(done)

    def _written_dirs(self) -> list[Path]:
        """This folder and the sub-folders cmpio writes files into under its lock: figures/, a SITL
        flight's ardupilot/ and each execution's executions/<time>/ (a replay with --flight writes there),
        and their figures/. A link among them is left out (never followed out of the folder)."""

        def real(p: Path) -> bool:
            return p.is_dir() and not p.is_symlink()

        flights = [self.path / "ardupilot"]
        executions = self.path / "executions"
        if real(executions):
            flights += sorted(executions.iterdir())
        dirs = [self.path, *(f for f in flights if real(f))]
        return [*dirs, *(d / "figures" for d in dirs if real(d / "figures"))]

    def remove(self, *names: str) -> None:
        """Remove the files `names` that are here (a missing one is no error)."""
        for name in names:
            (self.path / name).unlink(missing_ok=True)
            self._forget([self.path / name])

    # ------------------------------------------------------------ the lock

    def lock(self, error: type[Exception] | None = None) -> None:
        """One cmpio command per folder at a time: an exclusive lock on `.cmpio.lock`, held until the
        process ends (the kernel drops it when the process dies, kill -9 included). A second command
        fails at once and names the holder. Holding it, the temporary files of a killed command are
        removed and a sub-folder it had moved aside is put back (`clean_staging`). A folder this process
        holds already is not locked again."""
        err = error or self.error
        if self.path.resolve() in LOCKED:
            return
        lock = self.path / LOCK_NAME
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as e:
            raise err(f"{lock}: cannot open the folder's lock ({e.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 300, 0).decode("utf-8", "replace").strip() or "another cmpio command"
            os.close(fd)
            raise err(f"{self.path}: in use by {holder}; wait for it to finish or choose another folder") from None
        # Holding the lock, no other cmpio writes here: what a killed command (kill -9 between staging and
        # renaming) left is removed, a sub-folder it had moved aside put back.
        folder = self.path
        self.clean_staging()
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} (cmpio {' '.join(sys.argv[1:])[:200]})\n".encode(), 0)
        LOCKED[folder.resolve()] = fd


def as_folder(folder: str | Path | PlanFolder, error: type[Exception] = PlanFolderError) -> PlanFolder:
    """`folder` itself if it is a PlanFolder (its reads kept), else a new one for that path."""
    return folder if isinstance(folder, PlanFolder) else PlanFolder(folder, error)
