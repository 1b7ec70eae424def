"""The geoid undulation N (ellipsoidal height - AMSL height) at a point, from a geoid grid file, so that a
scenario's `origin.geoid_undulation_m` can be filled in from a real model: `cmpio geoid LAT LON`.

No package on PyPI ships a geoid grid (see docs/model.md, *Frames*), so the grid is a file: NGA's EGM96 15'
grid as PROJ distributes it (`egm96_15.gtx` in Debian's and Ubuntu's `proj-data`, `us_nga_egm96_15.tif`
from PROJ-data / cdn.proj.org), or EGM2008 (`egm08_25.gtx`), or any global grid GDAL reads in degrees
with N in metres. Looked for, in order: the `--grid` file, `$CMPIO_GEOID_GRID`, then PROJ's data folders
(pyproj's, `$PROJ_DATA`, /usr/share/proj, /usr/local/share/proj).

Interpolation: bilinear between the grid's pixel centres, longitudes wrapped (the grid's first column
repeats past 360 degrees). On EGM96's 15' grid this reproduces NGA's own check points within 0.06 m
(tests/planner/world/test_geoid.py, when a grid is there).
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np

GRID_NAMES = ("egm96_15.gtx", "us_nga_egm96_15.tif", "egm08_25.gtx", "us_nga_egm08_25.tif")


class GeoidError(ValueError):
    """No usable geoid grid (one line, says what to give)."""


def _proj_dirs() -> list[Path]:
    dirs = []
    try:
        from pyproj import datadir

        dirs.append(Path(datadir.get_data_dir()))
    except Exception:  # pyproj missing or without data: the system folders still count
        pass
    for var in ("PROJ_DATA", "PROJ_LIB"):
        if os.environ.get(var):
            dirs.extend(Path(p) for p in os.environ[var].split(os.pathsep) if p)
    return [*dirs, Path("/usr/share/proj"), Path("/usr/local/share/proj")]


def find_grid(explicit: Path | None = None) -> Path:
    """The grid file to use (see the module's text); GeoidError if there is none."""
    if explicit is not None:
        if not explicit.is_file():
            raise GeoidError(f"{explicit}: no such geoid grid file")
        return explicit
    env = os.environ.get("CMPIO_GEOID_GRID")
    if env:
        if not Path(env).is_file():
            raise GeoidError(f"CMPIO_GEOID_GRID={env}: no such geoid grid file")
        return Path(env)
    for d in _proj_dirs():
        for name in GRID_NAMES:
            if (d / name).is_file():
                return d / name
    raise GeoidError(
        "no geoid grid found (looked for " + ", ".join(GRID_NAMES) + " in PROJ's data folders); give --grid FILE: "
        "egm96_15.gtx comes with Debian's and Ubuntu's proj-data package, us_nga_egm96_15.tif from cdn.proj.org"
    )


@functools.lru_cache(maxsize=2)
def _grid(path: str) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    import rasterio
    from rasterio.errors import RasterioError

    try:
        with rasterio.open(path) as src:
            t = src.transform
            if t.b != 0 or t.d != 0 or not (src.crs is None or src.crs.is_geographic):
                raise GeoidError(f"{path}: not a north-up grid in degrees (latitude, longitude)")
            values = src.read(1, masked=True).astype(float).filled(np.nan)
            return values, (t.c, t.a, t.f, t.e)
    except RasterioError as err:
        raise GeoidError(f"{path}: not a grid GDAL can read ({str(err).splitlines()[0][:120]})") from None


def undulation_m(lat_deg: float, lon_deg: float, grid: Path) -> float:
    """N at (lat, lon) from `grid`, bilinear between pixel centres."""
    values, (west, dlon, north, dlat) = _grid(str(grid))
    rows, cols = values.shape
    col = ((lon_deg - west) % 360.0) / dlon - 0.5
    row = (lat_deg - north) / dlat - 0.5
    if not -0.5 <= row <= rows - 0.5:
        raise GeoidError(f"{grid}: latitude {lat_deg:g} lies outside the grid")
    j0 = int(np.clip(np.floor(row), 0, rows - 2))
    fv = float(np.clip(row - j0, 0.0, 1.0))
    i0 = int(np.floor(col))
    fu = col - i0
    i0, i1 = i0 % cols, (i0 + 1) % cols  # longitudes wrap
    top = values[j0, i0] * (1 - fu) + values[j0, i1] * fu
    bottom = values[j0 + 1, i0] * (1 - fu) + values[j0 + 1, i1] * fu
    n = float(top * (1 - fv) + bottom * fv)
    if not np.isfinite(n) or abs(n) > 200.0:
        raise GeoidError(f"{grid}: no undulation at ({lat_deg:g}, {lon_deg:g}) (nodata or not metres)")
    return n
