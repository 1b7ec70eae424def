"""The ground station's terrain server for SITL: heights where AP_Terrain puts each TERRAIN_DATA point,
and the scenario's terrain in the table it serves from."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flightsim.ardupilot.terrain_server import (
    TerrainTable,
    requested_bits,
    sub_grid_heights,
    terrain_table,
)
from planner.world.geodesy import local_to_geodetic
from planner.world.scenario import Origin, load_scenario
from planner.world.terrain import terrain_height_m

ROOT = Path(__file__).resolve().parents[2]
ORIGIN = Origin(lat_deg=34.0, lon_deg=92.0, base_altitude_msl_m=4000.0)


def sloped_table() -> TerrainTable:
    """AMSL = 1000 + 0.1 x (east) + 0.03 y (north) on a 50 m grid, 20 km square: a point one grid step
    off (100 m) in either direction, or east and north swapped, is 3-10 m off."""
    xs = np.arange(0.0, 20_001.0, 50.0)
    gx, gy = np.meshgrid(xs, xs)
    return TerrainTable(0.0, 0.0, 50.0, 1000.0 + 0.1 * gx + 0.03 * gy)


def test_each_point_of_a_sub_grid_is_where_ap_terrain_reads_it():
    """gridbit b covers points 4 (b // 8) .. +3 north and 4 (b % 8) .. +3 east of the block corner;
    data[4 i + j] is i north, j east (AP_Terrain handle_terrain_data)."""
    table = sloped_table()
    corner = local_to_geodetic(ORIGIN, np.array([[2000.0, 3000.0, 0.0]]))[0]
    lat7, lon7 = round(corner[0] * 1e7), round(corner[1] * 1e7)
    spacing = 100
    for bit in (0, 7, 13, 55):
        data = sub_grid_heights(table, ORIGIN, lat7, lon7, spacing, bit)
        assert len(data) == 16
        n0, e0 = 4 * (bit // 8), 4 * (bit % 8)
        for i in range(4):
            for j in range(4):
                east_m, north_m = (e0 + j) * spacing, (n0 + i) * spacing
                want = 1000.0 + 0.1 * (2000.0 + east_m) + 0.03 * (3000.0 + north_m)
                # within a metre: rounding to whole metres, and ArduPilot's spherical offset (0.1 % from
                # the ellipsoid at 34 deg) against our local frame over at most 3.1 km
                assert abs(data[4 * i + j] - want) <= 1.0, (bit, i, j, data[4 * i + j], want)


def test_the_mask_names_the_requested_grids():
    assert requested_bits(0) == []
    assert requested_bits(1 | 1 << 13 | 1 << 55) == [0, 13, 55]
    assert requested_bits((1 << 56) - 1) == list(range(56))


@pytest.mark.parametrize("name", ["crossing_6uav", "jacksboro_dem"])
def test_the_table_is_the_scenarios_terrain(name):
    """Bilinear in a 25 m table of the scenario's own terrain: within a metre of the formula and 3 m of
    the 30 m DEM (its cliffs, between table nodes) everywhere in the flight space. (ArduPlane itself
    interpolates the served heights over its TERRAIN_SPACING, 100 m.)"""
    s = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    table = terrain_table(s)
    rng = np.random.default_rng(3)
    x = rng.uniform(0, s.space.x_max_m, 2000)
    y = rng.uniform(0, s.space.y_max_m, 2000)
    exact = s.origin.base_altitude_msl_m + terrain_height_m(s.terrain, x, y)
    assert np.max(np.abs(table.height_amsl_m(x, y) - exact)) < (3.0 if s.terrain.dem is not None else 1.0)
    # beyond the table: the nearest edge
    far = table.height_amsl_m(np.array([-1e6]), np.array([-1e6]))[0]
    assert far == pytest.approx(table.heights_m[0, 0])
