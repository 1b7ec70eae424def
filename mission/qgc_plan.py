"""QGroundControl `.plan` (JSON): writer and strict reader.

Root keys (all required by QGroundControl): fileType "Plan", version 1, groundStation, mission,
geoFence, rallyPoints. `mission` holds version 2, firmwareType (MAV_AUTOPILOT: 3 ArduPilot, 12 PX4),
vehicleType 1 (fixed wing), cruiseSpeed, hoverSpeed, plannedHomePosition [lat, lon, alt AMSL] and
items. Home is not an item in a `.plan`: our home (item 0 of a `Mission`) goes to
plannedHomePosition and the items keep their sequence numbers from 1 (doJumpId = seq).
Each item is a SimpleItem with command, frame, autoContinue (bool) and exactly 7 params.

The reader turns a `.plan` back into a `Mission` with home at item 0 (frame 0, command 16, current 1),
so both formats read the same. QGroundControl writes `null` for an unused (NaN) param1..param4; the
reader accepts that as NaN, which validation then refuses for a flight. Position params must be numbers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from mission.geofence import Fence, fence_dict, parse_fence
from mission.items import (
    FRAME_GLOBAL,
    NAV_WAYPOINT,
    VEHICLE_FIXED_WING,
    Mission,
    MissionError,
    MissionItem,
)
from planner.files.safe_read import decode_utf8, loads_json

GROUND_STATION = "cmpio"
HOVER_SPEED_MPS = 5.0  # QGroundControl writes it for every vehicle; meaningless for a fixed wing


def plan_dict(
    mission: Mission, firmware_type: int, cruise_speed_mps: float, fence: Fence | None = None
) -> dict[str, Any]:
    home = mission.home
    items = []
    for it in mission.items[1:]:
        items.append(
            {
                "autoContinue": bool(it.autocontinue),
                "command": int(it.command),
                "doJumpId": int(it.seq),
                "frame": int(it.frame),
                "params": [it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m],
                "type": "SimpleItem",
            }
        )
    return {
        "fileType": "Plan",
        "geoFence": fence_dict(fence or Fence()),
        "groundStation": GROUND_STATION,
        "mission": {
            "cruiseSpeed": cruise_speed_mps,
            "firmwareType": int(firmware_type),
            "hoverSpeed": HOVER_SPEED_MPS,
            "items": items,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, mission.home_alt_amsl_m],
            "vehicleType": VEHICLE_FIXED_WING,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


def format_plan(mission: Mission, firmware_type: int, cruise_speed_mps: float, fence: Fence | None = None) -> bytes:
    """Deterministic JSON bytes (fixed key order, 4-space indent like QGroundControl, LF)."""
    text = json.dumps(plan_dict(mission, firmware_type, cruise_speed_mps, fence), indent=4, allow_nan=False)
    return (text + "\n").encode("utf-8")


class _Reader:
    def __init__(self, source: str | Path) -> None:
        self.source = source

    def fail(self, key: str, why: str) -> MissionError:
        return MissionError(f"{self.source}: {key}: {why}")

    def get(self, obj: dict, key: str, path: str, kinds: tuple[type, ...], what: str) -> Any:
        full = f"{path}.{key}" if path else key
        if key not in obj:
            raise self.fail(full, f"missing required key ({what})")
        val = obj[key]
        if isinstance(val, bool) and bool not in kinds:
            raise self.fail(full, f"must be {what}, got {val!r}")
        if not isinstance(val, kinds):
            raise self.fail(full, f"must be {what}, got {type(val).__name__} {_short(val)}")
        return val

    def number(self, val: Any, key: str, lo: float, hi: float, allow_null: bool = False) -> float:
        if val is None and allow_null:
            return math.nan
        if isinstance(val, bool) or not isinstance(val, int | float):
            raise self.fail(key, f"must be a number in [{lo:g}, {hi:g}], got {_short(val)}")
        val = float(val)
        if not math.isfinite(val) or not lo <= val <= hi:
            raise self.fail(key, f"{val!r} is out of range; allowed [{lo:g}, {hi:g}]")
        return val

    def integer(self, val: Any, key: str, lo: int, hi: int) -> int:
        if isinstance(val, float) and val.is_integer():
            val = int(val)  # JSON has one number type; QGC reads these with toInt()
        if isinstance(val, bool) or not isinstance(val, int) or not lo <= val <= hi:
            raise self.fail(key, f"must be an integer in [{lo}, {hi}], got {_short(val)}")
        return val


def _short(val: Any) -> str:
    s = json.dumps(val) if not isinstance(val, float) else repr(val)
    return s if len(s) <= 40 else s[:37] + "..."


def parse_plan_fence(data: bytes, source: str | Path = "<plan>") -> Fence:
    """The geofence of `.plan` bytes (mission.geofence); MissionError naming the file if it is not one."""
    root = parse_json_object(data, source, "in a .plan", "")
    return parse_fence(root.get("geoFence"), str(source))


def parse_plan(data: bytes, source: str | Path = "<plan>") -> Mission:
    """Parse `.plan` bytes into a Mission (home at item 0); `source` names the file in messages."""
    r = _Reader(source)
    if data.startswith(b"\xef\xbb\xbf"):
        raise MissionError(f"{source}: line 1: starts with a UTF-8 byte-order mark (BOM); expected JSON")
    root = parse_json_object(data, source, "in a .plan", "; use null for an unused param")
    if r.get(root, "fileType", "", (str,), 'the string "Plan"') != "Plan":
        raise r.fail("fileType", f'must be "Plan", got {_short(root["fileType"])}')
    if r.get(root, "version", "", (int,), "the integer 1") != 1:
        raise r.fail("version", f"must be 1, got {_short(root['version'])}")
    r.get(root, "groundStation", "", (str,), "a string")
    r.get(root, "geoFence", "", (dict,), "an object")
    r.get(root, "rallyPoints", "", (dict,), "an object")
    m = r.get(root, "mission", "", (dict,), "an object")
    if r.get(m, "version", "mission", (int,), "the integer 2") != 2:
        raise r.fail("mission.version", f"must be 2, got {_short(m['version'])}")
    r.integer(
        r.get(m, "firmwareType", "mission", (int, float), "an integer (MAV_AUTOPILOT)"),
        "mission.firmwareType",
        0,
        255,
    )
    home_raw = r.get(m, "plannedHomePosition", "mission", (list,), "[lat, lon, alt]")
    if len(home_raw) != 3:
        raise r.fail("mission.plannedHomePosition", f"must hold 3 numbers [lat, lon, alt], got {len(home_raw)}")
    lat = r.number(home_raw[0], "mission.plannedHomePosition[0]", -90.0, 90.0)
    lon = r.number(home_raw[1], "mission.plannedHomePosition[1]", -180.0, 180.0)
    alt = r.number(home_raw[2], "mission.plannedHomePosition[2]", -1e6, 1e6)
    home = MissionItem(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, lat, lon, alt, 1)
    items = [home]
    for i, raw in enumerate(r.get(m, "items", "mission", (list,), "a list of items")):
        key = f"mission.items[{i}]"
        if not isinstance(raw, dict):
            raise r.fail(key, "must be an object")
        kind = r.get(raw, "type", key, (str,), '"SimpleItem"')
        if kind != "SimpleItem":
            raise r.fail(f"{key}.type", f"only SimpleItem is supported, got {_short(kind)}")
        command = r.integer(
            r.get(raw, "command", key, (int, float), "an integer (MAV_CMD)"), f"{key}.command", 0, 65535
        )
        frame = r.integer(r.get(raw, "frame", key, (int, float), "an integer (MAV_FRAME)"), f"{key}.frame", 0, 255)
        auto = r.get(raw, "autoContinue", key, (bool,), "true or false")
        params = r.get(raw, "params", key, (list,), "a list of 7 numbers")
        if len(params) != 7:
            raise r.fail(f"{key}.params", f"must hold exactly 7 values, got {len(params)}")
        p = [r.number(params[j], f"{key}.params[{j}]", -3.4e38, 3.4e38, allow_null=True) for j in range(4)]
        lat_i = r.number(params[4], f"{key}.params[4]", -90.0, 90.0)
        lon_i = r.number(params[5], f"{key}.params[5]", -180.0, 180.0)
        alt_i = r.number(params[6], f"{key}.params[6]", -1e6, 1e6)
        items.append(MissionItem(i + 1, 0, frame, command, *p, lat_i, lon_i, alt_i, int(auto)))
    return Mission(items=tuple(items), home_alt_amsl_m=alt)


def parse_json_object(data: bytes, source: str | Path, where: str = "", hint: str = "") -> dict[str, Any]:
    """JSON bytes whose root is an object; every problem is one MissionError naming `source` (and the
    line and column for bad JSON). NaN, Infinity, numbers a float cannot hold and deep nesting are
    refused (planner.files.safe_read). `where` and `hint` complete the NaN/Infinity refusal's message."""
    obj = loads_json(decode_utf8(data, source, MissionError), source, MissionError, where, hint)
    if not isinstance(obj, dict):
        raise MissionError(f"{source}: (root): must be a JSON object")
    return obj
