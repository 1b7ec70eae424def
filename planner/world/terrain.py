"""Plateau terrain, eq 6-8, and a conservative height grid for fast clearance checks.

Heights are in the local frame: metres above the scenario's base altitude.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from planner.files.disk_cache import cached_float
from planner.world.scenario import Space, Terrain


def maximum_filter(a: np.ndarray, size: int) -> np.ndarray:
    """The largest value of each (size x size) block of `a` (2-D) centred on every element, edge elements
    repeated beyond the edges: scipy.ndimage.maximum_filter(a, size, mode="nearest") for an odd size,
    written out because importing scipy.ndimage costs a quarter of a second of every plan's start-up.
    Separable (rows, then columns), one shifted np.maximum per window offset; a maximum is exact, so
    the values are the same to the bit."""
    if size % 2 != 1 or a.ndim != 2:
        raise ValueError("maximum_filter: an odd size and a 2-D array")
    r = size // 2
    out = a
    for _ in range(2):  # along axis 0, then the transpose's axis 0 (the columns); transposed back at the end
        n = out.shape[0]
        padded = np.pad(out, [(r, r), (0, 0)], mode="edge")
        out = padded[:n].copy()
        for k in range(1, size):
            np.maximum(out, padded[k : k + n], out=out)
        out = out.T
    return np.ascontiguousarray(out)


def datum_height_m(t: Terrain, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Eq 6, the datum terrain Z1. Written for x, y in `datum_unit_m` (km in the paper); its value
    (about ±3.4 units for the paper's constants) is scaled by `datum_scale_m` and shifted by
    `datum_offset_m` to metres. Note eq 6 uses f twice (amplitude and frequency), as printed."""
    x = np.asarray(x_m, dtype=float) / t.datum_unit_m
    y = np.asarray(y_m, dtype=float) / t.datum_unit_m
    r = np.sqrt(x * x + y * y)
    z1 = (
        np.sin(y + t.a)
        + t.b * np.sin(x)
        + t.c * np.cos(t.d * r)
        + t.e * np.cos(x)
        + t.f * np.sin(t.f * r)
        + t.g * np.cos(y)
    )
    return z1 * t.datum_scale_m + t.datum_offset_m


