"""Rerun replay of a plan folder: `write_replay(DIR)` writes `DIR/replay.rrd`.

The recording holds the static scene (terrain mesh, wind spheres, planned paths, start and target
markers), each UAV's flown trajectory on the `sim_time` timeline (a moving labelled marker with a
heading arrow and a trail of the last `TRAIL_S` seconds), time series (airspeed, altitude, height
above the terrain, the separation of every pair against the D and d thresholds) and a log of events
(waypoints reached, separation below its threshold, arrivals, failed flight checks). A default
blueprint puts the 3D view beside the plots and the events.

This is the only module that imports `rerun`. It also reads the plan folder for the figures
(`read_plan_folder`, `pair_separations`, `flight_events`), so both show the same numbers.

A plan folder holds `scenario.toml` and `plan.json` (required), and optionally `convergence.json`,
`<name>.trajectory.csv` per UAV and `flight.json`; whatever is missing is left out of the replay.

After a Monte Carlo (`cmpio fly --runs N`), `monte_carlo_tracks.parquet` holds every run's tracks
(flightsim/monte_carlo_tracks.py): `monte_carlo="all"` draws them faintly beside the nominal flight
(`world/monte_carlo/all/<UAV>`, one line per run, in the UAV's colour), a run number K draws run K
brightly with its own moving markers on the timeline (`world/monte_carlo/run_K`) as well, and "none"
leaves them out. Tracks of another plan than the flight's are left out with a warning.
Local frame: x east, y north, z above the scenario's base altitude, metres; times in seconds.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from flightsim.errors import FlightError
from flightsim.map_export import features
from flightsim.monte_carlo_tracks import TRACKS_NAME, MonteCarloTracks, read_tracks
from flightsim.plan_folder import (
    Event,
    FlownFolder,
    PairSeparation,
    flight_events,
    output_matches,
    pair_separations,
    read_plan_folder,
    uav_color,
)
from planner.files.folder import PlanFolder
from planner.files.plan_file import MAX_COORD_M
from planner.world.geodesy import local_to_geodetic
from planner.world.terrain import terrain_height_m

REPLAY_ENCODE_TIMEOUT_S = 120.0  # a 6-UAV replay encodes in well under a second

TIMELINE = "sim_time"
TRAIL_S = 60.0
TERRAIN_CELL_M = 100.0
THRESHOLD_COLORS = {"D": (255, 255, 255), "d": (160, 160, 160)}
ZONE_LABEL_COLOR = (150, 210, 255)  # the wind zones' labels: light blue text, readable on Rerun's dark label box


def _height_colors(z: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 colours for heights (n,): green lowlands, brown slopes, white peaks."""
    stops = np.array([0.0, 0.35, 0.7, 1.0])
    rgb = np.array([[60, 120, 60], [150, 150, 80], [130, 95, 60], [240, 240, 240]], dtype=float)
    span = float(z.max() - z.min()) or 1.0
    s = (z - z.min()) / span
    return np.column_stack([np.interp(s, stops, rgb[:, k]) for k in range(3)]).astype(np.uint8)


def _terrain_mesh(folder: FlownFolder) -> rr.Mesh3D:
    sp = folder.scenario.space
    xs = np.linspace(0.0, sp.x_max_m, int(np.ceil(sp.x_max_m / TERRAIN_CELL_M)) + 1)
    ys = np.linspace(0.0, sp.y_max_m, int(np.ceil(sp.y_max_m / TERRAIN_CELL_M)) + 1)
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    gz = terrain_height_m(folder.scenario.terrain, gx, gy)
    dzdy, dzdx = np.gradient(gz, ys, xs)
    normals = np.stack([-dzdx, -dzdy, np.ones_like(gz)], axis=-1).reshape(-1, 3)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    ny, nx = gz.shape
    idx = np.arange(ny * nx).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    tris = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return rr.Mesh3D(
        vertex_positions=np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]),
        triangle_indices=tris.astype(np.uint32),
        vertex_normals=normals,
        vertex_colors=_height_colors(gz.ravel()),
    )


