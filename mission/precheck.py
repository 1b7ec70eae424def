"""Check a mission before anything is written: a mission that fails here is never written.

Checks (each failure is one `MissionError` line naming the file, the item seq and the field):
finite numbers, lat/lon in range, home first (seq 0, NAV_WAYPOINT, frame 0), sequence numbers
0..n-1, a takeoff before the first NAV_WAYPOINT, airspeeds (EAS) of DO_CHANGE_SPEED within the `.parm`'s
[AIRSPEED_MIN, AIRSPEED_MAX] (ArduPlane silently ignores one outside), acceptance and pass-by radii in
[0, 255 m] (ArduPlane's one-byte limit) and the acceptance radius in whole metres (ArduPlane truncates
it), loiter radii whole metres with 1 <= |radius| <= 65535 (uint16), known frames, and every altitude
under the profile's ceiling (ceiling_m is above the base altitude, like every local z).
`validate_start_time` refuses a common start time that is not an ISO-8601 UTC time in the future.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from datetime import UTC, datetime

from mission.items import (
    ARDUPLANE_MAX_RADIUS_M,
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_TERRAIN_ALT,
    FRAME_MISSION,
    NAV_COMMANDS,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
    WPL_FIELDS,
    Mission,
    MissionError,
)
from planner.world.scenario import Profile

_ALT_TOLERANCE_M = 1e-3  # the files round altitudes to 1e-6 m; allow for that and the geodesy
MAX_LOITER_RADIUS_M = 65535.0  # ArduPlane stores the loiter radius as uint16 metres


def validate_mission(
    mission: Mission,
    profile: Profile,
    base_altitude_msl_m: float,
    source: str,
    airspeed_range_mps: tuple[float, float],
    ground_amsl_m: Callable[[float, float], float] | None = None,
) -> None:
    """Raise MissionError for the first problem found; `source` names the file the mission is for;
    `airspeed_range_mps` is the `.parm`'s [AIRSPEED_MIN, AIRSPEED_MAX] (EAS); `ground_amsl_m(lat, lon)`
    is the terrain's altitude, the reference of frame-10 altitudes (without it frame 10 is refused)."""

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
        frames = (FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT)
        if it.frame not in frames and not (it.frame == FRAME_GLOBAL_TERRAIN_ALT and ground_amsl_m is not None):
            raise fail(i, "frame", f"{it.frame} is not supported; allowed 0 (AMSL), 2 (mission), 3 (relative)"
                       + (", 10 (terrain)" if ground_amsl_m is not None else ""))  # fmt: skip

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
            lo, hi = airspeed_range_mps
            if not lo <= it.param2 <= hi:
                raise fail(
                    it.seq,
                    "param2",
                    f"airspeed {it.param2:g} m/s (EAS) is outside the vehicle's [AIRSPEED_MIN, AIRSPEED_MAX] = "
                    f"[{lo:g}, {hi:g}]; ArduPlane would ignore it",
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
            if not float(it.param2).is_integer():
                raise fail(it.seq, "param2", f"acceptance radius {it.param2:g} m must be whole metres "
                           "(ArduPlane truncates it)")  # fmt: skip
        if it.command == NAV_LOITER_UNLIM:
            r = abs(it.param3)
            if not (r.is_integer() and 1.0 <= r <= MAX_LOITER_RADIUS_M):
                raise fail(it.seq, "param3", f"loiter radius {it.param3:g} m must be whole metres with "
                           f"1 <= |radius| <= {MAX_LOITER_RADIUS_M:g}")  # fmt: skip
        if it.frame == FRAME_MISSION:
            continue
        if it.frame == FRAME_GLOBAL_TERRAIN_ALT:
            amsl = it.alt_m + ground_amsl_m(it.lat_deg, it.lon_deg)
        else:
            amsl = it.alt_m + (mission.home_alt_amsl_m if it.frame == FRAME_GLOBAL_RELATIVE_ALT else 0.0)
        if amsl > ceiling_amsl + _ALT_TOLERANCE_M:
            raise fail(
                it.seq,
                "alt_m",
                f"{amsl - base_altitude_msl_m:.1f} m above the base altitude is above "
                f"the ceiling of profile {profile.name!r}; allowed up to {profile.ceiling_m:g} m",
            )


def validate_start_time(text: str, now: datetime | None = None) -> str:
    """The common route start as 'YYYY-MM-DDTHH:MM:SS[.ffffff]Z' (UTC); refuses a time that is not
    ISO 8601 with a UTC offset, or that is not after `now` (default: the clock)."""
    try:
        t = datetime.fromisoformat(text)
    except (TypeError, ValueError):
        raise MissionError(
            f"--start-time: {text!r} is not an ISO-8601 time; allowed e.g. 2030-05-01T06:30:00Z"
        ) from None
    if t.tzinfo is None:
        raise MissionError(f"--start-time: {text!r} has no time zone; give it in UTC, e.g. 2030-05-01T06:30:00Z")
    t = t.astimezone(UTC)
    now = now or datetime.now(UTC)
    if t <= now:
        raise MissionError(
            f"--start-time: {text!r} must be in the future (it is {(now - t).total_seconds():.0f} s before "
            f"now, {now.strftime('%Y-%m-%dT%H:%M:%SZ')})"
        )
    return t.isoformat().replace("+00:00", "Z")
