"""Check a mission before anything is written: a mission that fails here is never written.

Checks (each failure is one `MissionError` line naming the file, the item seq and the field):
finite numbers, lat/lon in range, home first (seq 0, NAV_WAYPOINT, frame 0), sequence numbers
0..n-1, a takeoff before the first NAV_WAYPOINT, airspeeds of DO_CHANGE_SPEED within the profile's
[min_mps, max_mps] (ArduPlane silently ignores one outside its limits), acceptance and pass-by radii in
[0, 255 m] (ArduPlane's one-byte limit), known frames, and every altitude under the profile's ceiling
(ceiling_m is above the base altitude, like every local z).
"""

from __future__ import annotations

import math

from mission.items import (
    ARDUPLANE_MAX_RADIUS_M,
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_MISSION,
    NAV_COMMANDS,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
    WPL_FIELDS,
    Mission,
    MissionError,
)
from planner.scenario import Profile

_ALT_TOLERANCE_M = 1e-3  # the files round altitudes to 1e-6 m; allow for that and the geodesy


def validate_mission(mission: Mission, profile: Profile, base_altitude_msl_m: float, source: str) -> None:
    """Raise MissionError for the first problem found; `source` names the file the mission is for."""

    def fail(seq: int, field: str, why: str) -> MissionError:
        return MissionError(f"{source}: item {seq}: {field}: {why}")

    items = mission.items
    if not items:
        raise MissionError(f"{source}: mission has no items; home at seq 0 expected")
    if not math.isfinite(mission.home_alt_amsl_m):
        raise MissionError(f"{source}: home altitude is {mission.home_alt_amsl_m!r}; must be finite")
    for i, it in enumerate(items):
        for name in WPL_FIELDS:
            val = getattr(it, name)
            if not math.isfinite(val):
                raise fail(i, name, f"{val!r} is not a finite number")
        if it.seq != i:
            raise fail(i, "seq", f"expected {i}, got {it.seq}")
        if not -90.0 <= it.lat_deg <= 90.0:
            raise fail(i, "lat_deg", f"{it.lat_deg:g} is out of range; allowed [-90, 90]")
        if not -180.0 <= it.lon_deg <= 180.0:
            raise fail(i, "lon_deg", f"{it.lon_deg:g} is out of range; allowed [-180, 180]")
        if it.frame not in (FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT):
            raise fail(i, "frame", f"{it.frame} is not supported; allowed 0 (AMSL), 2 (mission), 3 (relative)")

    home = items[0]
    if home.command != NAV_WAYPOINT or home.frame != FRAME_GLOBAL:
        raise fail(
            0,
            "command/frame",
            f"home must be NAV_WAYPOINT ({NAV_WAYPOINT}) in frame 0 (AMSL), "
            f"got command {home.command} frame {home.frame}",
        )
    if abs(home.alt_m - mission.home_alt_amsl_m) > _ALT_TOLERANCE_M:
        raise fail(
            0,
            "alt_m",
            f"home altitude {home.alt_m:g} differs from the mission's home altitude {mission.home_alt_amsl_m:g}",
        )
    nav = [it for it in items[1:] if it.command in NAV_COMMANDS]
    if not nav or nav[0].command != NAV_TAKEOFF:
        seq = nav[0].seq if nav else 1
        raise fail(seq, "command", f"the first navigation item after home must be NAV_TAKEOFF ({NAV_TAKEOFF})")
    if not any(it.command == NAV_WAYPOINT for it in nav):
        raise MissionError(f"{source}: mission has no NAV_WAYPOINT after the takeoff")

    ceiling_amsl = base_altitude_msl_m + profile.ceiling_m
    for it in items[1:]:
        if it.command == DO_CHANGE_SPEED:
            if it.param1 != SPEED_TYPE_AIRSPEED:
                raise fail(it.seq, "param1", f"speed type {it.param1:g}; cmpio writes airspeeds (0) only")
            if not profile.min_mps <= it.param2 <= profile.max_mps:
                raise fail(
                    it.seq,
                    "param2",
                    f"airspeed {it.param2:g} m/s is outside profile "
                    f"{profile.name!r}'s [min_mps, max_mps] = [{profile.min_mps:g}, {profile.max_mps:g}]",
                )
            continue
        if it.command == NAV_WAYPOINT:
            for name in ("param2", "param3"):
                r = getattr(it, name)
                if not 0.0 <= r <= ARDUPLANE_MAX_RADIUS_M:
                    raise fail(
                        it.seq,
                        name,
                        f"radius {r:g} m is out of range; allowed [0, {ARDUPLANE_MAX_RADIUS_M:g}]",
                    )
        if it.frame == FRAME_MISSION:
            continue
        amsl = it.alt_m + (mission.home_alt_amsl_m if it.frame == FRAME_GLOBAL_RELATIVE_ALT else 0.0)
        if amsl > ceiling_amsl + _ALT_TOLERANCE_M:
            raise fail(
                it.seq,
                "alt_m",
                f"{amsl - base_altitude_msl_m:.1f} m above the base altitude is above "
                f"the ceiling of profile {profile.name!r}; allowed up to {profile.ceiling_m:g} m",
            )
