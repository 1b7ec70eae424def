"""Geoid undulation from a grid (planner/world/geoid.py, `cmpio geoid`): bilinear between pixel centres with
longitudes wrapped, checked on a synthetic grid; on NGA's EGM96 15' grid (when one is installed, as CI
does from Debian's proj-data) against NGA's published check points."""

from __future__ import annotations

import numpy as np
import pytest
import rasterio
from rasterio.transform import Affine

from planner.world.geoid import GeoidError, find_grid, undulation_m

# NGA's EGM96 interpolation check points (INTPT.DAT / OUTINTPT.DAT of the EGM96 15' grid's software):
# latitude, longitude (0-360), N in metres.
NGA_CHECK_POINTS = [
    (38.6281550, 269.7791550, -31.628),
    (-14.6212170, 305.0211140, -2.969),
    (46.8743190, 102.4487290, -43.575),
    (-23.6174460, 133.8747120, 15.871),
    (38.6254730, 359.9995000, 50.066),
    (-0.4667440, 0.0023000, 17.329),
]


def _synthetic(path, step=1.0):
    """A global grid, pixel centres on whole `step` degrees from -180 (as egm96_15.gtx's are on 0.25),
    N = 0.5 lat + 20 sin(lon): bilinear interpolation of it is exact in latitude."""
    lats = 90.0 - np.arange(int(180 / step) + 1) * step
    lons = -180.0 + np.arange(int(360 / step)) * step
    n = 0.5 * lats[:, None] + 20.0 * np.sin(np.radians(lons))[None, :]
    transform = Affine(step, 0.0, -180.0 - step / 2, 0.0, -step, 90.0 + step / 2)
    with rasterio.open(path, "w", driver="GTiff", width=lons.size, height=lats.size, count=1, dtype="float32",
                       crs="EPSG:4326", transform=transform) as dst:  # fmt: skip
        dst.write(n.astype("float32"), 1)
    return path


def test_bilinear_between_pixel_centres_and_wrapped_longitudes(tmp_path):
    grid = _synthetic(tmp_path / "g.tif")
    assert undulation_m(10.0, 30.0, grid) == pytest.approx(5.0 + 20 * np.sin(np.radians(30.0)), abs=1e-4)
    assert undulation_m(10.25, 30.0, grid) == pytest.approx(5.125 + 10.0, abs=1e-4)  # between two rows
    # between 179 and -180 (wraps): the straight line between the two pixel centres
    want = 0.5 * (20 * np.sin(np.radians(179.0)) + 20 * np.sin(np.radians(-180.0)))
    assert undulation_m(0.0, 179.5, grid) == pytest.approx(want, abs=1e-4)
    assert undulation_m(0.0, -180.5, grid) == pytest.approx(want, abs=1e-4)
    assert undulation_m(-90.0, 0.0, grid) == pytest.approx(-45.0, abs=1e-4)


def test_missing_grid_is_a_one_line_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CMPIO_GEOID_GRID", str(tmp_path / "absent.gtx"))
    with pytest.raises(GeoidError, match=r"CMPIO_GEOID_GRID=.*absent\.gtx: no such geoid grid file"):
        find_grid()
    with pytest.raises(GeoidError, match=r"no\.tif: no such geoid grid file"):
        find_grid(tmp_path / "no.tif")


def _installed_grid():
    try:
        return find_grid()
    except GeoidError:
        return None


@pytest.mark.skipif(_installed_grid() is None, reason="no EGM96 grid installed (CI fetches Debian's proj-data)")
def test_egm96_grid_reproduces_ngas_check_points():
    grid = _installed_grid()
    assert "egm96" in grid.name
    for lat, lon, n in NGA_CHECK_POINTS:
        assert undulation_m(lat, lon, grid) == pytest.approx(n, abs=0.1), (lat, lon)


def test_cli_prints_n_and_refuses_bad_input_in_one_line(tmp_path, monkeypatch, capsys):
    from tests.cli.in_process import run_cmpio

    grid = _synthetic(tmp_path / "g.tif")
    status, err = run_cmpio(["geoid", "10", "-150", "--grid", str(grid)], 30)  # a negative longitude
    assert status == 0 and err == ""
    monkeypatch.setenv("CMPIO_GEOID_GRID", str(tmp_path / "absent.gtx"))
    for argv, message in (
        (["geoid", "10", "20"], "CMPIO_GEOID_GRID="),
        (["geoid", "95", "20", "--grid", str(grid)], "95.0 is not in the range -90.0<=x<=90.0"),
        (["geoid", "10", "20", "--grid", str(tmp_path)], "no such geoid grid file"),
    ):
        status, err = run_cmpio(argv, 30)
        assert status == 2 and message in err and err.count("\n") == 1, (argv, err)
