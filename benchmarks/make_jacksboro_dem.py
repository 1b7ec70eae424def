"""Write scenarios/dem/jacksboro_fault_dem.tif, the bundled real-terrain raster, from the DEM that
matplotlib ships as sample data (`matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz")`).

What it is: a real elevation model of the Jacksboro fault area in the Cumberland Mountains, Campbell
County, Tennessee (36.45-36.73 N, 84.41-84.08 W), 344 x 403 pixels of 3 arc-seconds (about 93 m north-south,
75 m east-west there), heights in metres (236-1076 m: the top is Cross Mountain, 1077 m on the survey maps).
matplotlib's sample data gives no provenance beyond that; a 3" grid of the US is the resolution of SRTM3
and of the USGS NED's 3" product, whose heights are above mean sea level (orthometric), horizontal
WGS84/NAD83 (within a metre of each other here). The npz stores the outer edges of the grid
(xmin/xmax, ymax/ymin) and the pixel size, rows from the north; this script writes those numbers as a
GeoTIFF in EPSG:4326 without resampling, so every pixel is the sample's own value.

    python benchmarks/make_jacksboro_dem.py   # rewrites the file; the same bytes every time
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import rasterio
from matplotlib import cbook
from rasterio.transform import Affine

OUT = Path(__file__).resolve().parents[1] / "scenarios" / "dem" / "jacksboro_fault_dem.tif"


def main() -> None:
    dem = cbook.get_sample_data("jacksboro_fault_dem.npz")
    z = np.asarray(dem["elevation"], dtype=np.int16)
    west, north = float(dem["xmin"]), float(dem["ymin"])  # "ymin" holds the northern edge (rows from the north)
    dx, dy = float(dem["dx"]), float(dem["dy"])
    rows, cols = z.shape
    assert abs((float(dem["xmax"]) - west) / dx - cols) < 1e-6 and abs((north - float(dem["ymax"])) / dy - rows) < 1e-6
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with rasterio.open(
        OUT, "w", driver="GTiff", width=cols, height=rows, count=1, dtype="int16", crs="EPSG:4326",
        transform=Affine(dx, 0.0, west, 0.0, -dy, north), compress="deflate", predictor=2, nodata=-32768,
    ) as dst:  # fmt: skip
        dst.write(z, 1)
        dst.update_tags(
            SOURCE="matplotlib sample data jacksboro_fault_dem.npz (Jacksboro fault, Campbell County, Tennessee)",
            VERTICAL_DATUM="mean sea level (orthometric), metres",
        )
    print(f"{OUT}: {cols} x {rows} pixels, {z.min()}..{z.max()} m, {OUT.stat().st_size} bytes")


if __name__ == "__main__":
    main()
