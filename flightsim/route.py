"""What the autopilot flies: the navigation items of a mission file, in the local frame, read as
ArduPlane reads them (ArduPlane commands_logic.cpp, AP_Mission).

- Item 0 is home and is never flown; frame 3 altitudes are relative to home's AMSL altitude, frame 0
  altitudes are AMSL.
- DO_CHANGE_SPEED (airspeed type, p2 > 0) sets the commanded *equivalent* airspeed (ArduPlane's
  AIRSPEED_CRUISE / new_airspeed_cm are EAS; TECS multiplies by EAS2TAS). It runs when the mission
  reaches it, i.e. right after the NAV item before it completes, so it is the speed of the leg into
  the next NAV_WAYPOINT and stays in force after it.
- NAV_WAYPOINT p2 is the acceptance radius (0: ArduPlane's default from WP_RADIUS and the turn angle,
  see flightsim/switching.py).
- NAV_LOITER_UNLIM: a loiter of radius |p3| (0: WP_LOITER_RAD), negative = counter-clockwise, flown at
  |p3| · eas2tas² (ArduPlane AP_L1_Control.cpp `loiter_radius` with NAVL1_LIM_BANK = 0), evaluated at
  the loiter's altitude. The flown radius is fixed per loiter here (the loiter is level).

Two layouts:
- **hold** (mission.build since schedule version 2): takeoff, speed, NAV_LOITER_UNLIM = the hold,
  DO_CHANGE_SPEED = the release item, NAV_WAYPOINT at the route start S, the route, the end loiter.
  The flight starts airborne on the hold circle (the takeoff is not simulated); the ground station
  jumps to the release item (flightsim/groundstation/release.py), then S and the route are flown.
- **plain** (no loiter before the first waypoint; tests and hand-written missions): the flight starts
  airborne at the takeoff item's altitude over home, heading for the first waypoint, at t = 0.
The *target* is the last NAV_WAYPOINT; the last NAV_LOITER_UNLIM is the end loiter (a loiter of
WP_LOITER_RAD at the target if there is none).

Anything else (another command or frame, a mission without waypoints) makes the mission unflyable:
`RouteError`, which the simulation reports as a failed check.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from mission.items import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_TERRAIN_ALT,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Mission,
)
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import Origin

DEFAULT_LOITER_RADIUS_M = 150.0  # used only when neither the item nor the .parm gives one


class RouteError(ValueError):
    """The mission cannot be flown by this autopilot (the message says which item and why)."""


@dataclass(frozen=True)
class Waypoint:
    """One NAV_WAYPOINT in the local frame. `eas_mps` is the commanded EAS of the leg *into* it."""

    seq: int
    xyz_m: tuple[float, float, float]
    lla: tuple[float, float, float]  # lat_deg, lon_deg, alt_msl_m
    acceptance_m: float  # param2 as written; 0 = ArduPlane's default rule
    eas_mps: float


@dataclass(frozen=True)
class Loiter:
    """A NAV_LOITER_UNLIM: centre, the radius flown (written · eas2tas² at its altitude), direction."""

    seq: int
    xyz_m: tuple[float, float, float]
    radius_m: float
    direction: int  # +1 clockwise, -1 counter-clockwise
    eas_mps: float  # the EAS in force when it starts


@dataclass(frozen=True)
class Route:
    """`start_*`: where a plain mission starts (over home at the takeoff altitude); `hold` and
    `release_seq` are set for the hold layout (then `waypoints[0]` is the route start S)."""

    start_xyz_m: tuple[float, float, float]
    start_lla: tuple[float, float, float]
    initial_eas_mps: float
    hold: Loiter | None
    release_seq: int | None
    waypoints: tuple[Waypoint, ...]
    end_loiter: Loiter

    @property
    def target(self) -> Waypoint:
        return self.waypoints[-1]

    @property
    def initial_heading_rad(self) -> float:
        """Course from the plain start to the first waypoint (0 = north, clockwise)."""
        dx = self.waypoints[0].xyz_m[0] - self.start_xyz_m[0]
        dy = self.waypoints[0].xyz_m[1] - self.start_xyz_m[1]
        return math.atan2(dx, dy) % (2 * math.pi)

    def planned_length_m(self) -> float:
        pts = [self.start_xyz_m] + [w.xyz_m for w in self.waypoints]
        return float(sum(math.dist(a, b) for a, b in itertools.pairwise(pts)))


def route_from_mission(
    mission: Mission,
    origin: Origin,
    default_eas_mps: float,
    temperature_offset_k: float = 0.0,
    default_loiter_radius_m: float = DEFAULT_LOITER_RADIUS_M,
) -> Route:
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
        if it.frame == FRAME_GLOBAL_TERRAIN_ALT:
            raise RouteError(
                f"item {it.seq}: altitude frame 10 (above terrain): the vehicle follows its own terrain data "
                "between such items, which cmpio's simulators do not model; fly the missions written with "
                "--alt-frame amsl or relative (same route), and load the terrain-frame files into the vehicle"
            )
        raise RouteError(f"item {it.seq}: altitude frame {it.frame} is not supported (allowed 0 AMSL, 3 relative)")

    def loiter(it, eas: float) -> tuple:
        written = abs(float(it.param3)) if it.param3 != 0 else default_loiter_radius_m
        alt = amsl(it)
        radius = written * float(eas2tas(alt, temperature_offset_k)) ** 2
        return (it.seq, (it.lat_deg, it.lon_deg, alt), radius, -1 if it.param3 < 0 else 1, eas)

    start_lla = None
    eas = default_eas_mps  # the EAS in force (AIRSPEED_CRUISE until a speed item runs)
    initial_eas = None
    nav: list[tuple] = []  # (seq, lla, acceptance, eas)
    hold = None
    release_seq = None
    end = None
    for it in items[1:]:
        vals = (it.param1, it.param2, it.param3, it.lat_deg, it.lon_deg, it.alt_m)
        if not all(math.isfinite(v) for v in vals):
            raise RouteError(f"item {it.seq}: parameters must be finite")
        if end is not None:
            raise RouteError(f"item {it.seq}: command {it.command} after the end loiter is never reached")
        if it.command == NAV_TAKEOFF:
            if start_lla is not None or nav or hold is not None:
                raise RouteError(f"item {it.seq}: NAV_TAKEOFF must come before every navigation item")
            start_lla = (home.lat_deg, home.lon_deg, amsl(it))
        elif it.command == DO_CHANGE_SPEED:
            if int(it.param1) == 0 and it.param2 > 0:
                eas = float(it.param2)
                if hold is not None and release_seq is None and not nav:
                    release_seq = it.seq  # the first speed item after the hold: where the GCS jumps to
        elif it.command == NAV_WAYPOINT:
            if initial_eas is None:
                initial_eas = eas
            nav.append((it.seq, (it.lat_deg, it.lon_deg, amsl(it)), max(float(it.param2), 0.0), eas))
        elif it.command == NAV_LOITER_UNLIM:
            if not nav and hold is None:
                hold = loiter(it, eas)
            elif not nav:
                raise RouteError(f"item {it.seq}: a second loiter before the route start is never left")
            else:
                end = loiter(it, eas)
        else:
            raise RouteError(f"item {it.seq}: command {it.command} is not supported (allowed 16, 17, 22, 178)")
    if not nav:
        raise RouteError("mission has no NAV_WAYPOINT to fly to")
    if hold is not None and release_seq is None:
        release_seq = nav[0][0]  # no release speed item: the GCS jumps straight to S
    if start_lla is None:
        start_lla = (home.lat_deg, home.lon_deg, home_amsl_m)  # no takeoff item: over home, at its altitude
    if end is None:
        last = nav[-1]
        end = (
            last[0],
            last[1],
            default_loiter_radius_m * float(eas2tas(last[1][2], temperature_offset_k)) ** 2,
            1,
            last[3],
        )
    pts = [start_lla] + [n[1] for n in nav] + [end[1]] + ([hold[1]] if hold else [])
    xyz = geodetic_to_local(origin, np.array(pts, dtype=float))
    wps = tuple(
        Waypoint(
            seq=n[0],
            xyz_m=tuple(float(v) for v in xyz[i + 1]),
            lla=tuple(float(v) for v in n[1]),
            acceptance_m=n[2],
            eas_mps=n[3],
        )
        for i, n in enumerate(nav)
    )
    if hold is None and math.dist(xyz[0][:2], xyz[1][:2]) < 1.0:
        raise RouteError(f"item {nav[0][0]}: the first waypoint lies on the start point (no heading)")

    def as_loiter(spec: tuple, p: np.ndarray) -> Loiter:
        return Loiter(
            seq=spec[0], xyz_m=tuple(float(v) for v in p), radius_m=spec[2], direction=spec[3], eas_mps=spec[4]
        )

    return Route(
        start_xyz_m=tuple(float(v) for v in xyz[0]),
        start_lla=tuple(float(v) for v in start_lla),
        initial_eas_mps=initial_eas if hold is None else hold[4],
        hold=None if hold is None else as_loiter(hold, xyz[-1]),
        release_seq=release_seq,
        waypoints=wps,
        end_loiter=as_loiter(end, xyz[len(nav) + 1]),
    )
