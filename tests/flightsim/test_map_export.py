"""map.geojson and map.kml (flightsim/map_export.py), opened as a GIS opens them: GDAL's GeoJSON and
KML readers through pyogrio, geometries through shapely. Coordinates are checked against the exact
WGS84 conversion of the folder's own local positions, heights against each format's datum."""

from __future__ import annotations

import shutil

import numpy as np
import pyogrio
import pytest
import shapely

from flightsim.map_export import GEOJSON_NAME, KML_NAME, write_map_exports
from flightsim.plan_folder import read_plan_folder
from planner.world.geodesy import local_to_geodetic
from tests.flightsim.replay_fixtures import plan_folder_fixture, plan_only_folder_fixture  # noqa: F401

KINDS_PER_UAV = ("planned_route", "flown_track", "start", "target")


def _read(path):
    meta, _fids, geometry, fields = pyogrio.raw.read(path)
    columns = dict(zip(meta["fields"], fields, strict=True))
    return shapely.from_wkb(geometry), columns


@pytest.fixture(name="written")
def _written(plan_folder, tmp_path):
    folder = shutil.copytree(plan_folder, tmp_path / "run")
    return read_plan_folder(folder), write_map_exports(read_plan_folder(folder))


def test_both_files_open_in_gdal_with_every_feature(written):
    folder, paths = written
    assert [p.name for p in paths] == [GEOJSON_NAME, KML_NAME]
    n_zones = len(folder.scenario.wind_zones)
    expected = 1 + 2 * n_zones + len(KINDS_PER_UAV) * len(folder.names)
    for path in paths:
        geoms, cols = _read(path)
        assert len(geoms) == expected
        kinds = list(cols["kind"])
        assert kinds.count("flight_space") == 1 and kinds.count("wind_zone") == n_zones
        for kind in KINDS_PER_UAV:
            assert kinds.count(kind) == len(folder.names)
        types = {k: g.geom_type for k, g in zip(kinds, geoms, strict=True)}
        assert types["planned_route"] == "LineString" and types["wind_zone"] == "Polygon"
        assert types["target"] == "Point" and types["flight_space"] == "Polygon"


def test_coordinates_and_heights_follow_each_formats_datum(written):
    folder, paths = written
    s = folder.scenario
    n_m = s.origin.geoid_undulation_m
    name = folder.names[0]
    way = folder.waypoints_m[name]
    lla = local_to_geodetic(s.origin, way)
    # GeoJSON: ellipsoidal heights, the feature's name; KML: AMSL, GDAL's "Name" is the placemark's label
    for path, offset, key, label in ((paths[0], n_m, "name", name), (paths[1], 0.0, "Name", f"{name} planned_route")):
        geoms, cols = _read(path)
        route = next(
            g for g, k, n in zip(geoms, cols["kind"], cols[key], strict=True) if k == "planned_route" and n == label
        )
        c = np.asarray(route.coords)
        np.testing.assert_allclose(c[:, 0], lla[:, 1], atol=1e-7)
        np.testing.assert_allclose(c[:, 1], lla[:, 0], atol=1e-7)
        np.testing.assert_allclose(c[:, 2], lla[:, 2] + offset, atol=0.006)


def test_wind_zone_circles_have_their_radius_on_the_ground(written):
    folder, paths = written
    w = folder.scenario.wind_zones[0]
    geoms, cols = _read(paths[0])
    zone = next(g for g, k in zip(geoms, cols["kind"], strict=True) if k == "wind_zone")
    ring = np.asarray(zone.exterior.coords)
    from pyproj import Geod

    centre = local_to_geodetic(folder.scenario.origin, np.array([[w.x_m, w.y_m, w.z_m]]))[0]
    _, _, dist = Geod(ellps="WGS84").inv(
        np.full(len(ring), centre[1]), np.full(len(ring), centre[0]), ring[:, 0], ring[:, 1]
    )
    # local x, y are measured at the base altitude h0 (planner.world.geodesy): on the ellipsoid the same angle
    # spans R / (R + h0) of it (0.63 m less for 1000 m at 4000 m); the plane's own (d/R)^2 is sub-millimetre
    h0 = folder.scenario.origin.base_altitude_msl_m
    np.testing.assert_allclose(dist, w.radius_m * 6.371e6 / (6.371e6 + h0), rtol=2e-5)
    assert zone.exterior.is_ccw  # RFC 7946: exterior rings counter-clockwise


def test_plan_only_folder_has_no_tracks(plan_only_folder, tmp_path):
    folder = read_plan_folder(shutil.copytree(plan_only_folder, tmp_path / "p"))
    _geoms, cols = _read(write_map_exports(folder)[0])
    assert "flown_track" not in set(cols["kind"]) and "planned_route" in set(cols["kind"])
