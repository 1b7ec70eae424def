"""Read mission files back (used by the flight simulation): `.waypoints`, `.plan` and `.schedule.json`.

Every problem is one `MissionError` line naming the file, the line or key and the field.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from mission.items import Mission, MissionError
from mission.qgc_plan import parse_json_object, parse_plan
from mission.wpl import parse_waypoints

SCHEDULE_FORMAT = "cmpio-schedule"
SCHEDULE_VERSION = 1


def _read_bytes(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise MissionError(f"{path}: no such {what} file") from None
    except IsADirectoryError:
        raise MissionError(f"{path}: is a folder, not a {what} file") from None
    except OSError as err:
        raise MissionError(f"{path}: cannot read ({err.strerror})") from None


def read_mission(path: str | Path) -> Mission:
    """A `.waypoints` (QGC WPL 110) or `.plan` (QGroundControl JSON) file, chosen by suffix.

    Item 0 of the result is home (AMSL); `home_alt_amsl_m` is the reference of frame-3 altitudes."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".waypoints":
        return parse_waypoints(_read_bytes(path, "mission"), path)
    if suffix == ".plan":
        return parse_plan(_read_bytes(path, "mission"), path)
    raise MissionError(f"{path}: unknown mission file type {path.suffix!r}; allowed .waypoints, .plan")


_SCHEDULE_KEYS = {
    "name": str,
    "arrival_time_s": (int, float),
    "feasible": bool,
    "alt_frame": str,
    "home": dict,
    "legs": list,
    "waypoints": list,
    "flown_length_m": (int, float),
    "predicted_arrival_s": (int, float),
}


def read_json_object(path: Path, what: str) -> dict[str, Any]:
    """A JSON file whose root is an object; every problem is one MissionError naming the file (and the
    line and column for bad JSON). NaN and Infinity are refused (JSON has neither)."""
    return parse_json_object(_read_bytes(path, what), path)


def read_schedule(path: str | Path) -> dict[str, Any]:
    """A `<name>.schedule.json` written by `mission.export` (schema in MODEL.md), checked for its keys."""
    path = Path(path)
    obj = read_json_object(path, "schedule")
    if obj.get("format") != SCHEDULE_FORMAT or obj.get("version") != SCHEDULE_VERSION:
        raise MissionError(
            f"{path}: format/version: expected {SCHEDULE_FORMAT!r} version {SCHEDULE_VERSION}, "
            f"got {obj.get('format')!r} version {obj.get('version')!r}"
        )
    for key, kind in _SCHEDULE_KEYS.items():
        if key not in obj:
            raise MissionError(f"{path}: {key}: missing required key")
        val = obj[key]
        if (isinstance(val, bool) and kind is not bool) or not isinstance(val, kind):
            raise MissionError(f"{path}: {key}: wrong type {type(val).__name__}")
        if isinstance(val, float) and not math.isfinite(val):
            raise MissionError(f"{path}: {key}: must be finite")
    for i, wp in enumerate(obj["waypoints"]):
        if (
            not isinstance(wp, dict)
            or not isinstance(wp.get("seq"), int)
            or not isinstance(wp.get("eta_s"), int | float)
        ):
            raise MissionError(f"{path}: waypoints[{i}]: must be an object with integer seq and number eta_s")
    return obj

