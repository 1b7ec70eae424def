"""Rasters written for the DEM tests: real CRSs (UTM 46N, geographic SRTM tiles), heights chosen by a
function of the local frame, so a test knows what the planner should see."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import rasterio
from pyproj import Transformer
from rasterio.transform import Affine

from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import Origin

UTM46N = "EPSG:32646"  # 90-96 deg E: plateau_3uav's origin (34 N, 92 E) lies in it


def write_utm_raster(
    path: Path,
    origin: Origin,
    height_local_m: Callable[[np.ndarray, np.ndarray], np.ndarray],
    extent_m: float,
    pixel_m: float = 50.0,
    margin_m: float = 6000.0,
    nodata_box: tuple[float, float, float, float] | None = None,
    crs: str | None = UTM46N,
) -> Path:
    """A north-up GeoTIFF in UTM whose pixel centres hold base altitude + height_local_m(x, y) (x, y in
    the local frame of `origin`), covering [-margin, extent + margin] in x and y. Pixels whose local
    position falls in `nodata_box` (x0, y0, x1, y1) are nodata."""
    to_utm = Transformer.from_crs("EPSG:4326", UTM46N, always_xy=True)
    e0, n0 = to_utm.transform(origin.lon_deg, origin.lat_deg)
    west, north = e0 - margin_m, n0 + extent_m + margin_m
    n = int((extent_m + 2 * margin_m) / pixel_m) + 1
    ee, nn = np.meshgrid(west + (np.arange(n) + 0.5) * pixel_m, north - (np.arange(n) + 0.5) * pixel_m)
    lon, lat = Transformer.from_crs(UTM46N, "EPSG:4326", always_xy=True).transform(ee.ravel(), nn.ravel())
    local = geodetic_to_local(origin, np.column_stack([lat, lon, np.zeros_like(lat)]))
    z = (height_local_m(local[:, 0], local[:, 1]) + origin.base_altitude_msl_m).reshape(n, n)
    if nodata_box is not None:
        x0, y0, x1, y1 = nodata_box
        inside = (local[:, 0] >= x0) & (local[:, 0] <= x1) & (local[:, 1] >= y0) & (local[:, 1] <= y1)
        z.ravel()[inside] = -32768.0
    with rasterio.open(
        path, "w", driver="GTiff", width=n, height=n, count=1, dtype="float32", crs=crs,
        transform=Affine(pixel_m, 0.0, west, 0.0, -pixel_m, north), nodata=-32768.0, compress="deflate",
    ) as dst:  # fmt: skip
        dst.write(z.astype("float32"), 1)
    return path


def write_srtm_hgt(folder: Path, lat_deg: int, lon_deg: int, heights: np.ndarray) -> Path:
    """An SRTM tile as NASA ships it: big-endian int16, rows from the north, named by its SW corner."""
    name = f"{'N' if lat_deg >= 0 else 'S'}{abs(lat_deg):02d}{'E' if lon_deg >= 0 else 'W'}{abs(lon_deg):03d}.hgt"
    path = folder / name
    path.write_bytes(np.asarray(heights, dtype=">i2").tobytes())
    return path
