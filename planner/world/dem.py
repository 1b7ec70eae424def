"""Real terrain: a digital elevation model (GeoTIFF, SRTM `.hgt`, any raster GDAL reads) as the terrain's
base surface, in the local frame.

A height is the bilinear interpolation between the pixel centres of the raster itself, at the point's
position in the raster's own CRS: local (x, y) -> WGS84 latitude/longitude (planner.world.geodesy, exact) ->
the raster's CRS (pyproj) -> a fractional pixel. Nothing is resampled onto another grid, so the planner,
the missions, the flight checks, the figures and the replay all see the raster's own surface.

Vertical datum: local z = raster value - origin.base_altitude_msl_m for a raster of heights above mean
sea level (`dem_vertical_datum = "amsl"`: SRTM and most national models, whose heights are orthometric);
for ellipsoidal heights (`"ellipsoid"`) the geoid undulation N at the origin is taken off first
(AMSL = h - N, `origin.geoid_undulation_m`).

Coverage: the raster must hold data (no nodata pixel) over the flight space and `dem_margin_m` around
it, where the holds and run-ins lie; only that window is read. A height asked for outside the window is
an error (`DemCoverageError`, one line), never a guess.

Upper envelope (what makes the planner's leg checks safe between samples, planner.world.terrain.TerrainGrid):
not a slope bound, which a cliff makes useless (a 3 km wall over 50 m pixels has slope 60), but the
largest pixel near each envelope node: a bilinear value never exceeds its cell's four pixels, so the
largest pixel of a block that holds every cell a disc touches bounds the surface over the disc
(`DemSurface.upper_m`). Which block: J = d(col, row)/d(x, y) maps the disc into an ellipse of radius at
most sigma_max(J) * r pixels; sigma_max(J) is taken as the largest over a 9 x 9 grid of the window's area
(central differences) times 1.01: J changes by under 0.1 % across 100 km for UTM and geographic rasters
alike (scale factor and cos(latitude)). tests/planner/world/test_dem.py checks the envelope against 200 000
random points and a wall.
"""

from __future__ import annotations

import functools
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from planner.files.safe_read import decode_utf8, loads_toml, read_regular_bytes
from planner.world.geodesy import geodetic_to_local, local_to_geodetic
from planner.world.scenario import Origin, ScenarioError

MAX_WINDOW_PIXELS = 16_000_000  # 128 MB as float64 (and as much per envelope block size); an SRTM 1" tile is 13 M
_BOUNDARY_STEP_M = 100.0  # the area's outline is traced this finely to find its pixel window
_PAD_PIXELS = 2


class DemCoverageError(ScenarioError):
    """A height was asked for where the DEM window holds no data (one line, names the file)."""


