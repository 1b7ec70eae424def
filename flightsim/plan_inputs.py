"""The bytes a flight of a plan folder reads, as one value that can be hashed and sent to a worker.

A Monte Carlo run flies on whatever machine its executor picks (executors/): a local process or a Dask
worker that does not share this file system. So the runs do not read the folder: the parent reads the
files once (`PlanInputs.read`), their SHA-256 keys the Monte Carlo journal, and a worker writes them
into a private temporary folder (`unpacked`) to load the plan, then removes it. Every run thus flies
exactly the bytes the digest names, even if the folder changes while the runs fly.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from flightsim.errors import FlightError
from planner.dem import dem_key
from planner.safe_read import read_regular_bytes

# The files a flight reads (flightsim/jsbsim_engine.py `_load_plan`): their bytes are the plan being flown;
# and a raster scenario's DEM (the name its scenario.toml gives).
INPUT_SUFFIXES = (".waypoints", ".plan", ".schedule.json", ".parm")
INPUT_NAMES = ("plan.json", "scenario.toml", "timing.json")


def _kind(name: str) -> str:
    return {".waypoints": "mission", ".parm": "parameters", ".toml": "scenario"}.get(Path(name).suffix, "json")


def _raster_name(plan_dir: Path) -> str | None:
    """The raster a raster scenario's folder copy names (`terrain.dem`, a plain name beside it as `cmpio
    plan` writes it), so that it travels with the other inputs; None for eq 6-8's terrain."""
    path = plan_dir / "scenario.toml"
    if not path.is_file():
        return None
    try:
        dem = dem_key(read_regular_bytes(path, "scenario", "scenario", FlightError))
    except FlightError:
        return None  # the flight's own loading says what is wrong with it
    return dem if dem is not None and Path(dem).name == dem else None


@dataclass(frozen=True)
class PlanInputs:
    files: tuple[tuple[str, bytes], ...]  # (file name, bytes), sorted by name

    @classmethod
    def read(cls, plan_dir: Path) -> PlanInputs:
        raster = _raster_name(plan_dir)
        names = sorted(
            p.name
            for p in plan_dir.iterdir()
            if p.is_file() and (p.name in INPUT_NAMES or p.name.endswith(INPUT_SUFFIXES) or p.name == raster)
        )
        kinds = {raster: "raster"}
        return cls(
            tuple(
                (n, read_regular_bytes(plan_dir / n, "flight input", kinds.get(n) or _kind(n), FlightError))
                for n in names
            )
        )

    @cached_property  # once per value: a worker's plan cache asks for it at every run
    def digest(self) -> str:
        """SHA-256 over the names and bytes (length-prefixed: no two file sets hash alike by shifting)."""
        h = hashlib.sha256()
        for name, data in self.files:
            h.update(name.encode("utf-8") + b"\0" + len(data).to_bytes(8, "big") + data)
        return h.hexdigest()

    @contextmanager
    def unpacked(self) -> Iterator[Path]:
        """A private temporary folder holding the files, removed on exit."""
        d = Path(tempfile.mkdtemp(prefix="cmpio-flight-"))
        try:
            for name, data in self.files:
                if Path(name).name != name:  # read() gives bare names; refuse anything else
                    raise FlightError(f"flight input name {name!r} is not a plain file name")
                (d / name).write_bytes(data)
            yield d
        finally:
            shutil.rmtree(d, ignore_errors=True)
