"""The ground station's terrain server for ArduPlane SITL: the scenario's terrain, sent as MAVLink
TERRAIN_DATA when a vehicle asks with TERRAIN_REQUEST.

Why: SITL's simulated ground is flat at the home altitude unless the vehicle holds terrain data
(SITL's physics takes the ground height from the vehicle's terrain database, AP_Terrain, when
SIM_TERRAIN is on: libraries/SITL/SIM_Aircraft.cpp, ground_height_difference). Over a plateau a
mission may fly below the launch site's altitude, above a valley the plan clears; without terrain
data SITL put that waypoint underground (crossing_6uav, E08, 5.7 m below home: the aircraft touched
down and rolled for 20 s). With the data the simulated ground is the scenario's terrain, so a mission
that would strike the terrain strikes it in SITL too, and frame-10 (terrain-relative) missions fly.

The protocol (MAVLink common messages 133/134, as ArduPilot's AP_Terrain/TerrainGCS.cpp reads it): a
request names a grid block by its south-west corner (lat, lon in 1e-7 degrees), the grid spacing and a
56-bit mask; the block is 7 x 8 sub-grids of 4 x 4 points, 28 points north by 32 east. Sub-grid
`gridbit` starts at point (4 (gridbit // 8), 4 (gridbit % 8)) (north, east), and its 16 heights
(whole metres AMSL, int16) go row by row: data[4 i + j] is the point i north, j east of that start.
Point positions: ArduPilot's flat-Earth offset from the corner (Location::offset: 1e-7 degree =
0.011131884502145034 m of latitude, longitude scaled by the cosine of the mid latitude).

The heights come from a table the engine samples from the scenario's terrain before the flight
(`terrain_table`), so the worker needs neither the scenario nor its DEM; points beyond the table
take the nearest edge's height (SITL asks for blocks up to a few kilometres round the vehicle).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.world.dem import DemCoverageError, bilinear_at
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import Origin, Scenario
from planner.world.terrain import terrain_height_m

GRID_MUL_NORTH, GRID_MUL_EAST, SUB_GRID = 7, 8, 4  # TERRAIN_GRID_BLOCK_MUL_X/Y, TERRAIN_GRID_MAVLINK_SIZE
LOCATION_SCALING_M = 0.011131884502145034  # ArduPilot: metres per 1e-7 degree of latitude
TABLE_CELL_M = 25.0  # the table's spacing (ArduPilot's default TERRAIN_SPACING is 100 m)
TABLE_MARGIN_M = 5000.0  # how far beyond the flight space the table reaches, where the terrain is defined


@dataclass(frozen=True)
class TerrainTable:
    """AMSL terrain heights on a regular local grid: heights_m[j, i] at (x0 + i cell, y0 + j cell)."""

    x0_m: float
    y0_m: float
    cell_m: float
    heights_m: np.ndarray

    def height_amsl_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Bilinear in the table; beyond it, the nearest edge's height."""
        col = (np.asarray(x_m, dtype=float) - self.x0_m) / self.cell_m
        row = (np.asarray(y_m, dtype=float) - self.y0_m) / self.cell_m
        return bilinear_at(self.heights_m, col, row)

    def save(self, path: Path) -> None:
        np.savez(path, origin_m=np.array([self.x0_m, self.y0_m, self.cell_m]), heights_m=self.heights_m)

    @classmethod
    def load(cls, path: Path) -> TerrainTable:
        with np.load(path) as z:
            x0, y0, cell = (float(v) for v in z["origin_m"])
            return cls(x0, y0, cell, z["heights_m"])


def terrain_table(scenario: Scenario, cell_m: float = TABLE_CELL_M, margin_m: float = TABLE_MARGIN_M) -> TerrainTable:
    """The scenario's terrain (AMSL) over its flight space widened by margin_m, or over the space alone
    when the terrain is not defined beyond it (a DEM's coverage)."""
    sp = scenario.space
    base = scenario.origin.base_altitude_msl_m
    for m in (margin_m, min(margin_m, 1000.0), 0.0):
        xs = np.arange(-m, sp.x_max_m + m + cell_m, cell_m)
        ys = np.arange(-m, sp.y_max_m + m + cell_m, cell_m)
        gx, gy = np.meshgrid(xs, ys)
        try:
            z = terrain_height_m(scenario.terrain, gx, gy)
        except DemCoverageError:  # beyond a raster's coverage: a narrower margin, then the space itself
            if m == 0.0:
                raise
            continue
        if np.all(np.isfinite(z)):
            return TerrainTable(float(xs[0]), float(ys[0]), cell_m, base + z)
    raise ValueError("the scenario's terrain has no finite heights over its flight space")


def sub_grid_heights(
    table: TerrainTable, origin: Origin, lat_e7: int, lon_e7: int, spacing_m: float, gridbit: int
) -> list[int]:
    """The 16 AMSL heights (whole metres) of sub-grid `gridbit` of the block whose south-west corner is
    (lat_e7, lon_e7), in TERRAIN_DATA order."""
    i0 = SUB_GRID * (gridbit // GRID_MUL_EAST)
    j0 = SUB_GRID * (gridbit % GRID_MUL_EAST)
    north = (i0 + np.repeat(np.arange(SUB_GRID), SUB_GRID)) * spacing_m
    east = (j0 + np.tile(np.arange(SUB_GRID), SUB_GRID)) * spacing_m
    dlat_e7 = north / LOCATION_SCALING_M
    mid_lat_deg = (lat_e7 + dlat_e7 / 2) * 1e-7
    dlon_e7 = east / (LOCATION_SCALING_M * np.maximum(np.cos(np.radians(mid_lat_deg)), 0.01))
    lat = (lat_e7 + dlat_e7) * 1e-7
    lon = (lon_e7 + dlon_e7) * 1e-7
    local = geodetic_to_local(origin, np.stack([lat, lon, np.zeros_like(lat)], axis=-1))
    h = table.height_amsl_m(local[:, 0], local[:, 1])
    return [int(v) for v in np.clip(np.round(h), -32768, 32767)]


def requested_bits(mask: int) -> list[int]:
    """The gridbits a TERRAIN_REQUEST's mask asks for."""
    return [b for b in range(GRID_MUL_NORTH * GRID_MUL_EAST) if mask >> b & 1]
