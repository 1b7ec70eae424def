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
from planner.files.folder import PlanFolder, as_folder

SCHEDULE_FORMAT = "cmpio-schedule"
SCHEDULE_VERSION = 2


def _read_bytes(path: Path, what: str, kind: str = "mission", folder: PlanFolder | None = None) -> bytes:
    """The bytes of `path` through its folder's one reader (planner/files/folder.py)."""
    folder = folder if folder is not None and folder.path == path.parent else PlanFolder(path.parent, MissionError)
    return folder.read(path.name, what, kind, MissionError)


def read_mission(path: str | Path, folder: PlanFolder | None = None) -> Mission:
    """A `.waypoints` (QGC WPL 110) or `.plan` (QGroundControl JSON) file, chosen by suffix; `folder`:
    the PlanFolder it belongs to (its bytes are then read once for every reader of the folder).

    Item 0 of the result is home (AMSL); `home_alt_amsl_m` is the reference of frame-3 altitudes."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".waypoints":
        return parse_waypoints(_read_bytes(path, "mission", "mission", folder), path)
    if suffix == ".plan":
        return parse_plan(_read_bytes(path, "mission", "json", folder), path)
    raise MissionError(f"{path}: unknown mission file type {path.suffix!r}; allowed .waypoints, .plan")


_SCHEDULE_KEYS = {
    "name": str,
    "arrival_time_s": (int, float),
    "feasible": bool,
    "alt_frame": str,
    "home": dict,
    "start": dict,
    "loiter": dict,
    "legs": list,
    "waypoints": list,
    "flown_length_m": (int, float),
    "predicted_arrival_s": (int, float),
}


_NUMBER = (int, float)
_START_KEYS = {
    "hold_seq": int,
    "release_seq": int,
    "route_start_seq": int,
    "hold_centre_m": list,
    "hold_radius_m": _NUMBER,
    "hold_radius_written_m": int,
    "hold_direction": str,
    "gate_m": list,
    "run_in_m": _NUMBER,
    "run_in_s": _NUMBER,
    "release_time_s": _NUMBER,
    "hold_speed_eas_mps": _NUMBER,
    "hold_speed_range_eas_mps": list,
    "start_time_utc": (str, type(None)),
    "operator": str,
}
_LOITER_KEYS = {"seq": int, "centre_m": list, "radius_m": _NUMBER, "radius_written_m": int, "direction": str}
_LEG_KEYS = {"from_seq": int, "to_seq": int, "speed_tas_mps": _NUMBER, "speed_eas_mps": _NUMBER,
             "start_s": _NUMBER, "end_s": _NUMBER}  # fmt: skip


# What makes physical sense for a number by its unit suffix (times under a day, speeds under Mach 1,
# lengths within a few flight spaces): beyond these, a file is broken or hostile (1.7e308 s ran into
# "cannot convert float infinity to integer" in the flight).
_PHYSICAL = {"_s": (-86_400.0, 86_400.0), "_mps": (-340.0, 340.0), "_m": (-1e6, 1e6)}


def _check_physical(path: Path, full: str, key: str, val: Any) -> None:
    unit = next((u for u in _PHYSICAL if key.endswith(u)), None)
    if unit is None:
        return
    lo, hi = _PHYSICAL[unit]
    for v in val if isinstance(val, list) else [val]:
        if isinstance(v, _NUMBER) and not isinstance(v, bool) and not lo <= v <= hi:
            raise MissionError(f"{path}: {full}: {v:.6g} is out of range; allowed [{lo:g}, {hi:g}]")


def _check_keys(path: Path, prefix: str, obj: dict, keys: dict) -> None:
    for key, kind in keys.items():
        full = f"{prefix}{key}"
        if key not in obj:
            raise MissionError(f"{path}: {full}: missing required key")
        val = obj[key]
        if (isinstance(val, bool) and kind is not bool) or not isinstance(val, kind):
            raise MissionError(f"{path}: {full}: wrong type {type(val).__name__}")
        if isinstance(val, float) and not math.isfinite(val):
            raise MissionError(f"{path}: {full}: must be finite")
        if (
            key.endswith("_m")
            and isinstance(val, list)
            and (len(val) != 3 or not all(isinstance(c, _NUMBER) and not isinstance(c, bool) for c in val))
        ):
            raise MissionError(f"{path}: {full}: must be [x, y, z] in metres")
        _check_physical(path, full, key, val)
    for key in ("hold_direction", "direction"):
        if key in keys and obj[key] not in ("cw", "ccw"):
            raise MissionError(f"{path}: {prefix}{key}: {obj[key]!r} is not allowed; allowed cw, ccw")


def read_json_object(path: Path, what: str, folder: PlanFolder | None = None) -> dict[str, Any]:
    """A JSON file whose root is an object; every problem is one MissionError naming the file (and the
    line and column for bad JSON). NaN and Infinity are refused (JSON has neither)."""
    return parse_json_object(_read_bytes(path, what, "json", folder), path)


def plan_digest(plan_dir: str | Path | PlanFolder) -> str:
    """SHA-256 (hex) of the folder's `plan.json` bytes: what a schedule records as the plan it was made from."""
    return as_folder(plan_dir, MissionError).plan_sha256(MissionError)


def plan_digest_or_none(plan_dir: str | Path | PlanFolder) -> str | None:
    """`plan_digest`, or None where the folder has no readable plan.json (missions flown on their own)."""
    return as_folder(plan_dir, MissionError).plan_sha256_or_none()


def read_schedule(path: str | Path, plan_sha256: str | None = None, folder: PlanFolder | None = None) -> dict[str, Any]:
    """A `<name>.schedule.json` written by `mission.export` (version 2, schema in docs/reference/files.md), checked for
    its keys; version 1 files (before the hold-and-release layout) are refused. With `plan_sha256` (the
    folder's `plan_digest`), a schedule made from another plan.json is refused (a re-plan that did not
    rewrite the missions, e.g. an infeasible one, leaves the old ones behind)."""
    path = Path(path)
    obj = read_json_object(path, "schedule", folder)
    made_from = obj.get("plan_sha256")
    if plan_sha256 is not None and made_from is not None and made_from != plan_sha256:
        raise MissionError(
            f"{path}: plan_sha256: written for another plan.json than the one in {path.parent}; "
            f"run `cmpio mission {path.parent}` to write the missions of this plan"
        )
    if obj.get("format") != SCHEDULE_FORMAT:
        raise MissionError(f"{path}: format: expected {SCHEDULE_FORMAT!r}, got {obj.get('format')!r}")
    if obj.get("version") != SCHEDULE_VERSION:
        raise MissionError(
            f"{path}: version: expected {SCHEDULE_VERSION}, got {obj.get('version')!r}; a schedule older than the "
            f"hold-and-release layout: run `cmpio mission {path.parent}` again to rewrite the missions"
        )
    _check_keys(path, "", obj, _SCHEDULE_KEYS)
    _check_keys(path, "start.", obj["start"], _START_KEYS)
    _check_keys(path, "loiter.", obj["loiter"], _LOITER_KEYS)
    for i, leg in enumerate(obj["legs"]):
        if not isinstance(leg, dict):
            raise MissionError(f"{path}: legs[{i}]: must be an object")
        _check_keys(path, f"legs[{i}].", leg, _LEG_KEYS)
    for i, wp in enumerate(obj["waypoints"]):
        if (
            not isinstance(wp, dict)
            or not isinstance(wp.get("seq"), int)
            or not isinstance(wp.get("eta_s"), int | float)
        ):
            raise MissionError(f"{path}: waypoints[{i}]: must be an object with integer seq and number eta_s")
    return obj
