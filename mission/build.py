"""Turn one UAV's route (EAS items, radii), its hold and its end loiter into a MAVLink mission.

Item layout (docs/model.md, "Item layout"):

    seq 0   home: NAV_WAYPOINT, frame 0 (AMSL), under the route start S (x, y), altitude = terrain there
            (AMSL): where a real aircraft is launched from; current = 1 (Mission Planner's way)
    seq 1   NAV_TAKEOFF to the hold altitude (S's z, or higher where the way to the hold needs it: see
            mission.hold), pitch param1 = 15 deg. ArduPlane ignores its
            lat/lon (written as home's): it climbs along the runway heading at full throttle, then flies
            direct to the next navigation item.
    seq 2   DO_CHANGE_SPEED: the first leg's TAS as EAS at the hold altitude (the speed in the hold)
    seq 3   NAV_LOITER_UNLIM at the hold centre H, the hold altitude: the hold. param3 = the radius written so
            that ArduPlane (NAVL1_LIM_BANK = 0 scales it by EAS2TAS²) flies the intended R_h:
            round(R_h / eas2tas(h)²); negative = counter-clockwise. It never completes by itself.
    seq 4   DO_CHANGE_SPEED = the first leg's EAS: the release item. The ground station releases the
            UAV with MISSION_SET_CURRENT 4 when it crosses the gate G heading along the first leg.
    seq 5   NAV_WAYPOINT at S (acceptance 20 m): the run-in G -> S; the route clock starts at S (t = 0)
    then    for each planned waypoint after S (interior ones and the target):
              DO_CHANGE_SPEED (EAS, frame 2) immediately before it when the leg's rounded EAS differs
              from the one in force (ArduPlane runs it when the leg into the waypoint starts), then
              NAV_WAYPOINT, param2 = acceptance radius in whole metres (target: 20 m)
    last    NAV_LOITER_UNLIM at the end-loiter centre (tangent to the last leg at the target), at its
            level; param3 as for the hold. ArduPlane switches to RTL only after the last item, which an
            unlimited loiter never completes.

Altitudes are relative to home (frame 3) by default, AMSL (frame 0) with alt_frame="amsl", or above the
terrain (frame 10, MAV_FRAME_GLOBAL_TERRAIN_ALT) with alt_frame="terrain": the planned AMSL altitude
minus the scenario's terrain (its DEM) under each item; the takeoff then climbs to the hold's altitude in
frame 3. The vehicle reads frame 10 against its own terrain data, and flies the legs between such items
following the terrain (see docs/model.md, Frames); neither of cmpio's simulators does.
Numbers are rounded to what the `.waypoints` writer prints (lat/lon 8 decimals, the rest 6), so a
mission read back from either file equals the one built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mission.circles import Circle
from mission.items import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_TERRAIN_ALT,
    FRAME_MISSION,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
    Mission,
    MissionItem,
)
from mission.route_timing import TARGET_ACCEPTANCE_RADIUS_M, RouteTiming
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import local_to_geodetic
from planner.world.scenario import Origin, Terrain
from planner.world.terrain import terrain_height_m

ALT_FRAMES = {"relative": FRAME_GLOBAL_RELATIVE_ALT, "amsl": FRAME_GLOBAL, "terrain": FRAME_GLOBAL_TERRAIN_ALT}
TAKEOFF_PITCH_DEG = 15.0
ROUTE_START_RADIUS_M = TARGET_ACCEPTANCE_RADIUS_M  # S: a straight pass, the smallest radius
LATLON_DECIMALS = 8
OTHER_DECIMALS = 6
HOLD_SEQ = 3
RELEASE_SEQ = 4
ROUTE_START_SEQ = 5


@dataclass(frozen=True)
class BuiltMission:
    mission: Mission
    route: RouteTiming
    waypoint_seq: tuple[int, ...]  # (n_wp,) mission seq of each route point (S: ROUTE_START_SEQ)
    hold_seq: int
    release_seq: int
    hold_eas_mps: float
    hold_radius_written_m: int  # magnitude of param3
    loiter_seq: int
    loiter_radius_written_m: int
    home_lla: tuple[float, float, float]  # lat_deg, lon_deg, alt_amsl_m

    @property
    def acceptance_m(self) -> tuple[float, ...]:
        return tuple(float(r) for r in self.route.acceptance_m)


def written_loiter_radius_m(radius_m: float, alt_amsl_m: float, temperature_offset_k: float) -> int:
    """The NAV_LOITER_UNLIM radius that makes ArduPlane (NAVL1_LIM_BANK = 0) fly `radius_m`."""
    return round(radius_m / float(eas2tas(alt_amsl_m, temperature_offset_k)) ** 2)


def build_mission(
    origin: Origin,
    terrain: Terrain,
    route: RouteTiming,
    hold: Circle,
    hold_eas_mps: float,
    end_loiter: Circle,
    temperature_offset_k: float = 0.0,
    alt_frame: str = "relative",
) -> BuiltMission:
    """The mission items of the layout above (module docstring)."""
    p = route.waypoints_m
    frame = ALT_FRAMES[alt_frame]
    base = origin.base_altitude_msl_m
    ground_m = float(terrain_height_m(terrain, p[:1, 0], p[:1, 1])[0])
    home_amsl = round(base + ground_m, OTHER_DECIMALS)
    points = np.vstack([p, [hold.centre_m, end_loiter.centre_m]])
    lla = local_to_geodetic(origin, points)
    lat = np.round(lla[:, 0], LATLON_DECIMALS)
    lon = np.round(lla[:, 1], LATLON_DECIMALS)
    if frame == FRAME_GLOBAL_RELATIVE_ALT:
        alt = np.round(lla[:, 2] - home_amsl, OTHER_DECIMALS)
    elif frame == FRAME_GLOBAL_TERRAIN_ALT:  # above the scenario's terrain (the DEM) under each point
        alt = np.round(lla[:, 2] - base - terrain_height_m(terrain, points[:, 0], points[:, 1]), OTHER_DECIMALS)
    else:
        alt = np.round(lla[:, 2], OTHER_DECIMALS)
    i_hold, i_end = len(p), len(p) + 1

    items: list[MissionItem] = []

    def add(current: int, frm: int, cmd: int, p1: float, p2: float, p3: float, i: int | None = None) -> int:
        la, lo, al = (0.0, 0.0, 0.0) if i is None else (lat[i], lon[i], alt[i])
        items.append(MissionItem(len(items), current, frm, cmd, float(p1), float(p2), float(p3), 0.0,
                                 float(la), float(lo), float(al), 1))  # fmt: skip
        return len(items) - 1

    def speed(eas: float) -> None:
        add(0, FRAME_MISSION, DO_CHANGE_SPEED, SPEED_TYPE_AIRSPEED, round(eas, OTHER_DECIMALS), -1)

    def signed(radius: int, c: Circle) -> int:
        return radius if c.direction == "cw" else -radius

    items.append(MissionItem(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, float(lat[0]), float(lon[0]),
                             home_amsl, 1))  # fmt: skip
    takeoff_alt = alt[i_hold]  # the hold altitude (S's, or higher where the way to the hold needs it)
    takeoff_frame = frame
    if frame == FRAME_GLOBAL_TERRAIN_ALT:  # the climb-out is to the hold's altitude, not its height above ground
        takeoff_frame, takeoff_alt = FRAME_GLOBAL_RELATIVE_ALT, round(float(lla[i_hold, 2]) - home_amsl, OTHER_DECIMALS)
    items.append(MissionItem(1, 0, takeoff_frame, NAV_TAKEOFF, TAKEOFF_PITCH_DEG, 0.0, 0.0, 0.0, float(lat[0]),
                             float(lon[0]), float(takeoff_alt), 1))  # fmt: skip
    speed(hold_eas_mps)
    hold_written = written_loiter_radius_m(hold.radius_m, base + hold.centre_m[2], temperature_offset_k)
    hold_seq = add(0, frame, NAV_LOITER_UNLIM, 0, 0, signed(hold_written, hold), i_hold)
    release_seq = len(items)
    speed(float(route.eas_mps[0]))
    seqs = [add(0, frame, NAV_WAYPOINT, 0, ROUTE_START_RADIUS_M, 0, 0)]
    in_force = float(route.eas_mps[0])
    for k in range(1, len(p)):
        eas = float(route.eas_mps[k - 1])
        if eas != in_force:
            speed(eas)
            in_force = eas
        seqs.append(add(0, frame, NAV_WAYPOINT, 0, float(route.acceptance_m[k]), 0, k))
    end_written = written_loiter_radius_m(end_loiter.radius_m, base + end_loiter.centre_m[2], temperature_offset_k)
    loiter_seq = add(0, frame, NAV_LOITER_UNLIM, 0, 0, signed(end_written, end_loiter), i_end)
    assert (hold_seq, release_seq, seqs[0]) == (HOLD_SEQ, RELEASE_SEQ, ROUTE_START_SEQ)
    return BuiltMission(
        mission=Mission(items=tuple(items), home_alt_amsl_m=home_amsl),
        route=route,
        waypoint_seq=tuple(seqs),
        hold_seq=hold_seq,
        release_seq=release_seq,
        hold_eas_mps=round(hold_eas_mps, OTHER_DECIMALS),
        hold_radius_written_m=hold_written,
        loiter_seq=loiter_seq,
        loiter_radius_written_m=end_written,
        home_lla=(float(lat[0]), float(lon[0]), home_amsl),
    )
