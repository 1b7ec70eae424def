"""What the autopilot flies: the navigation items of a mission file, in the local frame.

The mission is interpreted the way ArduPlane does (see ../shared/notes/mavlink.md):
- item 0 is home and is never flown; frame 3 altitudes are relative to home's AMSL altitude, frame 0
  altitudes are AMSL;
- NAV_TAKEOFF is complete at once (the aircraft is released airborne at the start point);
- DO_CHANGE_SPEED (airspeed type, p2 > 0) sets the airspeed of the leg into the next NAV_WAYPOINT;
  it takes effect when the aircraft turns onto that leg;
- NAV_WAYPOINT p2 is the acceptance radius (0: `DEFAULT_RADIUS_M`);
- NAV_LOITER_UNLIM ends the mission: an unlimited loiter (radius p3, 0: `DEFAULT_LOITER_RADIUS_M`).
The *target* is the last NAV_WAYPOINT (the loiter's own position if there is none).

Missions with a hold (mission.build's layout since schedule version 2: takeoff, speed, NAV_LOITER_UNLIM
hold, release speed item, NAV_WAYPOINT at the route start S, route, end loiter) are flown from S: the
flight starts airborne at S (home, takeoff, hold and release are skipped), heading for the first route
waypoint. Their DO_CHANGE_SPEED values are EAS: the initial speed is the release item's EAS times
eas2tas at S's altitude, each leg's speed the EAS in force times eas2tas at the leg's mean altitude
(standard atmosphere, ΔT = 0; mission.atmosphere), as mission.route_timing schedules it; the end
loiter's radius is param3 · eas2tas² at its altitude (ArduPlane with NAVL1_LIM_BANK = 0).

Anything else (another command or frame, a mission without navigation items) makes the mission
unflyable: `RouteError`, which the simulation reports as a failed check.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from mission.atmosphere import eas2tas
from mission.geodesy import geodetic_to_local
from mission.items import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Mission,
)
from planner.scenario import Origin

DEFAULT_RADIUS_M = 50.0
DEFAULT_LOITER_RADIUS_M = 150.0


class RouteError(ValueError):
    """The mission cannot be flown by this autopilot (the message says which item and why)."""


@dataclass(frozen=True)
class Waypoint:
    """One navigation point in the local frame. `speed_mps` is the airspeed of the leg *into* it."""

    seq: int
    xyz_m: tuple[float, float, float]
    lla: tuple[float, float, float]  # lat_deg, lon_deg, alt_msl_m
    radius_m: float
    speed_mps: float


@dataclass(frozen=True)
class Route:
    """start (the release point, from home lat/lon and the takeoff altitude), waypoints in order
    (the last one is the target), then the loiter at the end."""

    start_xyz_m: tuple[float, float, float]
    start_lla: tuple[float, float, float]
    takeoff_seq: int
    initial_speed_mps: float
    waypoints: tuple[Waypoint, ...]
    loiter_xyz_m: tuple[float, float, float]
    loiter_radius_m: float
    loiter_seq: int

    @property
    def target(self) -> Waypoint:
        return self.waypoints[-1]

    @property
    def initial_heading_rad(self) -> float:
        """Course from the start to the first waypoint (0 = north, clockwise)."""
        dx = self.waypoints[0].xyz_m[0] - self.start_xyz_m[0]
        dy = self.waypoints[0].xyz_m[1] - self.start_xyz_m[1]
        return math.atan2(dx, dy) % (2 * math.pi)

    def planned_length_m(self) -> float:
        pts = [self.start_xyz_m] + [w.xyz_m for w in self.waypoints]
        return float(sum(math.dist(a, b) for a, b in itertools.pairwise(pts)))


def route_from_mission(mission: Mission, origin: Origin, default_speed_mps: float) -> Route:
    """Interpret a mission (see the module docstring). Raises RouteError if it cannot be flown."""
    items = mission.items
    if len(items) < 2:
        raise RouteError("mission has no items after home")
    home = items[0]
    home_amsl_m = mission.home_alt_amsl_m

    def amsl(it) -> float:
        if it.frame == FRAME_GLOBAL_RELATIVE_ALT:
            return it.alt_m + home_amsl_m
        if it.frame == FRAME_GLOBAL:
            return it.alt_m
        raise RouteError(f"item {it.seq}: altitude frame {it.frame} is not supported "
                         f"(allowed 0 AMSL, 3 relative)")

    def finite(it) -> None:
        vals = (it.param1, it.param2, it.param3, it.lat_deg, it.lon_deg, it.alt_m)
        if not all(math.isfinite(v) for v in vals):
            raise RouteError(f"item {it.seq}: parameters must be finite")

    start_lla = None
    takeoff_seq = 0
    pending_speed = None
    initial_speed = None
    nav: list[tuple[int, tuple[float, float, float], float, float]] = []
    loiter = None
    hold_seen = False  # a NAV_LOITER_UNLIM before any waypoint: the hold; the next waypoint is S
    route_start = None  # S (lat, lon, alt AMSL) of a mission with a hold
    for it in items[1:]:
        finite(it)
        if it.command == NAV_LOITER_UNLIM and not nav and route_start is None and not hold_seen:
            hold_seen, pending_speed = True, None  # the hold's own speed item is not part of the route
            continue
        if hold_seen and route_start is None:
            if it.command == DO_CHANGE_SPEED and int(it.param1) == 0 and it.param2 > 0:
                pending_speed = float(it.param2)
                continue
            if it.command == NAV_WAYPOINT:
                route_start = (it.lat_deg, it.lon_deg, amsl(it))
                eas = pending_speed if pending_speed is not None else default_speed_mps
                initial_speed = eas * float(eas2tas(route_start[2]))
                continue
        if loiter is not None:
            raise RouteError(f"item {it.seq}: command {it.command} after NAV_LOITER_UNLIM is never reached")
        if it.command == NAV_TAKEOFF:
            if start_lla is not None or nav:
                raise RouteError(f"item {it.seq}: NAV_TAKEOFF must come before every waypoint")
            start_lla = (home.lat_deg, home.lon_deg, amsl(it))
            takeoff_seq = it.seq
        elif it.command == DO_CHANGE_SPEED:
            if int(it.param1) == 0 and it.param2 > 0 and route_start is not None:
                eas = float(it.param2)
            elif int(it.param1) == 0 and it.param2 > 0:
                pending_speed = float(it.param2)
                if initial_speed is None and not nav:
                    initial_speed = pending_speed
        elif it.command == NAV_WAYPOINT and route_start is not None:
            # EAS in force (ArduPlane keeps it for later legs), as TAS at the leg's mean altitude.
            prev_alt = nav[-1][1][2] if nav else route_start[2]
            speed = eas * float(eas2tas(0.5 * (prev_alt + amsl(it))))
            nav.append((it.seq, (it.lat_deg, it.lon_deg, amsl(it)), float(it.param2) or DEFAULT_RADIUS_M, speed))
        elif it.command == NAV_WAYPOINT:
            speed = pending_speed if pending_speed is not None else (
                nav[-1][3] if nav else (initial_speed or default_speed_mps))
            radius = float(it.param2) if it.param2 > 0 else DEFAULT_RADIUS_M
            nav.append((it.seq, (it.lat_deg, it.lon_deg, amsl(it)), radius, speed))
            pending_speed = None
        elif it.command == NAV_LOITER_UNLIM:
            radius = abs(float(it.param3)) if it.param3 != 0 else DEFAULT_LOITER_RADIUS_M
            if route_start is not None:  # ArduPlane with NAVL1_LIM_BANK = 0 flies radius · EAS2TAS²
                radius *= float(eas2tas(amsl(it))) ** 2
            loiter = (it.seq, (it.lat_deg, it.lon_deg, amsl(it)), radius)
        else:
            raise RouteError(f"item {it.seq}: command {it.command} is not supported "
                             f"(allowed 16, 17, 22, 178)")
    if hold_seen and route_start is None:
        raise RouteError("the hold (NAV_LOITER_UNLIM) is not followed by a NAV_WAYPOINT at the route start")
    if route_start is not None:
        start_lla = route_start  # flown from S: home, takeoff, hold and release are not simulated
    if start_lla is None:
        # No takeoff item: released at home, at home's altitude.
        start_lla = (home.lat_deg, home.lon_deg, home_amsl_m)
    if not nav and loiter is None:
        raise RouteError("mission has no NAV_WAYPOINT or NAV_LOITER_UNLIM to fly to")
    if not nav:
        nav.append((loiter[0], loiter[1], DEFAULT_RADIUS_M, initial_speed or default_speed_mps))
    if loiter is None:
        loiter = (nav[-1][0], nav[-1][1], DEFAULT_LOITER_RADIUS_M)
    lla = np.array([start_lla] + [n[1] for n in nav] + [loiter[1]], dtype=float)
    xyz = geodetic_to_local(origin, lla)
    wps = tuple(
        Waypoint(seq=n[0], xyz_m=tuple(float(v) for v in xyz[i + 1]), lla=tuple(float(v) for v in n[1]),
                 radius_m=n[2], speed_mps=n[3])
        for i, n in enumerate(nav)
    )
    if math.dist(xyz[0][:2], xyz[1][:2]) < 1.0:
        raise RouteError(f"item {nav[0][0]}: the first waypoint lies on the start point (no heading)")
    return Route(
        start_xyz_m=tuple(float(v) for v in xyz[0]), start_lla=tuple(float(v) for v in start_lla),
        takeoff_seq=takeoff_seq, initial_speed_mps=initial_speed or wps[0].speed_mps, waypoints=wps,
        loiter_xyz_m=tuple(float(v) for v in xyz[-1]), loiter_radius_m=loiter[2], loiter_seq=loiter[0],
    )
