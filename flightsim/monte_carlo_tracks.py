"""Every Monte Carlo run's flown tracks, coarse: `monte_carlo_tracks.parquet`, for the replay.

A run's UAV track is its local position (east, north, up in metres, the scenario's frame) every
`TRACK_STEP_S` seconds of the route clock (t = 0 at the route start; the hold before it is negative),
interpolated from the flight's samples and rounded to the decimetre: at 2 s and cruise speeds of
50-60 m/s a line through the points is within a few metres of the flown path in turns (a chord of a
500 m turn circle 110 m long sags 3 m), plenty for drawing hundreds of runs faintly over a 40 km map.

The file is long format, one row per sample, sorted by run, then UAV in scenario order, then time:
`run` (int32), `uav` (string), `t_s` (float32), `east_m`, `north_m`, `up_m` (float32). Run 0 is the
nominal flight. Any Parquet reader opens it (pandas, polars, DuckDB, pyarrow). The journal keeps the
same numbers as integers (decimetres, `to_json`) while the runs fly.

`read_tracks` is the one reader: a regular file of at most MAX_TRACK_BYTES with these columns and
finite values inside `limit_m` of the origin, else FlightError naming the file.
"""

from __future__ import annotations

import io
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flightsim.errors import FlightError

TRACKS_NAME = "monte_carlo_tracks.parquet"
TRACK_STEP_S = 2.0
MAX_TRACK_BYTES = 512 << 20
MAX_TRACK_SAMPLES = 86400  # a day of flight at 1 sample per second: beyond anything cmpio flies
COLUMNS = ("run", "uav", "t_s", "east_m", "north_m", "up_m")
PLAN_KEY = "cmpio_plan_sha256"


@dataclass(frozen=True)
class UavTrack:
    t0_s: float  # time of the first sample (a whole multiple of TRACK_STEP_S)
    xyz_dm: np.ndarray  # (k, 3) int64: east, north, up in decimetres

    @property
    def t_s(self) -> np.ndarray:
        return self.t0_s + TRACK_STEP_S * np.arange(len(self.xyz_dm))

    @property
    def xyz_m(self) -> np.ndarray:
        return self.xyz_dm / 10.0

    @classmethod
    def of(cls, t_s: np.ndarray, xyz_m: np.ndarray) -> UavTrack:
        """Sampled every TRACK_STEP_S from the first whole step at or after the flight's start."""
        t_s = np.asarray(t_s, dtype=float)
        if len(t_s) == 0:
            return cls(0.0, np.zeros((0, 3), dtype=np.int64))
        k0 = math.ceil(t_s[0] / TRACK_STEP_S)
        k1 = math.floor(t_s[-1] / TRACK_STEP_S)
        grid = TRACK_STEP_S * np.arange(k0, k1 + 1)
        xyz = np.column_stack([np.interp(grid, t_s, xyz_m[:, j]) for j in range(3)])
        return cls(float(TRACK_STEP_S * k0), np.rint(xyz * 10.0).astype(np.int64))

    def to_json(self) -> list:
        return [self.t0_s, self.xyz_dm.reshape(-1).tolist()]

    @classmethod
    def from_json(cls, obj: object) -> UavTrack:
        """Inverse of `to_json`; ValueError for anything it did not write."""
        if not isinstance(obj, list) or len(obj) != 2:
            raise ValueError("a track is [t0_s, [decimetres...]]")
        t0, flat = obj
        if isinstance(t0, bool) or not isinstance(t0, int | float) or not math.isfinite(t0) or abs(t0) > 86400:
            raise ValueError(f"track t0_s: {t0!r}")
        if (
            not isinstance(flat, list)
            or len(flat) % 3
            or len(flat) > 3 * MAX_TRACK_SAMPLES
            or not all(type(v) is int and abs(v) < 10**8 for v in flat)
        ):
            raise ValueError("track samples must be 3 integers (decimetres, < 10000 km) per sample")
        return cls(float(t0), np.array(flat, dtype=np.int64).reshape(-1, 3))


RunTracks = dict[str, UavTrack]  # UAV name -> track, in scenario order


def tracks_json(tracks: RunTracks) -> dict:
    return {name: tr.to_json() for name, tr in tracks.items()}


def tracks_from_json(obj: object) -> RunTracks:
    if not isinstance(obj, dict) or not all(isinstance(k, str) for k in obj):
        raise ValueError("tracks must be an object of UAV name -> track")
    return {name: UavTrack.from_json(v) for name, v in obj.items()}


