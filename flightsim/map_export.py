"""The run on a map: `map.geojson` (QGIS, any GIS) and `map.kml` (Google Earth), written beside the replay.

Both hold the same features: the flight space (its outline on the ground), per UAV the planned route,
the flown track (when there is one; thinned to one point a second), its start and its target, and the
wind zones as circles at their centre's altitude (the sphere's widest cross-section) with the planner's
margin around them as a second circle.

Heights (the vertical datum differs between the two formats, by design of each):
- GeoJSON (RFC 7946, section 4): height above the WGS84 *ellipsoid* = AMSL + N, with N the scenario's
  `origin.geoid_undulation_m` (taken as constant over the flight space).
- KML (OGC 07-147r2, `altitudeMode absolute`): height above *mean sea level*, the AMSL altitudes of
  the mission files themselves. The flight space is drawn `clampToGround`.

Circles and outlines are traced in the local frame and converted point by point with the exact WGS84
conversion (planner.world.geodesy), so they are where the planner put them, not flat-earth approximations.
Coordinates are written with 7 decimals of a degree (1 cm) and heights with 2 decimals.
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from flightsim.plan_folder import FlownFolder
from planner.files.folder import PlanFolder
from planner.world.geodesy import local_to_geodetic

GEOJSON_NAME = "map.geojson"
KML_NAME = "map.kml"
_OUTLINE_STEP_M = 500.0  # the flight space's outline: a point at least every 500 m
_CIRCLE_POINTS = 72
_TRACK_STEP_S = 1.0


def _geo(folder: FlownFolder, xyz_m: np.ndarray) -> np.ndarray:
    """(n, 3) local -> (n, 3) [lon, lat, alt_amsl]."""
    lla = local_to_geodetic(folder.scenario.origin, np.asarray(xyz_m, dtype=float).reshape(-1, 3))
    return lla[:, [1, 0, 2]]


def _outline_m(folder: FlownFolder) -> np.ndarray:
    """The flight space's rectangle, counter-clockwise from the origin, closed, at z = 0."""
    sp = folder.scenario.space
    nx = max(2, int(np.ceil(sp.x_max_m / _OUTLINE_STEP_M)) + 1)
    ny = max(2, int(np.ceil(sp.y_max_m / _OUTLINE_STEP_M)) + 1)
    xs, ys = np.linspace(0.0, sp.x_max_m, nx), np.linspace(0.0, sp.y_max_m, ny)
    ring = np.concatenate(
        [
            np.column_stack([xs, np.zeros(nx)]),
            np.column_stack([np.full(ny, sp.x_max_m), ys])[1:],
            np.column_stack([xs[::-1], np.full(nx, sp.y_max_m)])[1:],
            np.column_stack([np.zeros(ny), ys[::-1]])[1:],
        ]
    )
    return np.column_stack([ring, np.zeros(len(ring))])


def circle_m(x_m: float, y_m: float, z_m: float, radius_m: float) -> np.ndarray:
    """A closed counter-clockwise ring of _CIRCLE_POINTS points around (x, y) at height z."""
    a = np.linspace(0.0, 2.0 * np.pi, _CIRCLE_POINTS + 1)
    a[-1] = 0.0  # closed exactly
    return np.column_stack([x_m + radius_m * np.cos(a), y_m + radius_m * np.sin(a), np.full(a.size, z_m)])


def _thinned_track(t_s: np.ndarray, xyz_m: np.ndarray) -> np.ndarray:
    keep = np.flatnonzero(np.diff(np.floor(t_s / _TRACK_STEP_S), prepend=-np.inf) > 0)
    if keep[-1] != len(t_s) - 1:
        keep = np.append(keep, len(t_s) - 1)
    return xyz_m[keep]


def features(folder: FlownFolder) -> list[dict]:
    """The map's features, each {kind, name, geometry: (type, local coordinates), properties}."""
    s = folder.scenario
    out = [
        {
            "kind": "flight_space",
            "name": "flight space",
            "geometry": ("Polygon", _outline_m(folder)),
            "properties": {"z_max_m": s.space.z_max_m, "base_altitude_msl_m": s.origin.base_altitude_msl_m},
        }
    ]
    for k, w in enumerate(s.wind_zones):
        props = {"radius_m": w.radius_m, "centre_alt_msl_m": w.z_m + s.origin.base_altitude_msl_m}
        out.append(
            {
                "kind": "wind_zone",
                "name": f"wind zone {k}",
                "geometry": ("Polygon", circle_m(w.x_m, w.y_m, w.z_m, w.radius_m)),
                "properties": props,
            }
        )
        out.append(
            {
                "kind": "wind_zone_margin",
                "name": f"wind zone {k} + margin",
                "geometry": ("Polygon", circle_m(w.x_m, w.y_m, w.z_m, w.radius_m + s.margins.wind_zone_m)),
                "properties": {**props, "margin_m": s.margins.wind_zone_m},
            }
        )
    for name, way in folder.waypoints_m.items():
        uav = next(u for u in s.uavs if u.name == name)
        out.append({"kind": "planned_route", "name": name, "geometry": ("LineString", way), "properties": {}})
        tr = folder.trajectories.get(name)
        if tr is not None and len(tr.t_s) >= 2:
            track = _thinned_track(tr.t_s, tr.xyz_m)
            out.append({"kind": "flown_track", "name": name, "geometry": ("LineString", track), "properties": {}})
        out.append({"kind": "start", "name": name, "geometry": ("Point", np.array([uav.start_m])), "properties": {}})
        out.append({"kind": "target", "name": name, "geometry": ("Point", np.array([uav.target_m])), "properties": {}})
    return out