def _quaternions_xyzw(cols: dict[str, np.ndarray]) -> np.ndarray:
    """(n, 4) body-to-local rotations from roll, pitch and yaw (heading from north, clockwise).

    The local frame is x east, y north, z up, the body frame x forward, y left, z up, so the
    rotation is Rz(90 deg - yaw) Ry(-pitch) Rx(roll)."""
    half_z = np.radians(90.0 - cols["yaw_deg"]) / 2
    half_y = -np.radians(cols["pitch_deg"]) / 2
    half_x = np.radians(cols["roll_deg"]) / 2
    cz, sz = np.cos(half_z), np.sin(half_z)
    cy, sy = np.cos(half_y), np.sin(half_y)
    cx, sx = np.cos(half_x), np.sin(half_x)
    w = cz * cy * cx + sz * sy * sx
    x = cz * cy * sx - sz * sy * cx
    y = cz * sy * cx + sz * cy * sx
    z = sz * cy * cx - cz * sy * sx
    return np.column_stack([x, y, z, w])


def _series_style(
    rec: rr.RecordingStream, entity: str, name: str, rgb: tuple[int, int, int], width: float = 2.0
) -> None:
    rec.log(entity, rr.SeriesLines(colors=[rgb], names=[name], widths=[width]), static=True)


def _send_series(rec: rr.RecordingStream, entity: str, t_s: np.ndarray, values: np.ndarray) -> None:
    rec.send_columns(
        entity, indexes=[rr.TimeColumn(TIMELINE, duration=t_s)], columns=rr.Scalars.columns(scalars=values)
    )


def _log_static_scene(rec: rr.RecordingStream, folder: FlownFolder) -> None:
    s = folder.scenario
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/terrain", _terrain_mesh(folder), static=True)
    if s.wind_zones:
        rec.log(
            "world/wind_zones",
            rr.Ellipsoids3D(
                centers=[w.centre_m for w in s.wind_zones],
                half_sizes=[[w.radius_m] * 3 for w in s.wind_zones],
                colors=[(70, 150, 255, 70)] * len(s.wind_zones),
                fill_mode="solid",
            ),
            static=True,
        )
        # The labels on points of their own above each sphere, in an opaque light colour: Rerun draws a
        # label's text in its object's colour, and the translucent sphere's colour gave dim grey text.
        rec.log(
            "world/wind_zones/labels",
            rr.Points3D(
                [np.add(w.centre_m, (0.0, 0.0, w.radius_m)) for w in s.wind_zones],
                colors=[ZONE_LABEL_COLOR] * len(s.wind_zones),
                radii=[-3.0],
                labels=[
                    f"wind zone {k + 1}: ({w.wind_east_mps:g}, {w.wind_north_mps:g}, {w.wind_up_mps:g}) m/s"
                    for k, w in enumerate(s.wind_zones)
                ],
                show_labels=True,
            ),
            static=True,
        )
    if not folder.plan.get("feasible", True):
        reasons = folder.plan.get("reasons") or ["plan.json gives no reason"]
        rec.log(
            "events/plan",
            rr.TextLog("INFEASIBLE PLAN, not for flight: " + "; ".join(reasons), level="ERROR"),
            static=True,
        )
    by_name = {u.name: u for u in s.uavs}
    for name, wps in folder.waypoints_m.items():
        rgb = folder.color(name)
        # The plan is drawn thin and translucent so the flown trail (opaque, thicker) stands out.
        rec.log(f"world/plan/{name}", rr.LineStrips3D([wps], colors=[(*rgb, 140)], radii=[-1.0]), static=True)
        rec.log(f"world/plan/{name}/waypoints", rr.Points3D(wps, colors=[(*rgb, 170)], radii=[-2.5]), static=True)
        u = by_name.get(name)
        ends = [u.start_m, u.target_m] if u is not None else [wps[0], wps[-1]]
        rec.log(
            f"world/plan/{name}/start_target",
            rr.Points3D(
                ends,
                colors=[rgb],
                radii=[-6.0],
                labels=[f"{name} start", f"{name} target"],
                show_labels=False,
            ),
            static=True,
        )


