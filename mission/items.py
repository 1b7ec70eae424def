"""MAVLink mission items as plain immutable values (the 12 columns of a QGC WPL 110 line)."""

from __future__ import annotations

from dataclasses import dataclass

# MAV_CMD numbers used by cmpio (common.xml).
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_TAKEOFF = 22
DO_CHANGE_SPEED = 178

# MAV_FRAME numbers.
FRAME_GLOBAL = 0  # altitude AMSL
FRAME_MISSION = 2  # no position (DO commands)
FRAME_GLOBAL_RELATIVE_ALT = 3  # altitude above home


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


class MissionError(ValueError):
    """A mission cannot be built, written or read; the message names the file, line and field."""
