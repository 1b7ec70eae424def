"""The geofence of a UAV's `.plan`: the flight space as an inclusion polygon, the wind zones (with the
planner's margin) as exclusion circles, in QGroundControl's `geoFence` format (version 2: `polygons`
of {inclusion, polygon: [[lat, lon], ...], version 1} and `circles` of {inclusion, circle: {center:
[lat, lon], radius}, version 1}, as QGroundControl's GeoFenceController and QGCFencePolygon /
QGCFenceCircle save them). QGroundControl uploads it to the vehicle with the mission; ArduPlane acts on
it once FENCE_ENABLE is set (FENCE_TYPE 4: polygons and circles), which the `.parm` leaves to the operator.

Two choices, both because a fence is two-dimensional (a polygon or circle reaches from the ground to the
sky) while the planner's world is three-dimensional:

- The inclusion polygon is the flight space widened to hold every point of the mission: the holds and
  run-ins lie outside the flight space (before the route's start), and the end loiters may too. The
  rectangle is widened to the mission's items plus their loiter radius plus `FENCE_BUFFER_M`.
- A wind zone is a sphere; the planner may route over or under it. Its exclusion circle (radius +
  margins.wind_zone_m) is written only if it reaches into the inclusion polygon (one wholly outside
  excludes nothing) and this UAV's mission stays outside the circle horizontally;
  otherwise it is left out of this UAV's fence and a warning says so (that UAV's fence would be
  breached by its own planned route).

The polygon is traced in the local frame (a vertex at least every `_EDGE_STEP_M`) and converted with the
exact WGS84 conversion, so its edges follow the planner's rectangle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mission.items import NAV_LOITER_TIME, NAV_LOITER_TURNS, NAV_LOITER_UNLIM, Mission, MissionError
from planner.problem import segment_point_distance
from planner.world.geodesy import geodetic_to_local, local_to_geodetic
from planner.world.scenario import Scenario

FENCE_VERSION = 2
SHAPE_VERSION = 1
FENCE_BUFFER_M = 300.0  # how far the inclusion polygon stays outside every mission point (loiter included)
_EDGE_STEP_M = 2500.0
_LOITERS = (NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME)


@dataclass(frozen=True)
class FencePolygon:
    inclusion: bool
    vertices: tuple[tuple[float, float], ...]  # (lat_deg, lon_deg), not closed (QGroundControl's form)


@dataclass(frozen=True)
class FenceCircle:
    inclusion: bool
    lat_deg: float
    lon_deg: float
    radius_m: float


@dataclass(frozen=True)
class Fence:
    polygons: tuple[FencePolygon, ...] = ()
    circles: tuple[FenceCircle, ...] = ()


def _mission_circles_m(scenario: Scenario, mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Every positioned item of the mission in local (x, y), with the radius it flies around it (0 for a
    waypoint, |param3| for a loiter)."""
    items = [it for it in mission.items if it.lat_deg != 0.0 or it.lon_deg != 0.0]
    lla = np.array([[it.lat_deg, it.lon_deg, 0.0] for it in items])
    xy = geodetic_to_local(scenario.origin, lla)[:, :2]
    radius = np.array([abs(it.param3) if it.command in _LOITERS else 0.0 for it in items])
    return xy, radius