def _latlon(folder: FlownFolder, xyz_m: np.ndarray) -> np.ndarray:
    return local_to_geodetic(folder.scenario.origin, np.asarray(xyz_m, dtype=float).reshape(-1, 3))[:, :2]


MAP_STYLE = {
    "flight_space": ((20, 20, 20), 2.0),
    "wind_zone": ((40, 80, 255), 2.0),
    "wind_zone_margin": ((40, 80, 255), 1.0),
}


def _log_map(rec: rr.RecordingStream, folder: FlownFolder) -> None:
    """The map view's entities under /map, in latitude and longitude: the same features as map.geojson
    (flightsim.map_export), the flown tracks faint, and each UAV's position over time."""
    for f in features(folder):
        kind, local = f["geometry"]
        path = f"map/{f['kind']}/{f['name'].replace(' ', '_').replace('+', 'and')}"
        if f["kind"] in MAP_STYLE:
            rgb, width = MAP_STYLE[f["kind"]]
        else:
            rgb, width = folder.color(f["name"]), 3.0
        latlon = _latlon(folder, local)
        if kind == "Point":
            rec.log(path, rr.GeoPoints(lat_lon=latlon, colors=[rgb], radii=[-6.0]), static=True)
        elif f["kind"] == "flown_track":
            rec.log(path, rr.GeoLineStrings(lat_lon=[latlon], colors=[(*rgb, 150)], radii=[-1.5]), static=True)
        else:
            rec.log(path, rr.GeoLineStrings(lat_lon=[latlon], colors=[rgb], radii=[-width]), static=True)
    for name, tr in folder.trajectories.items():
        rec.send_columns(
            f"map/uavs/{name}",
            indexes=[rr.TimeColumn(TIMELINE, duration=tr.t_s)],
            columns=rr.GeoPoints.columns(positions=_latlon(folder, tr.xyz_m)),
        )
        rec.log(f"map/uavs/{name}", rr.GeoPoints.from_fields(colors=[folder.color(name)], radii=[-7.0]), static=True)


def map_zoom(folder: FlownFolder, width_px: float = 400.0) -> float:
    """The web-map zoom level at which the flight space (with a fifth around it) spans `width_px`: at zoom
    z a pixel covers 156 543 m * cos(latitude) / 2^z (the spherical Web Mercator tiles). In Rerun 0.41's
    map view the space then fills about 300 logical pixels of the default layout (looked at in a
    screenshot of the viewer on a 1600 x 900 window)."""
    sp = folder.scenario.space
    span = 1.2 * max(sp.x_max_m, sp.y_max_m)
    return float(
        np.clip(np.log2(156_543.03 * np.cos(np.radians(folder.scenario.origin.lat_deg)) * width_px / span), 1, 18)
    )


