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
from planner.files.folder import PlanFolder, as_folder, kind_of
from planner.world.dem import dem_key

# The files a flight reads (flightsim/jsbsim_engine.py `_load_plan`): their bytes are the plan being flown;
# and a raster scenario's DEM (the name its scenario.toml gives).
INPUT_SUFFIXES = (".waypoints", ".plan", ".schedule.json", ".parm")
INPUT_NAMES = ("plan.json", "scenario.toml", "timing.json")


def _raster_name(folder: PlanFolder) -> str | None:
    """The raster a raster scenario's folder copy names (`terrain.dem`, a plain name beside it as `cmpio
    plan` writes it), so that it travels with the other inputs; None for eq 6-8's terrain."""
    if not folder.has("scenario.toml"):
        return None
    try:
        dem = dem_key(folder.read("scenario.toml", "scenario", "scenario", FlightError))
    except FlightError:
        return None  # the flight's own loading says what is wrong with it
    return dem if dem is not None and Path(dem).name == dem else None


@dataclass(frozen=True)
class PlanInputs:
    files: tuple[tuple[str, bytes], ...]  # (file name, bytes), sorted by name

    @classmethod
    def read(cls, plan_dir: Path | PlanFolder) -> PlanInputs:
        folder = as_folder(plan_dir, FlightError)
        raster = _raster_name(folder)
        names = folder.names(lambda n: n in INPUT_NAMES or n.endswith(INPUT_SUFFIXES) or n == raster)
        kinds = {raster: "raster"}
        return cls(tuple((n, folder.read(n, "flight input", kinds.get(n) or kind_of(n), FlightError)) for n in names))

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
            for name, _ in self.files:
                if Path(name).name != name:  # read() gives bare names; refuse anything else
                    raise FlightError(f"flight input name {name!r} is not a plain file name")
            PlanFolder(d, FlightError).write(self.files)
            yield d
        finally:
            shutil.rmtree(d, ignore_errors=True)