def geojson_bytes(folder: FlownFolder) -> bytes:
    n_m = folder.scenario.origin.geoid_undulation_m
    feats = []
    for f in features(folder):
        kind, local = f["geometry"]
        geo = _geo(folder, local)
        geo[:, 2] += n_m  # AMSL -> height above the ellipsoid (RFC 7946)
        coords = [[round(float(a), 7), round(float(b), 7), round(float(c), 2)] for a, b, c in geo]
        geometry = {"Point": coords[0] if coords else None, "LineString": coords, "Polygon": [coords]}[kind]
        feats.append(
            {
                "type": "Feature",
                "geometry": {"type": kind, "coordinates": geometry},
                "properties": {"kind": f["kind"], "name": f["name"], **f["properties"]},
            }
        )
    doc = {
        "type": "FeatureCollection",
        "name": folder.scenario.name,
        "features": feats,
    }
    return (json.dumps(doc, indent=1, allow_nan=False) + "\n").encode("utf-8")


def _kml_colour(rgb: tuple[int, int, int], alpha: int = 255) -> str:
    r, g, b = rgb
    return f"{alpha:02x}{b:02x}{g:02x}{r:02x}"  # KML: aabbggrr


def kml_bytes(folder: FlownFolder) -> bytes:
    styles, marks = [], []
    names = folder.names
    for i, name in enumerate(names):
        c = folder.color(name)
        styles.append(
            f'<Style id="route{i}"><LineStyle><color>{_kml_colour(c)}</color><width>3</width></LineStyle></Style>'
            f'<Style id="track{i}"><LineStyle><color>{_kml_colour(c, 160)}</color><width>2</width></LineStyle></Style>'
        )
    styles.append(
        '<Style id="zone"><LineStyle><color>ffff5020</color><width>2</width></LineStyle>'
        "<PolyStyle><color>402050ff</color></PolyStyle></Style>"
        '<Style id="margin"><LineStyle><color>ffff5020</color><width>1</width></LineStyle><PolyStyle><fill>0</fill>'
        "</PolyStyle></Style>"
        '<Style id="space"><LineStyle><color>ff000000</color><width>2</width></LineStyle><PolyStyle><fill>0</fill>'
        "</PolyStyle></Style>"
    )
    for f in features(folder):
        kind, local = f["geometry"]
        geo = _geo(folder, local)
        text = " ".join(f"{a:.7f},{b:.7f},{c:.2f}" for a, b, c in geo)
        mode = "clampToGround" if f["kind"] == "flight_space" else "absolute"
        style = {
            "planned_route": "route",
            "flown_track": "track",
            "wind_zone": "zone",
            "wind_zone_margin": "margin",
            "flight_space": "space",
        }.get(f["kind"], "")
        if style in ("route", "track"):
            style += str(names.index(f["name"]))
        if kind == "Point":
            geom = f"<Point><altitudeMode>{mode}</altitudeMode><coordinates>{text}</coordinates></Point>"
        elif kind == "LineString":
            geom = f"<LineString><altitudeMode>{mode}</altitudeMode><coordinates>{text}</coordinates></LineString>"
        else:
            geom = (
                f"<Polygon><altitudeMode>{mode}</altitudeMode><outerBoundaryIs><LinearRing><coordinates>{text}"
                "</coordinates></LinearRing></outerBoundaryIs></Polygon>"
            )
        label = (
            f["name"] if f["kind"] in ("flight_space",) or f["kind"].startswith("wind") else f"{f['name']} {f['kind']}"
        )
        data = "".join(
            f'<Data name="{escape(k)}"><value>{escape(str(v))}</value></Data>'
            for k, v in {"kind": f["kind"], **f["properties"]}.items()
        )
        marks.append(
            f"<Placemark><name>{escape(label)}</name>"
            + (f"<styleUrl>#{style}</styleUrl>" if style else "")
            + f"<ExtendedData>{data}</ExtendedData>{geom}</Placemark>"
        )
    body = "\n".join(styles + marks)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
        f"<name>{escape(folder.scenario.name)}</name>\n{body}\n</Document></kml>\n"
    ).encode()


def write_map_exports(folder: FlownFolder) -> list[Path]:
    """Write map.geojson and map.kml into the folder (both or neither: one atomic batch)."""
    return PlanFolder(folder.out_dir).write(
        [(folder.out_dir / GEOJSON_NAME, geojson_bytes(folder)), (folder.out_dir / KML_NAME, kml_bytes(folder))]
    )