def _log_flights(rec: rr.RecordingStream, folder: FlownFolder) -> None:
    for name, tr in folder.trajectories.items():
        rgb = folder.color(name)
        time = [rr.TimeColumn(TIMELINE, duration=tr.t_s)]
        xyz = tr.xyz_m
        rec.send_columns(
            f"world/uavs/{name}",
            indexes=time,
            columns=rr.Transform3D.columns(translation=xyz, quaternion=_quaternions_xyzw(tr.cols)),
        )
        rec.log(
            f"world/uavs/{name}/marker",
            rr.Points3D([[0.0, 0.0, 0.0]], colors=[rgb], radii=[-7.0], labels=[name], show_labels=True),
            static=True,
        )
        rec.log(
            f"world/uavs/{name}/heading",
            rr.Arrows3D(vectors=[[600.0, 0.0, 0.0]], colors=[rgb], radii=[-2.0]),
            static=True,
        )
        rec.send_columns(f"world/trails/{name}", indexes=time, columns=rr.Points3D.columns(positions=xyz))
        rec.log(f"world/trails/{name}", rr.Points3D.from_fields(colors=[rgb], radii=[-2.5]), static=True)
        for key, col in (
            ("airspeed", "airspeed_mps"),
            ("altitude", "alt_msl_m"),
            ("height_above_terrain", "height_above_terrain_m"),
        ):
            _series_style(rec, f"plots/{key}/{name}", name, rgb)
            _send_series(rec, f"plots/{key}/{name}", tr.t_s, tr.cols[col])
    if folder.trajectories:
        t0 = min(float(tr.t_s[0]) for tr in folder.trajectories.values())
        t1 = max(float(tr.t_s[-1]) for tr in folder.trajectories.values())
        clearance = folder.scenario.flight.min_clearance_m
        _series_style(
            rec,
            "plots/height_above_terrain/min_clearance",
            f"min clearance {clearance:g} m",
            (255, 255, 255),
            1.0,
        )
        _send_series(
            rec,
            "plots/height_above_terrain/min_clearance",
            np.array([t0, t1]),
            np.array([clearance, clearance]),
        )


def _log_separation(rec: rr.RecordingStream, folder: FlownFolder, separations: list[PairSeparation]) -> None:
    if not separations:
        return
    for k, sep in enumerate(separations):
        rgb = uav_color(len(folder.names) + k)
        _series_style(rec, f"plots/separation/{sep.label}", sep.label, rgb)
        _send_series(rec, f"plots/separation/{sep.label}", sep.t_s, sep.distance_m)
    c = folder.scenario.cooperation
    t0 = min(float(s.t_s[0]) for s in separations)
    t1 = max(float(s.t_s[-1]) for s in separations)
    t_switch = min(max(folder.phase_switch_s, t0), t1)
    for symbol, value, span in (
        ("D", c.early_separation_m, (t0, t_switch)),
        ("d", c.late_separation_m, (t_switch, t1)),
    ):
        entity = f"plots/separation/{symbol}_threshold"
        phase = "early" if symbol == "D" else "late"
        _series_style(rec, entity, f"{symbol} = {value:g} m ({phase} phase)", THRESHOLD_COLORS[symbol], 1.5)
        _send_series(rec, entity, np.array(span), np.array([value, value]))


def _log_events(rec: rr.RecordingStream, events: list[Event]) -> None:
    if not events:
        return
    rec.send_columns(
        "events",
        indexes=[rr.TimeColumn(TIMELINE, duration=[e.t_s for e in events])],
        columns=rr.TextLog.columns(text=[e.text for e in events], level=[e.level for e in events]),
    )