def peak_height_m(t: Terrain, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Eq 7, the peak terrain Z2 = sum of Gaussian peaks + Z0."""
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    z2 = np.full(np.broadcast_shapes(x.shape, y.shape), t.z0_m, dtype=float)
    for p in t.peaks:
        z2 += p.height_m * np.exp(-(((x - p.x_m) / p.x_scale_m) ** 2) - ((y - p.y_m) / p.y_scale_m) ** 2)
    return z2


def terrain_height_m(t: Terrain, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Eq 8: Z = max(Z1, Z2). With a raster (`terrain.dem`), Z = DEM + the peaks of eq 7 without Z0:
    the raster replaces eq 6 and the datum, and peaks stand on it (a max would hide a peak in a valley)."""
    if t.dem is not None:
        return t.dem.height_m(x_m, y_m) + peak_height_m(t, x_m, y_m)  # z0_m is 0 with a raster
    return np.maximum(datum_height_m(t, x_m, y_m), peak_height_m(t, x_m, y_m))


def height_bound_m(t: Terrain, x_lo_m: float, x_hi_m: float, y_lo_m: float, y_hi_m: float) -> float:
    """An upper bound of eq 8's Z over the box [x_lo, x_hi] x [y_lo, y_hi] (inf with a raster): eq 6's
    terms at their amplitudes, and each peak of eq 7 at the box's point nearest its centre (a Gaussian with
    separate x and y scales is largest there; a negative one counts 0). Lets a clearance check skip the
    point-by-point terrain where a hold or run-in lies well above every hill."""
    if t.dem is not None:
        return math.inf
    amplitude = 1.0 + abs(t.b) + abs(t.c) + abs(t.e) + abs(t.f) + abs(t.g)
    datum = amplitude * abs(t.datum_scale_m) + t.datum_offset_m
    peaks = t.z0_m
    for p in t.peaks:
        dx = max(0.0, x_lo_m - p.x_m, p.x_m - x_hi_m) / p.x_scale_m
        dy = max(0.0, y_lo_m - p.y_m, p.y_m - y_hi_m) / p.y_scale_m
        peaks += max(p.height_m, 0.0) * math.exp(-dx * dx - dy * dy)
    return max(datum, peaks) + 1e-6  # a micrometre above for the rounding of the point-by-point sums


def peak_slope_bound(t: Terrain) -> float:
    """Closed-form bound of |grad| of eq 7's peaks summed: a Gaussian h exp(-r^2/s^2) is steepest at
    r = s/sqrt(2), with slope h sqrt(2/e) / s; per peak the smaller scale is taken."""
    return sum(p.height_m * math.sqrt(2.0 / math.e) / min(p.x_scale_m, p.y_scale_m) for p in t.peaks)


@functools.lru_cache(maxsize=16)
def slope_bound(t: Terrain, space: Space, step_m: float = 25.0) -> float:
    """An upper estimate of |grad Z| (m/m) over the flight space.

    Cached per terrain and space (both frozen, so equal scenarios share it): it is an eighth of a 3-UAV
    plan's time, and `cmpio run`, the convergence curves and the benchmarks plan one scenario repeatedly.
    Also kept on disk between processes (planner/files/disk_cache.py: 0.15-0.35 s of a plan's start-up).

    The largest central-difference gradient on a grid of `step_m`, plus an allowance for the gradient
    growing between grid points (second derivative bound times step), times a 10 % safety factor.
    The closed-form bound (sum of every term's maximal gradient) is valid but about four times too
    loose for the paper's terrain, because the peaks' steepest flanks are kilometres apart.

    Not for a raster terrain: a cliff makes any slope bound useless; its envelope is built from the
    raster's pixels instead (TerrainGrid, planner.world.dem)."""
    if t.dem is not None:
        raise ValueError("slope_bound: a raster terrain's envelope comes from its pixels (DemSurface.upper_m)")
    return cached_float("slope-bound", (t, space, float(step_m)), lambda: _slope_bound(t, space, step_m))


def _slope_bound(t: Terrain, space: Space, step_m: float) -> float:
    xs = np.arange(0.0, space.x_max_m + step_m, step_m)
    ys = np.arange(0.0, space.y_max_m + step_m, step_m)
    # In bands of rows, each with one row of its neighbours on either side, so the central differences
    # (and the one-sided ones at the space's edges) are exactly np.gradient's over the whole grid, without
    # the whole grid in memory (64 M nodes for a 200 km square at 25 m).
    grad = 0.0
    rows = max(1, BUILD_BAND_NODES // xs.size)
    for j0 in range(0, ys.size, rows):
        j1 = min(ys.size, j0 + rows)
        lo, hi = max(0, j0 - 1), min(ys.size, j1 + 1)
        gx, gy = np.meshgrid(xs, ys[lo:hi])
        dzdy, dzdx = np.gradient(terrain_height_m(t, gx, gy), step_m)  # >= 2 rows, >= 41 columns (space >= 1 km)
        band = slice(j0 - lo, j0 - lo + (j1 - j0))
        grad = max(grad, float(np.sqrt(dzdx[band] ** 2 + dzdy[band] ** 2).max()))
    u = t.datum_unit_m
    curv_datum = abs(t.datum_scale_m) / u**2 * (1 + abs(t.b) + abs(t.c) * t.d**2 + abs(t.e) + t.f**3 + abs(t.g))
    curv_peak = max((2 * p.height_m / min(p.x_scale_m, p.y_scale_m) ** 2 for p in t.peaks), default=0.0)
    return 1.1 * (grad + max(curv_datum, curv_peak) * step_m)


BUILD_BAND_NODES = 1 << 18  # nodes per band of rows while the grid is built (2 MB a float array)


@dataclass(frozen=True)
class TerrainGrid:
    """Upper envelope of the terrain on a regular grid, so that a grid lookup never under-estimates.

    `upper_m[j, i]` bounds Z over the square of side `cell_m` centred on (i*cell_m, j*cell_m) and its
    eight neighbours: the exact height at the centre plus slope_bound * (distance to the far corner of
    the 3x3 block). A point is looked up by its nearest node, so any point within cell_m/2 (per axis)
    of a sample falls in the block of that sample's node; sampling a leg every `cell_m` therefore
    bounds the terrain everywhere along the leg (every point of the leg lies within cell_m/2 of a
    sample along the leg direction, so within the 3x3 block of that sample's nearest node).
    """

    cell_m: float
    upper_m: np.ndarray  # (ny, nx)
    margin_m: float  # how much the envelope can over-estimate the true height
    # A coarser envelope for culling: `coarse_upper_m[J, I]` bounds `upper_m` at the nearest fine node
    # of every point within coarse_cell_m (per axis) of the coarse node (I, J), so a leg sampled every
    # coarse_cell_m that clears the coarse envelope clears the fine one. Legs that do not are sampled
    # again on the fine grid.
    coarse_cell_m: float = 0.0
    coarse_upper_m: np.ndarray | None = None

    @classmethod
    def build(cls, t: Terrain, space: Space, cell_m: float = 50.0, coarse_factor: int = 8) -> TerrainGrid:
        """The envelope of `t` over `space`; the last few are kept (read-only: the planner's problems of
        one scenario share it)."""
        return _build_grid(cls, t, space, cell_m, coarse_factor)

    @classmethod
    def _build(cls, t: Terrain, space: Space, cell_m: float, coarse_factor: int) -> TerrainGrid:
        nx = int(np.ceil(space.x_max_m / cell_m)) + 1
        ny = int(np.ceil(space.y_max_m / cell_m)) + 1
        xs = np.arange(nx) * cell_m
        ys = np.arange(ny) * cell_m
        if t.dem is not None:
            upper, exact = _dem_upper(t, xs, ys, cell_m)
            return cls._from_blocks(upper, exact_nodes_m=exact, cell_m=cell_m, k=coarse_factor)
        # Node heights a band of rows at a time: the terrain formula's temporaries stay a few MB whatever
        # the space (a 200 km square is 16 M nodes; in one piece it took gigabytes). Same values.
        exact = np.empty((ny, nx))
        rows = max(1, BUILD_BAND_NODES // nx)
        for j in range(0, ny, rows):
            gx, gy = np.meshgrid(xs, ys[j : j + rows])
            exact[j : j + rows] = terrain_height_m(t, gx, gy)
        # 3x3 max filter of node heights (edge nodes repeated), then add the worst-case rise within the block.
        block = maximum_filter(exact, 3)
        del exact
        margin = slope_bound(t, space) * cell_m * np.sqrt(2.0) * 0.5
        block += margin
        return cls._from_blocks(block, exact_nodes_m=None, cell_m=cell_m, k=coarse_factor, margin_m=float(margin))

    @classmethod
    def _from_blocks(
        cls, upper: np.ndarray, exact_nodes_m: np.ndarray | None, cell_m: float, k: int, margin_m: float = 0.0
    ) -> TerrainGrid:
        if exact_nodes_m is not None:  # a raster: the largest over-estimate at a node
            margin_m = float(np.max(upper - exact_nodes_m))
        coarse = np.ascontiguousarray(maximum_filter(upper, 2 * (k + 1) + 1)[::k, ::k])
        upper.flags.writeable = False
        coarse.flags.writeable = False
        return cls(
            cell_m=cell_m,
            upper_m=upper,
            margin_m=margin_m,
            coarse_cell_m=cell_m * k,
            coarse_upper_m=coarse,
        )

    def lookup(self, x_m: np.ndarray, y_m: np.ndarray, coarse: bool = False) -> np.ndarray:
        """Upper bound of the terrain height near (x, y); points outside the grid are clamped."""
        grid, cell = (self.coarse_upper_m, self.coarse_cell_m) if coarse else (self.upper_m, self.cell_m)
        ny, nx = grid.shape
        inv = 1.0 / cell
        i = np.clip((np.asarray(x_m) * inv + 0.5).astype(np.intp), 0, nx - 1)  # round half up
        j = np.clip((np.asarray(y_m) * inv + 0.5).astype(np.intp), 0, ny - 1)
        return grid.ravel()[j * nx + i]


def _dem_upper(t: Terrain, xs: np.ndarray, ys: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The envelope of a raster terrain at the nodes, and the exact node heights. Two valid bounds of Z
    over a node's 3 x 3 block, the smaller kept:

    - the raster's largest pixel around the block (`DemSurface.upper_m`, radius 1.5 cell * sqrt 2) plus
      the peaks at the node and their slope over that radius: tight at cliffs;
    - as for the formula: the largest of the block's nine node heights plus the local slope bound (the
      raster's, `slope_near_m`, plus the peaks') times half a cell's diagonal, the farthest any point
      of the block lies from its nearest node: tight on smooth ground.

    A band of rows at a time (with one row of neighbours either side for the 3 x 3 maximum)."""
    radius = 1.5 * cell_m * math.sqrt(2.0)
    half_diag = 0.5 * cell_m * math.sqrt(2.0)
    peak_slope = peak_slope_bound(t)
    exact = np.empty((ys.size, xs.size))
    pixel_bound = np.empty_like(exact)
    slope = np.empty_like(exact)
    rows = max(1, BUILD_BAND_NODES // xs.size)
    for j in range(0, ys.size, rows):
        gx, gy = np.meshgrid(xs, ys[j : j + rows])
        peaks = peak_height_m(t, gx, gy)
        exact[j : j + rows] = t.dem.height_m(gx, gy) + peaks
        pixel_bound[j : j + rows] = t.dem.upper_m(gx, gy, radius) + peaks + peak_slope * radius
        slope[j : j + rows] = t.dem.slope_near_m(gx, gy, radius)
    smooth_bound = maximum_filter(exact, 3) + (slope + peak_slope) * half_diag
    return np.minimum(pixel_bound, smooth_bound), exact


@functools.lru_cache(maxsize=2)  # the largest allowed space (200 km square) holds 130 MB
def _build_grid(cls: type[TerrainGrid], t: Terrain, space: Space, cell_m: float, coarse_factor: int) -> TerrainGrid:
    return cls._build(t, space, cell_m, coarse_factor)
