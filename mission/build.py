"""Turn one UAV's planned polyline and its leg airspeeds into a MAVLink mission.

Item layout (see MODEL.md):

    seq 0   home: NAV_WAYPOINT, frame 0 (AMSL), at the start's lat/lon, altitude = terrain under the
            start (AMSL): where a real aircraft is launched from; current = 1 (Mission Planner's way)
    seq 1   NAV_TAKEOFF to the start altitude (pitch param1 = 15 deg), at the start's lat/lon
    then    for each planned waypoint after the start (interior ones and the target):
              DO_CHANGE_SPEED (airspeed, frame 2) immediately before it when its leg's speed differs
              from the previous leg's (always before the first waypoint), then
              NAV_WAYPOINT with param2 = acceptance radius (the fly-by switch distance)
    last    NAV_LOITER_UNLIM at the target, param3 = loiter radius (clockwise)

Altitudes are relative to home (frame 3) by default or AMSL (frame 0) with alt_frame="amsl".
Numbers are rounded to what the `.waypoints` writer prints (lat/lon 8 decimals, the rest 6), so a
mission read back from either file equals the one built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.geodesy import local_to_geodetic
from mission.items import (
    ARDUPLANE_MAX_RADIUS_M,
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
    Mission,
    MissionItem,
)
from mission.timing import FlownPath, fly_by_path, turn_radius_m
from planner.scenario import Origin, Profile, Terrain
from planner.terrain import terrain_height_m

ALT_FRAMES = {"relative": FRAME_GLOBAL_RELATIVE_ALT, "amsl": FRAME_GLOBAL}
# Acceptance radius floor: below ~20 m GPS noise and navigation latency (0.4 s at 50 m/s) dominate.
# ArduPlane also completes a waypoint when it crosses the line through it perpendicular to the track,
# so a small radius never makes the aircraft miss a waypoint.
MIN_ACCEPTANCE_RADIUS_M = 20.0
# The target is reached (the planned arrival) when the aircraft enters this circle around it.
TARGET_ACCEPTANCE_RADIUS_M = MIN_ACCEPTANCE_RADIUS_M
TAKEOFF_PITCH_DEG = 15.0
# The loiter at the target is flown at a radius 25 % above the minimum turn radius, i.e. below the
# maximum bank, so the autopilot keeps a margin for gusts.
LOITER_RADIUS_FACTOR = 1.25
LATLON_DECIMALS = 8
OTHER_DECIMALS = 6


@dataclass(frozen=True)
class BuiltMission:
    mission: Mission
    path: FlownPath  # timing of the polyline at the mission's speeds
    waypoint_seq: tuple[int, ...]  # (n_wp,) mission seq of each polyline point (start: the takeoff item)
    acceptance_m: tuple[float, ...]  # (n_wp,) param2 written for each polyline point (start: 0)
    loiter_radius_m: float
    home_lla: tuple[float, float, float]  # lat_deg, lon_deg, alt_amsl_m


def acceptance_radius_m(switch_m: float) -> float:
    """The fly-by switch distance clamped to [MIN_ACCEPTANCE_RADIUS_M, 255 m] (ArduPlane's cap)."""
    return round(min(max(switch_m, MIN_ACCEPTANCE_RADIUS_M), ARDUPLANE_MAX_RADIUS_M), OTHER_DECIMALS)


def build_mission(
    origin: Origin,
    terrain: Terrain,
    profile: Profile,
    waypoints_m: np.ndarray,
    speeds_mps: np.ndarray,
    alt_frame: str = "relative",
) -> BuiltMission:
    """waypoints_m: (n_wp, 3) local, start first, target last; speeds_mps: (n_wp - 1,) leg airspeeds."""
    p = np.asarray(waypoints_m, dtype=float)
    v = np.asarray(speeds_mps, dtype=float)
    frame = ALT_FRAMES[alt_frame]
    path = fly_by_path(p, v, profile.max_bank_deg, TARGET_ACCEPTANCE_RADIUS_M, ARDUPLANE_MAX_RADIUS_M)

    ground_m = float(terrain_height_m(terrain, p[:1, 0], p[:1, 1])[0])
    home_amsl = round(origin.base_altitude_msl_m + ground_m, OTHER_DECIMALS)
    lla = local_to_geodetic(origin, p)
    lat = np.round(lla[:, 0], LATLON_DECIMALS)
    lon = np.round(lla[:, 1], LATLON_DECIMALS)
    alt_amsl = lla[:, 2]
    alt = np.round(alt_amsl - home_amsl if frame == FRAME_GLOBAL_RELATIVE_ALT else alt_amsl, OTHER_DECIMALS)

    items: list[MissionItem] = []

    def add(
        current: int,
        frm: int,
        cmd: int,
        p1: float,
        p2: float,
        p3: float,
        p4: float,
        la: float,
        lo: float,
        al: float,
    ) -> int:
        items.append(
            MissionItem(
                len(items),
                current,
                frm,
                cmd,
                float(p1),
                float(p2),
                float(p3),
                float(p4),
                float(la),
                float(lo),
                float(al),
                1,
            )
        )
        return len(items) - 1

    add(1, FRAME_GLOBAL, NAV_WAYPOINT, 0, 0, 0, 0, lat[0], lon[0], home_amsl)
    seqs = [add(0, frame, NAV_TAKEOFF, TAKEOFF_PITCH_DEG, 0, 0, 0, lat[0], lon[0], alt[0])]
    acceptance = [0.0]
    for k in range(1, len(p)):
        speed = round(float(v[k - 1]), OTHER_DECIMALS)
        if k == 1 or speed != round(float(v[k - 2]), OTHER_DECIMALS):
            add(0, FRAME_MISSION, DO_CHANGE_SPEED, SPEED_TYPE_AIRSPEED, speed, -1, 0, 0, 0, 0)
        radius = acceptance_radius_m(float(path.fly_by_switch_m[k]))
        if k == len(p) - 1:
            radius = TARGET_ACCEPTANCE_RADIUS_M
        acceptance.append(radius)
        seqs.append(add(0, frame, NAV_WAYPOINT, 0, radius, 0, 0, lat[k], lon[k], alt[k]))
    loiter = float(math.ceil(LOITER_RADIUS_FACTOR * float(turn_radius_m(v[-1], profile.max_bank_deg))))
    add(0, frame, NAV_LOITER_UNLIM, 0, 0, loiter, 0, lat[-1], lon[-1], alt[-1])
    return BuiltMission(
        mission=Mission(items=tuple(items), home_alt_amsl_m=home_amsl),
        path=path,
        waypoint_seq=tuple(seqs),
        acceptance_m=tuple(acceptance),
        loiter_radius_m=loiter,
        home_lla=(float(lat[0]), float(lon[0]), home_amsl),
    )