def _blueprint(folder: FlownFolder, separations: list[PairSeparation]) -> rrb.Blueprint:
    full_range = rrb.TimeAxis(
        view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    )
    trail = rrb.VisibleTimeRanges(
        timeline=TIMELINE,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-TRAIL_S),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )
    sp = folder.scenario.space
    centre = np.array([sp.x_max_m / 2, 0.42 * sp.y_max_m, 0.0])
    view3d = rrb.Spatial3DView(
        origin="/world",
        name="Terrain, wind zones, plans and flights"
        + ("" if folder.plan.get("feasible", True) else " - INFEASIBLE PLAN"),
        overrides={f"/world/trails/{name}": trail for name in folder.trajectories},
        eye_controls=rrb.EyeControls3D(
            position=centre + np.array([0.42, -0.8, 0.62]) * sp.x_max_m,
            look_target=centre,
            eye_up=[0.0, 0.0, 1.0],
        ),
    )
    legend = rrb.PlotLegend(corner="RightTop")
    plots = []
    if separations:
        plots.append(
            rrb.TimeSeriesView(
                origin="/plots/separation",
                name="Separation (m)",
                axis_x=full_range,
                # Rerun's plots are linear: to 10 km the D and d lines sat on the axis. The view opens on
                # 0 to 4 D, where the thresholds and the close approaches are; zoom out for the rest.
                axis_y=rrb.ScalarAxis(range=(0.0, 4.0 * folder.scenario.cooperation.early_separation_m)),
                plot_legend=legend,
            )
        )
    if folder.trajectories:
        plots += [
            rrb.TimeSeriesView(origin=f"/plots/{key}", name=title, axis_x=full_range, plot_legend=legend)
            for key, title in (
                ("airspeed", "Airspeed (m/s)"),
                ("altitude", "Altitude MSL (m)"),
                ("height_above_terrain", "Height above terrain (m)"),
            )
        ]
    kind = rrb.encodings.TextLogColumnKind
    events = rrb.TextLogView(
        origin="/events",
        name="Events",
        columns=rrb.archetypes.TextLogColumns(
            timeline_columns=[rrb.encodings.TimelineColumn(TIMELINE)],
            text_log_columns=[
                rrb.encodings.TextLogColumn(kind.EntityPath, visible=False),
                rrb.encodings.TextLogColumn(kind.LogLevel),
                rrb.encodings.TextLogColumn(kind.Body),
            ],
        ),
    )
    map_view = rrb.MapView(origin="/map", name="Map (latitude, longitude)", zoom=map_zoom(folder))
    # The events go under the 3D view and the map, where their sentences have room; the plots share the
    # right column.
    left = rrb.Vertical(rrb.Horizontal(view3d, map_view, column_shares=[3, 2]), events, row_shares=[3, 1])
    layout = rrb.Horizontal(left, rrb.Vertical(*plots), column_shares=[3, 2]) if plots else left
    return rrb.Blueprint(
        layout,
        rrb.TimePanel(timeline=TIMELINE, playback_speed=10.0, state="collapsed"),
        collapse_panels=True,
    )


MC_ALL_ALPHA = 45  # faint enough that 200 runs read as a band, the nominal trail on top of it


def _monte_carlo_tracks(folder: FlownFolder, monte_carlo: str | int, warn) -> MonteCarloTracks | None:
    """The folder's Monte Carlo tracks to draw, or None; FlightError for a run asked for but not there."""
    path = folder.out_dir / TRACKS_NAME
    if monte_carlo == "none":
        return None
    if not path.exists() and not path.is_symlink():
        if monte_carlo != "all":
            raise FlightError(
                f"{path}: no such file; --monte-carlo {monte_carlo} needs a Monte Carlo flight (cmpio fly DIR --runs N)"
            )
        return None
    flown_from = (folder.flight or {}).get("plan_sha256") if folder.stale_flight is None else None
    tracks = read_tracks(path, MAX_COORD_M)
    if (
        not flown_from
        or tracks.plan_sha256 != flown_from
        or not output_matches(folder.out_dir, folder.flight, TRACKS_NAME, "trajectory")
    ):
        why = (
            f"{path}: not of the flight in flight.json (another plan, a later single flight, or an "
            "interrupted write): left out; `cmpio fly DIR --runs N` replaces it"
        )
        if monte_carlo != "all":
            raise FlightError(why)
        warn(why)
        return None
    if monte_carlo != "all" and monte_carlo not in tracks.runs:
        have = sorted(tracks.runs)
        raise FlightError(
            f"--monte-carlo {monte_carlo}: no such run in {path}; allowed 0..{have[-1] if have else 0} or all or none"
        )
    return tracks


