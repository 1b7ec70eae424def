"""`<UAV>.parm`: the ArduPlane parameters a mission file relies on (Mission Planner / MAVProxy format).

One `NAME VALUE` per line after `#` comment lines. Why each value:
- SYSID_THISMAV: UAV index + 1, so the vehicles of one plan are told apart on a shared link.
- AIRSPEED_MIN = floor(smallest commanded EAS - 2), but at least floor(min_mps / eas2tas(highest
  altitude of the mission)): the profile's slowest TAS as EAS where that EAS is smallest, so the floor
  never rises above a commanded speed. AIRSPEED_MAX = ceil(largest commanded EAS + 2). ArduPlane
  silently ignores a DO_CHANGE_SPEED outside [AIRSPEED_MIN, AIRSPEED_MAX]: every item must lie inside.
- AIRSPEED_CRUISE: the first leg's EAS (what AUTO flies before the first speed item runs).
- ROLL_LIMIT_DEG: the profile's max_bank_deg (the timing's turns assume it).
- NAVL1_LIM_BANK 0: then ArduPlane scales loiter radii by EAS2TAS², which the written radii undo.
- WP_LOITER_RAD, RTL_RADIUS: the end loiter's written radius (the RTL after the mission circles alike).
- WP_RADIUS 20 (the default acceptance radius), MIS_RESTART 0 (AUTO resumes the mission instead of
  restarting it).
- TKOFF_OPTIONS 1, TKOFF_THR_MAX 100: the takeoff climb's throttle is TECS's, up to full (bit 0,
  THROTTLE_RANGE, of ArduPlane 4.7's takeoff: it takes effect above TKOFF_LVL_ALT with an airspeed
  sensor in use; without one, or on firmware without the option, the climb is at full throttle). At
  full throttle the SITL aircraft ended its takeoff at 74-94 m/s TAS against a 40-50 m/s hold and
  swung up to 700 m (one that climbed through its hold: 1.85 km) beyond its hold circle before joining
  it; plateau_3uav_paper's UAV2 so came 303 m from UAV1's hold (D = 500 m). With TECS's throttle:
  57 m/s, 480 m, 626 m (README, "ArduPlane SITL").
"""

from __future__ import annotations

import math

from mission.items import MissionError

AIRSPEED_MARGIN_MPS = 2.0
WP_RADIUS_M = 20


def vehicle_parameters(
    uav_index: int,
    eas_items_mps: list[float],
    first_leg_eas_mps: float,
    min_eas_floor_mps: float,
    max_bank_deg: float,
    end_loiter_written_m: int,
) -> dict[str, float]:
    """The parameters in file order. `min_eas_floor_mps` = min_mps / eas2tas(highest mission altitude)."""
    lo = max(math.floor(min(eas_items_mps) - AIRSPEED_MARGIN_MPS), math.floor(min_eas_floor_mps))
    return {
        "SYSID_THISMAV": uav_index + 1,
        "AIRSPEED_MIN": lo,
        "AIRSPEED_MAX": math.ceil(max(eas_items_mps) + AIRSPEED_MARGIN_MPS),
        "AIRSPEED_CRUISE": round(first_leg_eas_mps, 2),
        "ROLL_LIMIT_DEG": max_bank_deg,
        "NAVL1_LIM_BANK": 0,
        "WP_LOITER_RAD": end_loiter_written_m,
        "RTL_RADIUS": end_loiter_written_m,
        "WP_RADIUS": WP_RADIUS_M,
        "TKOFF_THR_MAX": 100,
        "TKOFF_OPTIONS": 1,
        "MIS_RESTART": 0,
    }


def format_parm(name: str, params: dict[str, float]) -> bytes:
    header = [
        f"# {name}.parm: ArduPlane parameters for the cmpio mission {name}.waypoints / {name}.plan",
        "# (airspeed range of its EAS speed items, bank limit, loiter radius scaling, system id).",
        "# Load before flying: MAVProxy `param load " + f"{name}.parm`; Mission Planner: Config ->",
        "# Full Parameter List -> Load from file, then Write Params.",
    ]
    lines = [f"{k} {_number(v)}" for k, v in params.items()]
    return ("\n".join(header + lines) + "\n").encode("utf-8")


def _number(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else f"{v:.6g}"


def parse_parm(data: bytes, source: str) -> dict[str, float]:
    """Read a `.parm` back (comment lines, then `NAME VALUE` lines)."""
    out: dict[str, float] = {}
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise MissionError(f"{source}: not UTF-8 text (byte {err.start}); a .parm is `NAME VALUE` lines") from None
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split()
        try:
            value = float(parts[1])
        except (IndexError, ValueError):
            raise MissionError(f"{source}: line {n}: expected `NAME VALUE`, got {line[:80]!r}") from None
        if not math.isfinite(value):
            raise MissionError(
                f"{source}: line {n}: {parts[0][:40]} = {parts[1][:20]}; a parameter must be a finite number"
            )
        out[parts[0]] = value
    return out


def append_parameters(data: bytes, params: dict[str, float], comment: list[str]) -> bytes:
    """`data` (a .parm) with `params` added after `comment` lines; a parameter already in `data` is
    dropped there first, so adding the same lines again gives the same bytes."""
    keep = [ln for ln in data.decode("utf-8").splitlines() if ln.split()[:1] not in ([k] for k in params)]
    while keep and keep[-1] in comment:  # the previous block's comment
        keep.pop()
    lines = keep + comment + [f"{k} {_number(v)}" for k, v in params.items()]
    return ("\n".join(lines) + "\n").encode("utf-8")