def build_fence(scenario: Scenario, mission: Mission, name: str) -> tuple[Fence, list[str]]:
    """The fence of one UAV's mission and the warnings for the wind zones left out of it."""
    xy, radius = _mission_circles_m(scenario, mission)
    sp = scenario.space
    reach = radius + FENCE_BUFFER_M
    x0 = min(0.0, float((xy[:, 0] - reach).min()))
    x1 = max(sp.x_max_m, float((xy[:, 0] + reach).max()))
    y0 = min(0.0, float((xy[:, 1] - reach).min()))
    y1 = max(sp.y_max_m, float((xy[:, 1] + reach).max()))
    nx = max(2, math.ceil((x1 - x0) / _EDGE_STEP_M) + 1)
    ny = max(2, math.ceil((y1 - y0) / _EDGE_STEP_M) + 1)
    xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    ring = np.concatenate(
        [
            np.column_stack([xs, np.full(nx, y0)])[:-1],
            np.column_stack([np.full(ny, x1), ys])[:-1],
            np.column_stack([xs[::-1], np.full(nx, y1)])[:-1],
            np.column_stack([np.full(ny, x0), ys[::-1]])[:-1],
        ]
    )
    lla = local_to_geodetic(scenario.origin, np.column_stack([ring, np.zeros(len(ring))]))
    # (a flight space reaching past a pole is clamped there: only a fuzzer asks for one)
    polygon = FencePolygon(True, tuple((round(float(np.clip(a, -90, 90)), 8), round(float(b), 8)) for a, b, _ in lla))

    circles, warnings = [], []
    legs_a, legs_b = xy[:-1], xy[1:]
    for k, w in enumerate(scenario.wind_zones):
        r = w.radius_m + scenario.margins.wind_zone_m
        centre = np.array([w.x_m, w.y_m])
        if np.hypot(max(x0 - w.x_m, 0.0, w.x_m - x1), max(y0 - w.y_m, 0.0, w.y_m - y1)) >= r:
            continue  # wholly outside the inclusion polygon: it excludes nothing the fence lets in
        to_legs = segment_point_distance(legs_a, legs_b, centre) if len(legs_a) else np.array([np.inf])
        to_loiters = np.linalg.norm(xy - centre, axis=1) - radius
        closest = min(float(to_legs.min()), float(to_loiters.min()))
        if closest < r:
            warnings.append(
                f"geofence: wind_zones[{k}] left out of {name}.plan: the mission passes {closest:.0f} m from its "
                f"centre, inside its {r:.0f} m circle (above or below the sphere); a fence circle has no height"
            )
            continue
        c = local_to_geodetic(scenario.origin, np.array([[w.x_m, w.y_m, w.z_m]]))[0]
        circles.append(FenceCircle(False, round(float(c[0]), 8), round(float(c[1]), 8), round(r, 2)))
    return Fence((polygon,), tuple(circles)), warnings


def fence_dict(fence: Fence) -> dict[str, Any]:
    """QGroundControl's `geoFence` object."""
    return {
        "circles": [
            {
                "circle": {"center": [c.lat_deg, c.lon_deg], "radius": c.radius_m},
                "inclusion": c.inclusion,
                "version": SHAPE_VERSION,
            }
            for c in fence.circles
        ],
        "polygons": [
            {"inclusion": p.inclusion, "polygon": [[a, b] for a, b in p.vertices], "version": SHAPE_VERSION}
            for p in fence.polygons
        ],
        "version": FENCE_VERSION,
    }


def parse_fence(obj: Any, source: str) -> Fence:
    """A `.plan`'s `geoFence` object back into a Fence; MissionError (one line) if it is not one."""

    def fail(key: str, why: str) -> MissionError:
        return MissionError(f"{source}: geoFence{key}: {why}")

    def number(v: Any, key: str, lo: float, hi: float) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or not lo <= v <= hi:
            raise fail(key, f"must be a number in [{lo:g}, {hi:g}], got {v!r}"[:160])
        return float(v)

    def boolean(v: Any, key: str) -> bool:
        if not isinstance(v, bool):
            raise fail(key, f"must be true or false, got {v!r}"[:160])
        return v

    def latlon(v: Any, key: str) -> tuple[float, float]:
        if not isinstance(v, list) or len(v) not in (2, 3):
            raise fail(key, "must be [lat, lon]")
        return number(v[0], f"{key}[0]", -90.0, 90.0), number(v[1], f"{key}[1]", -180.0, 180.0)

    if not isinstance(obj, dict):
        raise fail("", "must be an object")
    if obj.get("version") != FENCE_VERSION:
        raise fail(".version", f"must be {FENCE_VERSION}, got {obj.get('version')!r}"[:160])
    polygons, circles = [], []
    for key, out in (("polygons", polygons), ("circles", circles)):
        items = obj.get(key)
        if not isinstance(items, list):
            raise fail(f".{key}", "must be an array")
        for i, it in enumerate(items):
            at = f".{key}[{i}]"
            if not isinstance(it, dict):
                raise fail(at, "must be an object")
            if it.get("version") != SHAPE_VERSION:
                raise fail(f"{at}.version", f"must be {SHAPE_VERSION}")
            inclusion = boolean(it.get("inclusion"), f"{at}.inclusion")
            if key == "polygons":
                verts = it.get("polygon")
                if not isinstance(verts, list) or len(verts) < 3:
                    raise fail(f"{at}.polygon", "must hold at least 3 [lat, lon] vertices")
                out.append(FencePolygon(inclusion, tuple(latlon(v, f"{at}.polygon[{j}]") for j, v in enumerate(verts))))
            else:
                c = it.get("circle")
                if not isinstance(c, dict):
                    raise fail(f"{at}.circle", "must be an object {center, radius}")
                lat, lon = latlon(c.get("center"), f"{at}.circle.center")
                out.append(FenceCircle(inclusion, lat, lon, number(c.get("radius"), f"{at}.circle.radius", 0.0, 1e7)))
    return Fence(tuple(polygons), tuple(circles))