def _log_monte_carlo(
    rec: rr.RecordingStream, folder: FlownFolder, tracks: MonteCarloTracks, chosen: int | None
) -> None:
    for name in folder.names:
        rgb = folder.color(name)
        strips = [runs[name].xyz_m for k, runs in sorted(tracks.runs.items()) if k != 0 and name in runs]
        if strips:
            rec.log(
                f"world/monte_carlo/all/{name}",
                rr.LineStrips3D(strips, colors=[(*rgb, MC_ALL_ALPHA)], radii=[-0.75]),
                static=True,
            )
    if chosen is None:
        return
    for name, tr in tracks.runs[chosen].items():
        rgb = folder.color(name) if name in folder.names else (255, 255, 255)
        entity = f"world/monte_carlo/run_{chosen}/{name}"
        rec.log(
            entity,
            rr.LineStrips3D(
                [tr.xyz_m], colors=[(*rgb, 220)], radii=[-1.5], labels=[f"{name} run {chosen}"], show_labels=False
            ),
            static=True,
        )
        rec.send_columns(
            f"{entity}/position",
            indexes=[rr.TimeColumn(TIMELINE, duration=tr.t_s)],
            columns=rr.Points3D.columns(positions=tr.xyz_m),
        )
        rec.log(f"{entity}/position", rr.Points3D.from_fields(colors=[rgb], radii=[-5.0]), static=True)


def write_replay(plan_dir: Path | FlownFolder, monte_carlo: str | int = "all", warn=None) -> Path:
    """Write `plan_dir/replay.rrd` (atomically) and return its path. `plan_dir`: the folder, or the
    FlownFolder already read from it. `monte_carlo`: "all", "none" or a run number (see the module
    docstring); `warn` gets one-line warnings (default: ignored).

    Raises FlightError (one line) when the folder holds no readable plan, or when Rerun logging is
    switched off in the environment (the file would be empty)."""
    folder = plan_dir if isinstance(plan_dir, FlownFolder) else read_plan_folder(Path(plan_dir))
    mc_tracks = _monte_carlo_tracks(folder, monte_carlo, warn or (lambda _text: None))
    if os.environ.get("RERUN", "").strip().lower() in {"0", "off", "false", "no"}:
        raise FlightError(
            f"RERUN={os.environ['RERUN']} in the environment disables Rerun logging; unset it "
            f"to write {folder.out_dir / 'replay.rrd'}"
        )
    separations = pair_separations(folder)
    events = flight_events(folder, separations)
    out = folder.out_dir / "replay.rrd"
    plan = folder.plan
    rec_id = "-".join(
        str(plan.get(k, d)) for k, d in (("scenario", folder.scenario.name), ("algorithm", "plan"), ("seed", 0))
    )
    # The recording is encoded in memory (a few MB) and written by our own atomic writer: Rerun's file
    # sink once hung for good in flush() on a full disk; an in-memory stream has no I/O to hang on, and
    # a full disk is then an OSError naming replay.rrd, with no temporary file left.
    rec = rr.RecordingStream("cmpio", recording_id=rec_id, send_properties=False)
    stream = rec.binary_stream()
    try:
        rec.send_blueprint(_blueprint(folder, separations), make_active=False, make_default=True)
        _log_static_scene(rec, folder)
        _log_flights(rec, folder)
        _log_map(rec, folder)
        if mc_tracks is not None:
            _log_monte_carlo(rec, folder, mc_tracks, None if monte_carlo == "all" else int(monte_carlo))
        _log_separation(rec, folder, separations)
        _log_events(rec, events)
        rec.disconnect()  # ends the stream: its footer
        data = stream.read(flush=True, flush_timeout_sec=REPLAY_ENCODE_TIMEOUT_S)
    finally:
        rec.disconnect()
    if not data:
        raise FlightError(
            f"{out}: Rerun did not finish encoding the replay within {REPLAY_ENCODE_TIMEOUT_S:g} s; nothing was written"
        )
    try:
        PlanFolder(out.parent, FlightError).write_one(out, data)
    except OSError as err:
        raise FlightError(f"{out}: cannot write ({err.strerror})") from None
    return out
