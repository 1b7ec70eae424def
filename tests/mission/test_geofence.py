"""The `.plan` geofence (mission/geofence.py): it round-trips through the reader, holds every point the
mission flies (holds and run-ins outside the flight space included), and excludes only wind zones the
UAV's own mission stays clear of; a zone it passes over is left out with a warning."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely

from mission.export import export_missions
from mission.geofence import FENCE_BUFFER_M, fence_dict, parse_fence
from mission.items import MissionError
from mission.qgc_plan import parse_plan_fence
from mission.reader import read_mission, read_schedule
from planner.world.geodesy import geodetic_to_local
from tests.mission.plans import PAPER_TOML, dogleg_paths, paper, write_plan_dir


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    scenario = paper()
    folder = write_plan_dir(tmp_path_factory.mktemp("fence") / "run", PAPER_TOML, dogleg_paths(scenario))
    export_missions(folder)
    return scenario, folder


def _local(scenario, latlon):
    lla = np.array([[a, b, 0.0] for a, b in latlon])
    return geodetic_to_local(scenario.origin, lla)[:, :2]


def test_fence_round_trips_through_json(exported):
    scenario, folder = exported
    for u in scenario.uavs:
        path = folder / f"{u.name}.plan"
        fence = parse_plan_fence(path.read_bytes(), path)
        assert parse_fence(json.loads(json.dumps(fence_dict(fence))), "x") == fence


def test_inclusion_polygon_holds_the_flight_space_and_every_mission_point(exported):
    scenario, folder = exported
    sp = scenario.space
    for u in scenario.uavs:
        path = folder / f"{u.name}.plan"
        (polygon,) = parse_plan_fence(path.read_bytes(), path).polygons
        ring = shapely.Polygon(_local(scenario, polygon.vertices))
        corners = [(0, 0), (sp.x_max_m, 0), (sp.x_max_m, sp.y_max_m), (0, sp.y_max_m)]
        assert ring.buffer(1.0).contains(shapely.Polygon(corners))
        items = [it for it in read_mission(path).items if it.lat_deg or it.lon_deg]
        xy = _local(scenario, [(it.lat_deg, it.lon_deg) for it in items])
        outside_space = (xy[:, 0] < 0) | (xy[:, 1] < 0) | (xy[:, 0] > sp.x_max_m) | (xy[:, 1] > sp.y_max_m)
        assert outside_space.any()  # the holds lie before the starts, outside the flight space
        for (x, y), it in zip(xy, items, strict=True):
            reach = abs(it.param3) if it.command in (17, 18, 19) else 0.0
            assert ring.exterior.distance(shapely.Point(x, y)) >= reach + FENCE_BUFFER_M - 1.0
            assert ring.contains(shapely.Point(x, y))


def test_exclusion_circles_are_zones_the_mission_stays_clear_of(exported):
    scenario, folder = exported
    for u in scenario.uavs:
        path = folder / f"{u.name}.plan"
        fence = parse_plan_fence(path.read_bytes(), path)
        warned = [w for w in read_schedule(folder / f"{u.name}.schedule.json")["warnings"] if w.startswith("geofence")]
        assert len(fence.circles) + len(warned) == len(scenario.wind_zones)
        items = [it for it in read_mission(path).items if it.lat_deg or it.lon_deg]
        track = shapely.LineString(_local(scenario, [(it.lat_deg, it.lon_deg) for it in items]))
        for c in fence.circles:
            (centre,) = _local(scenario, [(c.lat_deg, c.lon_deg)])
            w = min(scenario.wind_zones, key=lambda z, p=centre: np.hypot(z.x_m - p[0], z.y_m - p[1]))
            assert c.radius_m == pytest.approx(w.radius_m + scenario.margins.wind_zone_m)
            assert track.distance(shapely.Point(*centre)) >= c.radius_m


def test_a_zone_the_route_passes_over_is_left_out_with_a_warning(tmp_path):
    scenario = paper()
    paths = dogleg_paths(scenario)
    w = scenario.wind_zones[0]
    # UAV1's middle point right over the zone's centre (the sphere lies below: the planner may do that)
    mid = len(paths["UAV1"]) // 2
    paths["UAV1"][mid] = [w.x_m, w.y_m, min(w.z_m + w.radius_m + 200.0, scenario.uavs[0].profile.ceiling_m - 1)]
    folder = write_plan_dir(tmp_path / "run", PAPER_TOML, paths, mode="independent", scenario=scenario)
    export_missions(folder)
    fence = parse_plan_fence((folder / "UAV1.plan").read_bytes(), "UAV1.plan")
    assert len(fence.circles) == len(scenario.wind_zones) - 1
    warnings = read_schedule(folder / "UAV1.schedule.json")["warnings"]
    assert any(x.startswith("geofence: wind_zones[0] left out of UAV1.plan: the mission passes 0 m") for x in warnings)


@pytest.mark.parametrize(
    ("fence", "message"),
    [
        ({"version": 1, "circles": [], "polygons": []}, r"geoFence\.version: must be 2"),
        ({"version": 2, "circles": [], "polygons": [{"inclusion": True, "polygon": [[0, 0]], "version": 1}]},
         r"geoFence\.polygons\[0\]\.polygon: must hold at least 3"),
        ({"version": 2, "polygons": [], "circles": [{"inclusion": "no", "circle": {}, "version": 1}]},
         r"geoFence\.circles\[0\]\.inclusion: must be true or false"),
        ({"version": 2, "polygons": [], "circles": [{"inclusion": False, "circle": {"center": [95, 0], "radius": 5},
                                                     "version": 1}]}, r"circle\.center\[0\]: must be a number in"),
    ],
)  # fmt: skip
def test_bad_fences_are_one_line_errors(fence, message):
    with pytest.raises(MissionError, match=message) as err:
        parse_fence(fence, "u.plan")
    assert str(err.value).startswith("u.plan: geoFence") and "\n" not in str(err.value)


def test_a_zone_outside_the_fence_is_not_written(exported):
    """A wind zone far outside the flight space (one beyond the pole came out of the scenario fuzzer, and its
    circle's centre had no valid latitude) excludes nothing the fence lets in: it is left out, silently."""
    import dataclasses

    from mission.geofence import build_fence

    scenario, folder = exported
    far = dataclasses.replace(scenario.wind_zones[0], x_m=-5.0e6, y_m=-1.0e7)
    with_far = dataclasses.replace(scenario, wind_zones=(*scenario.wind_zones, far))
    mission = read_mission(folder / "UAV1.waypoints")
    fence, warnings = build_fence(with_far, mission, "UAV1")
    same, same_warnings = build_fence(scenario, mission, "UAV1")
    assert fence == same and warnings == same_warnings