def tracks_parquet_bytes(runs: dict[int, RunTracks], plan_sha256: str | None) -> bytes:
    """The Parquet file of the runs' tracks (same numbers, same bytes: no timestamps in it). Its schema
    metadata `cmpio_plan_sha256` names the plan.json flown, as flight.json's `plan_sha256` does."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    run_col, uav_col, t_col, xyz = [], [], [], []
    for run in sorted(runs):
        for name, tr in runs[run].items():
            n = len(tr.xyz_dm)
            run_col.append(np.full(n, run, dtype=np.int32))
            uav_col.extend([name] * n)
            t_col.append(tr.t_s.astype(np.float32))
            xyz.append((tr.xyz_dm / 10.0).astype(np.float32))

    def cat(parts: list, dt: type, shape: tuple) -> np.ndarray:
        return np.concatenate(parts) if parts else np.zeros(shape, dtype=dt)

    pos = cat(xyz, np.float32, (0, 3))
    table = pa.table(
        {
            "run": pa.array(cat(run_col, np.int32, (0,)), type=pa.int32()),
            "uav": pa.array(uav_col, type=pa.string()).dictionary_encode(),
            "t_s": pa.array(cat(t_col, np.float32, (0,)), type=pa.float32()),
            "east_m": pa.array(pos[:, 0], type=pa.float32()),
            "north_m": pa.array(pos[:, 1], type=pa.float32()),
            "up_m": pa.array(pos[:, 2], type=pa.float32()),
        }
    ).replace_schema_metadata({PLAN_KEY: plan_sha256 or ""})
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


@dataclass(frozen=True)
class FlownTrack:
    t_s: np.ndarray
    xyz_m: np.ndarray  # (k, 3)


@dataclass(frozen=True)
class MonteCarloTracks:
    plan_sha256: str  # of the plan.json flown ("" if unknown)
    runs: dict[int, dict[str, FlownTrack]]  # run -> UAV -> track


def read_tracks(path: Path, limit_m: float) -> MonteCarloTracks:
    """The tracks of a `monte_carlo_tracks.parquet`; FlightError (one line) if it is not one cmpio
    wrote or a position lies farther than `limit_m` from the origin."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        st = os.stat(path)
    except OSError as err:
        raise FlightError(f"{path}: cannot read ({err.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise FlightError(f"{path}: not a regular file")
    if st.st_size > MAX_TRACK_BYTES:
        raise FlightError(f"{path}: {st.st_size} bytes; allowed at most {MAX_TRACK_BYTES}")
    try:
        table = pq.read_table(path)
        digest = (table.schema.metadata or {}).get(PLAN_KEY.encode(), b"").decode("ascii")
        if tuple(table.column_names) != COLUMNS:
            raise ValueError(f"columns {table.column_names}; expected {list(COLUMNS)}")
        run = table["run"].to_numpy().astype(np.int64)
        uav = np.array(table["uav"].cast(pa.string()).to_pylist(), dtype=object)
        t = table["t_s"].to_numpy().astype(float)
        xyz = np.column_stack([table[c].to_numpy().astype(float) for c in ("east_m", "north_m", "up_m")])
    except (OSError, ValueError, TypeError, KeyError, UnicodeDecodeError, pa.ArrowException) as err:
        raise FlightError(f"{path}: not a Monte Carlo tracks file cmpio wrote ({err})") from None
    if len(run) and (
        not np.isfinite(t).all()
        or not np.isfinite(xyz).all()
        or (run < 0).any()
        or any(not isinstance(u, str) for u in uav)
    ):
        raise FlightError(f"{path}: a track holds a missing, negative or non-finite value")
    if len(run) and (np.abs(xyz).max() > limit_m or np.abs(t).max() > 86400.0):
        raise FlightError(
            f"{path}: a track lies more than {limit_m:g} m from the origin or beyond a day; "
            "allowed: inside the scenario's flight space"
        )
    out: dict[int, dict[str, FlownTrack]] = {}
    if not len(run):
        return MonteCarloTracks(digest, out)
    keys = np.column_stack([run, np.unique(uav, return_inverse=True)[1]])
    starts = np.flatnonzero(np.r_[True, (np.diff(keys, axis=0) != 0).any(axis=1)])
    for a, b in zip(starts, [*starts[1:], len(run)], strict=True):
        out.setdefault(int(run[a]), {})[str(uav[a])] = FlownTrack(t[a:b], xyz[a:b])
    return MonteCarloTracks(digest, out)
