"""The Monte Carlo journal: every finished run kept on disk, so an interrupted `cmpio fly --runs N` resumes.

`DIR/monte_carlo.partial.jsonl` is written while the runs fly: a first line with what the runs depend on
(`JournalKey`: the digest of the files the flight reads, the seed, the wind scale, the loiter period,
the aircraft override, schedule keeping), then one line per finished run (`RunSummary.to_json` and the run's
tracks, `tracks_json`),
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

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from flightsim.monte_carlo import RunSummary
from flightsim.monte_carlo_tracks import RunTracks, tracks_from_json, tracks_json
from flightsim.plan_inputs import PlanInputs
from planner.files.folder import PlanFolder, as_folder
from planner.files.safe_read import loads_json

JOURNAL_NAME = "monte_carlo.partial.jsonl"
FORMAT = "cmpio-monte-carlo-journal"
VERSION = 2  # 2: each run's line carries its tracks (flightsim/monte_carlo_tracks.py)


def inputs_digest(plan_dir: Path | PlanFolder) -> str:
    """SHA-256 over the names and bytes of every file a flight of `plan_dir` reads."""
    return PlanInputs.read(plan_dir).digest


@dataclass(frozen=True)
class JournalKey:
    inputs_sha256: str
    seed: int
    wind_scale: float
    loiter_check_s: float
    aircraft: str | None
    keep_schedule: bool


class Journal:
    """The finished runs of one Monte Carlo (`done`, their `tracks`), and the append of new ones."""

    def __init__(
        self,
        folder: PlanFolder,
        key: JournalKey,
        done: dict[int, RunSummary],
        tracks: dict[int, RunTracks],
        dropped: int,
    ) -> None:
        self.folder, self.key, self.done, self.tracks, self.dropped = folder, key, done, tracks, dropped
        self.path = folder.file(JOURNAL_NAME)

    @classmethod
    def open(cls, plan_dir: Path | PlanFolder, key: JournalKey) -> Journal:
        """Read the folder's journal if it has this key (else start a new one) and leave it holding exactly
        the runs it has (its header first), ready for `add`."""
        folder = as_folder(plan_dir)
        done, tracks, dropped = _read(folder, key)
        lines = [_header(key)] + [_line(done[k], tracks[k]) for k in sorted(done)]
        folder.write_one(JOURNAL_NAME, ("\n".join(lines) + "\n").encode("utf-8"))
        return cls(folder, key, done, tracks, dropped)

    def add(self, summary: RunSummary, tracks: RunTracks) -> None:
        # one write per run: a kill leaves at most one line cut short
        self.folder.append(JOURNAL_NAME, (_line(summary, tracks) + "\n").encode("utf-8"))
        self.done[summary.run] = summary
        self.tracks[summary.run] = tracks

    def remove(self) -> None:
        self.folder.remove(JOURNAL_NAME)


def _line(summary: RunSummary, tracks: RunTracks) -> str:
    return json.dumps({**summary.to_json(), "tracks": tracks_json(tracks)}, allow_nan=False, separators=(",", ":"))


def _header(key: JournalKey) -> str:
    return json.dumps({"format": FORMAT, "version": VERSION, "key": asdict(key)}, sort_keys=True)


class _Unusable(Exception):
    """A journal that is not one cmpio wrote (or cut short inside a line)."""


def _read(folder: PlanFolder, key: JournalKey) -> tuple[dict[int, RunSummary], dict[int, RunTracks], int]:
    """(runs of a journal with `key`, their tracks, lines dropped); nothing for a missing journal or
    another key."""
    path = folder.file(JOURNAL_NAME)
    if not folder.present(JOURNAL_NAME):
        return {}, {}, 0
    try:
        raw = folder.read(JOURNAL_NAME, "Monte Carlo journal", "journal", _Unusable)
    except _Unusable:  # not a regular file, too big: replaced by a new journal
        return {}, {}, 0
    lines = raw.split(b"\n")
    if not lines or lines[0].decode("utf-8", "replace") != _header(key):
        return {}, {}, 0
    done: dict[int, RunSummary] = {}
    tracks: dict[int, RunTracks] = {}
    dropped = 0
    for line in lines[1:]:
        if not line.strip():
            continue
        try:
            obj = loads_json(line.decode("utf-8"), path, _Unusable)
            s, tr = RunSummary.from_json(obj), tracks_from_json(obj["tracks"])
        except (_Unusable, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
            dropped += 1
            continue
        if s.run >= 1:
            done[s.run], tracks[s.run] = s, tr
    return done, tracks, dropped