def bilinear_at(h: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Bilinear value of the grid h (rows, cols) at fractional node indices (col, row); beyond the grid,
    the nearest edge's value."""
    rows, cols = h.shape
    i0 = np.clip(np.floor(col).astype(np.intp), 0, max(cols - 2, 0))
    j0 = np.clip(np.floor(row).astype(np.intp), 0, max(rows - 2, 0))
    fu = np.clip(col - i0, 0.0, 1.0)
    fv = np.clip(row - j0, 0.0, 1.0)
    i1 = np.minimum(i0 + 1, cols - 1)
    j1 = np.minimum(j0 + 1, rows - 1)
    top = h[j0, i0] * (1.0 - fu) + h[j0, i1] * fu
    bottom = h[j1, i0] * (1.0 - fu) + h[j1, i1] * fu
    return top * (1.0 - fv) + bottom * fv


@functools.lru_cache(maxsize=8)
def _to_raster_crs(crs_wkt: str):
    from pyproj import CRS, Transformer

    return Transformer.from_crs(CRS.from_epsg(4326), CRS.from_wkt(crs_wkt), always_xy=True)


@dataclass(frozen=True, eq=False)
class DemSurface:
    """The window of a raster that covers the flight space, as heights in the local frame."""

    path: str  # as the scenario names it, for messages
    sha256: str  # of the whole raster file
    origin: Origin
    offset_m: float  # local z = raster value + offset_m
    heights: np.ndarray  # (rows, cols) raster values of the window, float64, read-only
    affine: tuple[float, float, float, float, float, float]  # GDAL order of the window: X = c + a*col + b*row ...
    crs_wkt: str
    vertical_datum: str

    def _key(self) -> tuple:
        return (self.sha256, self.origin, self.offset_m, self.affine, self.heights.shape)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, DemSurface) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # ------------------------------------------------------------ geometry

    def pixel_of(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Local (x, y) -> fractional (column, row) of the window, measured between pixel centres
        (pixel (0, 0)'s centre is (0, 0))."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        shape = np.broadcast_shapes(x.shape, y.shape)
        xf, yf = np.broadcast_to(x, shape).ravel(), np.broadcast_to(y, shape).ravel()
        lla = local_to_geodetic(self.origin, np.column_stack([xf, yf, np.zeros_like(xf)]))
        big_x, big_y = _to_raster_crs(self.crs_wkt).transform(lla[:, 1], lla[:, 0])
        c, a, b, f, d, e = self.affine
        det = a * e - b * d
        dx, dy = np.asarray(big_x) - c, np.asarray(big_y) - f
        col = (e * dx - b * dy) / det - 0.5
        row = (a * dy - d * dx) / det - 0.5
        return col.reshape(shape), row.reshape(shape)

    def height_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Bilinear height (local z) at local (x, y); DemCoverageError outside the window's data."""
        col, row = self.pixel_of(x_m, y_m)
        h = self.heights
        rows, cols = h.shape
        tol = 1e-6
        outside = ~((col >= -tol) & (col <= cols - 1 + tol) & (row >= -tol) & (row <= rows - 1 + tol))
        if outside.any():
            k = int(np.flatnonzero(outside.ravel())[0])
            xs = np.broadcast_to(np.asarray(x_m, dtype=float), outside.shape).ravel()[k]
            ys = np.broadcast_to(np.asarray(y_m, dtype=float), outside.shape).ravel()[k]
            raise DemCoverageError(
                f"{self.path}: terrain.dem: no data at local (x, y) = ({xs:.0f}, {ys:.0f}) m, outside the "
                f"flight space and its terrain.dem_margin_m; widen the margin or use a larger raster"
            )
        return bilinear_at(h, col, row) + self.offset_m

    @functools.cached_property
    def pixels_per_m(self) -> float:
        """The largest stretch of the local frame into the window's pixels, sigma_max(d(col, row)/d(x, y)),
        over a 9 x 9 grid of the window's area, times 1.01 (see the module's text)."""
        rows, cols = self.heights.shape
        c, a, b, f, d, e = self.affine
        # the window's corners back in the local frame give the area to sample
        corner_cols, corner_rows = np.array([0.0, cols, 0.0, cols]), np.array([0.0, 0.0, rows, rows])
        big_x, big_y = c + a * corner_cols + b * corner_rows, f + d * corner_cols + e * corner_rows
        lon, lat = _to_raster_crs(self.crs_wkt).transform(big_x, big_y, direction="INVERSE")
        loc = geodetic_to_local(self.origin, np.column_stack([lat, lon, np.zeros(4)]))
        xs = np.linspace(loc[:, 0].min(), loc[:, 0].max(), 9)
        ys = np.linspace(loc[:, 1].min(), loc[:, 1].max(), 9)
        gx, gy = (v.ravel() for v in np.meshgrid(xs, ys))
        step = 10.0
        ce, re_ = (p - q for p, q in zip(self.pixel_of(gx + step, gy), self.pixel_of(gx - step, gy), strict=True))
        cn, rn = (p - q for p, q in zip(self.pixel_of(gx, gy + step), self.pixel_of(gx, gy - step), strict=True))
        jac = np.stack([np.stack([ce, cn], axis=-1), np.stack([re_, rn], axis=-1)], axis=-2) / (2 * step)
        return 1.01 * float(np.linalg.svd(jac, compute_uv=False)[:, 0].max())

    def upper_m(self, x_m: np.ndarray, y_m: np.ndarray, radius_m: float) -> np.ndarray:
        """An upper bound of the surface (local z) over the disc of `radius_m` around each (x, y).

        A bilinear value never exceeds the largest of its cell's four pixels, and every point of the disc
        lies in a cell whose pixels are within k = ceil(radius * pixels_per_m + 1.5) pixels (per axis) of
        the pixel nearest the centre; so the largest pixel of that (2k+1)^2 block bounds the disc. Blocks
        reaching past the window count as unbounded (inf): the margin keeps them off the flight space."""
        k = int(np.ceil(radius_m * self.pixels_per_m + 1.5))
        col, row = self.pixel_of(x_m, y_m)
        return self._at(self._block_max(k), col, row) + self.offset_m

    def slope_near_m(self, x_m: np.ndarray, y_m: np.ndarray, radius_m: float) -> np.ndarray:
        """An upper bound of |grad z| (m/m) over the disc of `radius_m` around each (x, y).

        Within one bilinear cell the derivative along the columns is a convex combination of the cell's
        two column differences, likewise along the rows; so the cell's |grad| in pixel units is at most
        hypot(largest column difference, largest row difference), and in the local frame at most
        pixels_per_m times that. The largest over the same block as `upper_m` bounds the disc."""
        k = int(np.ceil(radius_m * self.pixels_per_m + 1.5))
        block = self._block_max(k, slopes=True)
        col, row = self.pixel_of(x_m, y_m)
        return self._at(block, col, row) * self.pixels_per_m

    def _at(self, block: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
        rows, cols = block.shape
        i = np.rint(col).astype(np.intp)
        j = np.rint(row).astype(np.intp)
        inside = (i >= 0) & (i < cols) & (j >= 0) & (j < rows)
        out = np.full(np.shape(col), np.inf)
        out[inside] = block[j[inside], i[inside]]
        return out

    def _block_max(self, k: int, slopes: bool = False) -> np.ndarray:
        """The largest pixel (or cell slope, in pixel units) of the (2k+1)^2 block around each pixel;
        inf where the block reaches past the window. Kept per (k, slopes): the envelope asks once a band."""
        cache = self.__dict__.setdefault("_block_cache", {})
        if (k, slopes) not in cache:
            from scipy.ndimage import maximum_filter

            values, half = self.heights, k
            if slopes:  # cell (j, i) spans pixels j..j+1, i..i+1; stored at its lower corner, last row/col 0
                h = self.heights
                dc = np.abs(np.diff(h, axis=1))
                dr = np.abs(np.diff(h, axis=0))
                cell = np.hypot(np.maximum(dc[:-1], dc[1:]), np.maximum(dr[:, :-1], dr[:, 1:]))
                values = np.zeros_like(h)
                values[:-1, :-1] = cell
                # a block centred on pixel p holds the cells from p-k to p+k-1: shift by half a cell is
                # covered by taking the block one wider
                half = k + 1
            cache[(k, slopes)] = maximum_filter(values, size=2 * half + 1, mode="constant", cval=np.inf)
        return cache[(k, slopes)]


def load_dem(
    path: Path,
    shown: str,
    origin: Origin,
    x_max_m: float,
    y_max_m: float,
    margin_m: float,
    vertical_datum: str,
    geoid_undulation_m: float,
    sha256: str,
) -> DemSurface:
    """Read the window of the raster at `path` that covers the flight space plus `margin_m`.
    `shown` is the scenario file (for messages); `sha256`, if not empty, must match the raster's."""
    from rasterio.errors import RasterioError
    from rasterio.io import MemoryFile
    from rasterio.windows import Window

    def fail(why: str) -> None:
        raise ScenarioError(f"{shown}: terrain.dem: {path.name}: {why}")

    try:
        raw = read_regular_bytes(path, "raster", "raster", ValueError)
    except ValueError as err:  # "<raster path>: no such raster file" and the like
        raise ScenarioError(f"{shown}: terrain.dem: {err}") from None
    digest = hashlib.sha256(raw).hexdigest()
    if sha256 and sha256 != digest:
        raise ScenarioError(
            f"{shown}: terrain.dem_sha256: the raster's SHA-256 is {digest[:12]}..., not the {sha256[:12]}... "
            "the scenario names (the raster was replaced or edited)"
        )
    try:
        # Hash and data from the same bytes; the file's own name kept (SRTM .hgt georeferences by its name).
        with MemoryFile(raw, filename=path.name) as mem, mem.open() as src:
            if src.crs is None:
                fail("the raster has no coordinate reference system; give it one (e.g. gdal_edit.py -a_srs)")
            crs_wkt = src.crs.to_wkt()
            t = src.transform
            full = (t.c, t.a, t.b, t.f, t.d, t.e)
            probe = DemSurface(shown, digest, origin, 0.0, np.zeros((2, 2)), full, crs_wkt, vertical_datum)
            # the pixel window of the area's outline (the image of a rectangle's outline bounds its image)
            ex = np.arange(-margin_m, x_max_m + margin_m + _BOUNDARY_STEP_M, _BOUNDARY_STEP_M)
            ny = np.arange(-margin_m, y_max_m + margin_m + _BOUNDARY_STEP_M, _BOUNDARY_STEP_M)
            bx = np.concatenate([ex, ex, np.full(ny.size, -margin_m), np.full(ny.size, x_max_m + margin_m)])
            by = np.concatenate([np.full(ex.size, -margin_m), np.full(ex.size, y_max_m + margin_m), ny, ny])
            col, row = probe.pixel_of(bx, by)
            if not (np.isfinite(col).all() and np.isfinite(row).all()):
                fail("the flight space cannot be placed in the raster's CRS")
            c0 = int(np.floor(col.min())) - _PAD_PIXELS
            c1 = int(np.ceil(col.max())) + _PAD_PIXELS + 1
            r0 = int(np.floor(row.min())) - _PAD_PIXELS
            r1 = int(np.ceil(row.max())) + _PAD_PIXELS + 1
            if c0 < 0 or r0 < 0 or c1 >= src.width or r1 >= src.height:
                lla = local_to_geodetic(
                    origin, np.array([[-margin_m, -margin_m, 0.0], [x_max_m + margin_m, y_max_m + margin_m, 0.0]])
                )
                fail(
                    f"the raster ({src.width} x {src.height} pixels) does not cover the flight space and its "
                    f"terrain.dem_margin_m = {margin_m:g} m (lat {lla[0, 0]:.4f}..{lla[1, 0]:.4f}, "
                    f"lon {lla[0, 1]:.4f}..{lla[1, 1]:.4f}); needs pixels {c0}..{c1} x {r0}..{r1}"
                )
            if (c1 - c0) * (r1 - r0) > MAX_WINDOW_PIXELS:
                fail(
                    f"the flight space covers {(c1 - c0) * (r1 - r0):,} pixels of the raster; allowed at most "
                    f"{MAX_WINDOW_PIXELS:,} (use a coarser raster)"
                )
            band = src.read(1, window=Window(c0, r0, c1 - c0, r1 - r0), masked=True)
            heights = np.ma.filled(band.astype(float), np.nan)
    except RasterioError as err:
        fail(f"not a raster GDAL can read ({str(err).splitlines()[0][:160]})")
    bad = ~np.isfinite(heights)
    if bad.any():
        fail(
            f"{int(bad.sum())} nodata pixels within the flight space and its terrain.dem_margin_m "
            f"(first at pixel column {c0 + int(np.argwhere(bad)[0][1])}, row {r0 + int(np.argwhere(bad)[0][0])}); "
            "fill the voids first (e.g. gdal_fillnodata.py)"
        )
    if np.abs(heights).max() > 12_000.0:
        fail(f"heights up to {np.abs(heights).max():.0f} m; allowed within ±12000 m (is the raster in metres?)")
    heights.flags.writeable = False
    window_affine = (t.c + t.a * c0 + t.b * r0, t.a, t.b, t.f + t.d * c0 + t.e * r0, t.d, t.e)
    offset = -origin.base_altitude_msl_m
    if vertical_datum == "ellipsoid":
        offset -= geoid_undulation_m
    return DemSurface(shown, digest, origin, offset, heights, window_affine, crs_wkt, vertical_datum)


_SAFE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}")
_DEM_LINE = re.compile(r"""^(?P<lead>[ \t]*dem[ \t]*=[ \t]*)(?:"[^"\n]*"|'[^'\n]*')(?P<tail>[ \t]*(?:#.*)?)$""", re.M)
_SHA_LINE = re.compile(r"""^[ \t]*dem_sha256[ \t]*=[ \t]*(?:"[^"\n]*"|'[^'\n]*')[ \t]*(?:#.*)?\n?""", re.M)


def folder_copy(scenario_path: Path, scenario_bytes: bytes, dem: DemSurface) -> tuple[bytes, str, bytes]:
    """What a plan folder holds of a raster scenario: its scenario.toml with `terrain.dem` naming the
    raster beside it and `terrain.dem_sha256` pinning it, the raster's file name, and its bytes.

    The scenario's text is kept as written but for those two lines, and the result is parsed again and
    compared with the original, key by key, so a scenario the edit could misread is refused instead."""
    import tomllib

    raster = (scenario_path.parent / (dem_key(scenario_bytes) or "")).resolve()
    name = raster.name
    if not _SAFE_NAME.fullmatch(name):
        raise ScenarioError(
            f"{scenario_path}: terrain.dem: {name[:40]!r}: a raster's file name may hold only ASCII letters, "
            "digits and '._-' (it is copied into the plan folder under that name)"
        )
    raw = read_regular_bytes(raster, "raster", "raster", ScenarioError)
    if hashlib.sha256(raw).hexdigest() != dem.sha256:
        raise ScenarioError(f"{scenario_path}: terrain.dem: {name}: the raster changed while it was being planned")
    text = scenario_bytes.decode("utf-8")
    text = _SHA_LINE.sub("", text)
    new, count = _DEM_LINE.subn(
        lambda m: f'{m["lead"]}"{name}"{m["tail"]}\ndem_sha256 = "{dem.sha256}"  # written by cmpio plan', text
    )
    ok = count == 1
    if ok:
        try:
            a, b = tomllib.loads(text), tomllib.loads(new)
        except tomllib.TOMLDecodeError:
            ok = False
        else:
            ta, tb = dict(a.get("terrain", {})), dict(b.get("terrain", {}))
            ok = tb.pop("dem", None) == name and tb.pop("dem_sha256", None) == dem.sha256
            ta.pop("dem", None)
            ok = (
                ok
                and ta == tb
                and {k: v for k, v in a.items() if k != "terrain"} == {k: v for k, v in b.items() if k != "terrain"}
            )
    if not ok:
        raise ScenarioError(
            f"{scenario_path}: terrain.dem: write it as one plain line under [terrain], "
            'dem = "path/to/raster.tif" (the plan folder gets a copy of the scenario naming its own copy of the raster)'
        )
    return new.encode("utf-8"), name, raw


def scenario_folder_files(scenario_path: Path, dem: DemSurface | None) -> list[tuple[str, bytes]]:
    """The files a plan folder holds of its scenario: `scenario.toml` and, for a raster terrain, the
    raster beside it (folder_copy). Names are relative to the folder."""
    scenario_bytes = read_regular_bytes(scenario_path, "scenario", "scenario", ScenarioError)
    if dem is None:
        return [("scenario.toml", scenario_bytes)]
    scenario_bytes, name, raw = folder_copy(scenario_path, scenario_bytes, dem)
    return [(name, raw), ("scenario.toml", scenario_bytes)]


def dem_key(scenario_bytes: bytes) -> str | None:
    """The `terrain.dem` string of a scenario file's bytes (read with planner.files.safe_read's rules), or None:
    no raster, or not a scenario that parses (its own loading says what is wrong)."""
    try:
        raw = loads_toml(decode_utf8(scenario_bytes, "<scenario>", ValueError), "<scenario>", ValueError)
    except ValueError:
        return None
    terrain = raw.get("terrain")
    dem = terrain.get("dem") if isinstance(terrain, dict) else None
    return dem if isinstance(dem, str) and dem else None
