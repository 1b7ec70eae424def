"""MAVLink mission items as plain immutable values (the 12 columns of a QGC WPL 110 line)."""

from __future__ import annotations

from dataclasses import dataclass

# MAVLink numbers used by cmpio: pymavlink's enums (MAV_CMD_*, MAV_FRAME_*, MAV_AUTOPILOT_*, MAV_TYPE_*,
# SPEED_TYPE_*), written out so that planning and mission export need not import pymavlink (its dialect
# takes a noticeable part of `cmpio plan`'s start-up); tests/mission/test_items_enums.py holds them equal.
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_TAKEOFF = 22
DO_CHANGE_SPEED = 178

# MAV_AUTOPILOT numbers (the `.plan` firmwareType) and MAV_TYPE for a fixed wing (`vehicleType`).
AUTOPILOT_ARDUPILOTMEGA = 3
AUTOPILOT_PX4 = 12
VEHICLE_FIXED_WING = 1

# DO_CHANGE_SPEED param1 (SPEED_TYPE): airspeed; param3 -1 = leave the throttle unchanged.
SPEED_TYPE_AIRSPEED = 0

# ArduPlane stores WP acceptance radius (param2) and pass-by distance (param3) in one byte each.
ARDUPLANE_MAX_RADIUS_M = 255.0

NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_TAKEOFF})

# MAV_FRAME numbers.
FRAME_GLOBAL = 0  # altitude AMSL
FRAME_MISSION = 2  # no position (DO commands)
FRAME_GLOBAL_RELATIVE_ALT = 3  # altitude above home
FRAME_GLOBAL_TERRAIN_ALT = 10  # altitude above the terrain (the vehicle's own terrain data)


# The 12 columns of a QGC WPL 110 line, in order; the reader names them in its messages.
WPL_FIELDS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "autocontinue",
)
WPL_INT_FIELDS = frozenset({"seq", "current", "frame", "command", "autocontinue"})


@dataclass(frozen=True)
class MissionItem:
    """One mission item. `lat_deg`/`lon_deg` are 0 for items without a position; `alt_m` is in the
    item's frame (AMSL for frame 0, above home for frame 3)."""

    seq: int
    current: int
    frame: int
    command: int
    param1: float
    param2: float
    param3: float
    param4: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    autocontinue: int


@dataclass(frozen=True)
class Mission:
    """A whole mission as read from or written to a file. `items[0]` is home (ArduPilot convention);
    `home_alt_amsl_m` is home's altitude above mean sea level, the reference of frame 3."""

    items: tuple[MissionItem, ...]
    home_alt_amsl_m: float

    @property
    def home(self) -> MissionItem:
        return self.items[0]


class MissionError(ValueError):
    """A mission cannot be built, written or read; the message names the file, line and field."""
