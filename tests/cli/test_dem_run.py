"""The real-terrain scenario end to end from the command line: `cmpio run scenarios/jacksboro_dem.toml`
plans, writes the missions, flies them and replays them over the raster; the folder stands alone (its
own copy of the raster, pinned); the planned legs clear the raster when checked every 10 m by code that
shares nothing with the planner's terrain (rasterio's own reading, scipy's bilinear interpolation)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rasterio
from scipy.interpolate import RegularGridInterpolator

from planner.world.geodesy import local_to_geodetic
from planner.world.scenario import load_scenario
from tests.planner.world.test_dem import every_10_m

ROOT = Path(__file__).resolve().parents[2]
DEM_SCENARIO = ROOT / "scenarios" / "jacksboro_dem.toml"


def cmpio(*args):
    return subprocess.run([sys.executable, "-m", "cmpio.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=900)  # fmt: skip


def _raster_amsl_m(raster: Path, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Heights of a north-up EPSG:4326 raster at (lat, lon), bilinear between pixel centres (scipy)."""
    with rasterio.open(raster) as src:
        assert src.crs.to_epsg() == 4326 and src.transform.b == 0 and src.transform.d == 0
        z = src.read(1).astype(float)
        t = src.transform
    lons = t.c + (np.arange(z.shape[1]) + 0.5) * t.a
    lats = t.f + (np.arange(z.shape[0]) + 0.5) * t.e  # descending
    f = RegularGridInterpolator((lats[::-1], lons), z[::-1], method="linear", bounds_error=True)
    return f(np.column_stack([lat, lon]))


@pytest.mark.slow
def test_cmpio_run_over_the_bundled_dem(tmp_path):
    out = tmp_path / "runs" / "dem"
    res = cmpio("run", DEM_SCENARIO, "--out", out)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "flight checks PASSED" in res.stdout
    for name in ("plan.json", "jacksboro_fault_dem.tif", "replay.rrd", "map.geojson", "map.kml", "UAV1.plan"):
        assert (out / name).is_file(), name
    # the folder stands alone: its scenario names its own copy of the raster, which is pinned
    moved = shutil.copytree(out, tmp_path / "moved")
    shutil.rmtree(tmp_path / "runs")
    scenario = load_scenario(moved / "scenario.toml")
    assert scenario.terrain.dem.sha256 in (moved / "scenario.toml").read_text()
    res = cmpio("replay", moved)
    assert res.returncode == 0, res.stderr
    # every 10 m along every planned leg, against the raster read independently
    plan = json.loads((moved / "plan.json").read_text())
    assert plan["feasible"]
    for u, uav in zip(plan["uavs"], scenario.uavs, strict=True):
        pts = every_10_m(np.asarray(u["waypoints_m"]))
        lla = local_to_geodetic(scenario.origin, pts)
        ground = _raster_amsl_m(moved / "jacksboro_fault_dem.tif", lla[:, 0], lla[:, 1])
        clearance = lla[:, 2] - ground
        assert clearance.min() >= uav.profile.min_clearance_m - 0.01, (u["name"], clearance.min())
    # a replaced raster is refused in one line
    (moved / "jacksboro_fault_dem.tif").write_bytes(DEM_SCENARIO.read_bytes())
    res = cmpio("replay", moved)
    assert res.returncode == 2 and "terrain.dem_sha256" in res.stderr and res.stderr.count("\n") == 1
