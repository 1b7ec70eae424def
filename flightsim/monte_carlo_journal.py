"""The Monte Carlo journal: every finished run kept on disk, so an interrupted `cmpio fly --runs N` resumes.

`DIR/monte_carlo.partial.jsonl` is written while the runs fly: a first line with what the runs depend on
(`JournalKey`: the digest of the files the flight reads, the seed, the wind scale, the loiter period,
the aircraft override, schedule keeping), then one line per finished run (`RunSummary.to_json`),
appended with one `write` each as the run finishes. A run's draws and flight depend only on its index
and the seed (flightsim/monte_carlo.py), not on N or on the order runs finish, so a journal with the
same key serves any N: the same command after Ctrl-C, a kill or a lost machine flies only the runs that
are missing, and the final `monte_carlo.csv` is byte-identical to an uninterrupted one. A journal of
another key (a re-plan, another seed) is replaced. When the outputs are written the journal is removed.

A last line cut short by a kill is dropped on reading (the journal is rewritten without it before
anything is appended). What the journal does not cover: a change of cmpio itself between the two
commands (the code is not part of the key).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from flightsim.errors import FlightError
from flightsim.monte_carlo import RunSummary
from planner.atomic import write_bytes_atomic
from planner.safe_read import loads_json, read_regular_bytes

JOURNAL_NAME = "monte_carlo.partial.jsonl"
FORMAT = "cmpio-monte-carlo-journal"
VERSION = 1
# The files a flight reads (flightsim/validate.py `_load_plan`): their bytes are the plan being flown.
_INPUT_SUFFIXES = (".waypoints", ".plan", ".schedule.json", ".parm")
_INPUT_NAMES = ("plan.json", "scenario.toml", "timing.json")


def inputs_digest(plan_dir: Path) -> str:
    """SHA-256 over the names and bytes of every file a flight of `plan_dir` reads."""
    h = hashlib.sha256()
    names = sorted(p.name for p in plan_dir.iterdir()
                   if p.is_file() and (p.name in _INPUT_NAMES or p.name.endswith(_INPUT_SUFFIXES)))
    for name in names:
        kind = {".waypoints": "mission", ".parm": "parameters", ".toml": "scenario"}.get(Path(name).suffix, "json")
        data = read_regular_bytes(plan_dir / name, "flight input", kind, FlightError)
        h.update(name.encode("utf-8") + b"\0" + len(data).to_bytes(8, "big") + data)
    return h.hexdigest()


@dataclass(frozen=True)
class JournalKey:
    inputs_sha256: str
    seed: int
    wind_scale: float
    loiter_check_s: float
    aircraft: str | None
    keep_schedule: bool


class Journal:
    """The finished runs of one Monte Carlo (`done`), and the append of new ones."""

    def __init__(self, path: Path, key: JournalKey, done: dict[int, RunSummary], dropped: int) -> None:
        self.path, self.key, self.done, self.dropped = path, key, done, dropped

    @classmethod
    def open(cls, plan_dir: Path, key: JournalKey) -> Journal:
        """Read the folder's journal if it has this key (else start a new one) and leave it holding exactly
        the runs it has (its header first), ready for `add`."""
        path = plan_dir / JOURNAL_NAME
        done, dropped = _read(path, key)
        lines = [_header(key)] + [json.dumps(done[k].to_json(), allow_nan=False) for k in sorted(done)]
        write_bytes_atomic(path, ("\n".join(lines) + "\n").encode("utf-8"))
        return cls(path, key, done, dropped)

    def add(self, summary: RunSummary) -> None:
        line = (json.dumps(summary.to_json(), allow_nan=False) + "\n").encode("utf-8")
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW)
        try:
            os.write(fd, line)  # one write per run: a kill leaves at most one line cut short
        finally:
            os.close(fd)
        self.done[summary.run] = summary

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


def _header(key: JournalKey) -> str:
    return json.dumps({"format": FORMAT, "version": VERSION, "key": asdict(key)}, sort_keys=True)


class _Unusable(Exception):
    """A journal that is not one cmpio wrote (or cut short inside a line)."""


def _read(path: Path, key: JournalKey) -> tuple[dict[int, RunSummary], int]:
    """(runs of a journal with `key`, lines dropped); nothing for a missing journal or another key."""
    if not path.exists() and not path.is_symlink():
        return {}, 0
    try:
        raw = read_regular_bytes(path, "Monte Carlo journal", "json", _Unusable)
    except _Unusable:  # not a regular file, too big: replaced by a new journal
        return {}, 0
    lines = raw.split(b"\n")
    if not lines or lines[0].decode("utf-8", "replace") != _header(key):
        return {}, 0
    done: dict[int, RunSummary] = {}
    dropped = 0
    for line in lines[1:]:
        if not line.strip():
            continue
        try:
            s = RunSummary.from_json(loads_json(line.decode("utf-8"), path, _Unusable))
        except (_Unusable, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
            dropped += 1
            continue
        if s.run >= 1:
            done[s.run] = s
    return done, dropped
