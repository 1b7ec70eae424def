"""On-board timing: the release and the schedule keeping as an ArduPlane Lua script per UAV.

    files = onboard_files(Path("runs/plateau"))          # [(path, bytes)]: <UAV>.lua, <UAV>.parm
    params = start_params(1_767_225_900.0)               # {"CMT_WEEK": 2399.0, "CMT_TOW": ...}

`cmpio mission DIR --onboard` writes, per UAV, `<UAV>.lua` (the template `onboard.lua` next to this
module with this UAV's constants) and adds to `<UAV>.parm` what the script needs: SCR_ENABLE,
SCR_HEAP_SIZE, SCR_VM_I_COUNT and the script's own parameters (param table key PARAM_TABLE_KEY,
prefix PARAM_PREFIX). The script runs the rules of `release.py` and `keeper.py` (a line-by-line
Lua copy, held equal to them by tests/flightsim/groundstation/test_onboard.py) with the inputs the
SITL ground station gives them (flightsim/ardupilot/engine.py `_job`, worker.py `_navigate`): the
hold in the plan's local frame, the gate, the phase lock's TAS band (`_hold_floor_tas_mps`), the
EAS->TAS factor at the hold, the keeper's waypoints, times and leg EAS, the .parm's airspeed range.

**The start time.** The common route start t0 (the time every UAV should be at its route start S) is
one setting per vehicle, set after the pre-flight: `start_params(utc_s)` gives the two parameters
START_WEEK_PARAM (GPS week) and START_TOW_PARAM (GPS seconds of that week). ArduPilot parameters are
float32: a UTC or GPS second count (~1.4e9) would have 128 s steps, a second of the week (< 2^20)
has 1/16 s steps, so t0 is rounded to TOW_STEP_S and the week kept apart (an integer, exact). GPS
time = UTC + GPS_LEAP_S (18 s since 2017-01-01; none announced since). Changing the parameters
before the release moves the whole schedule: the script starts its phase lock again.

**Frames and numbers on board.** The vehicle measures its position as ArduPilot's offset (north,
east) from one reference Location (the hold centre rounded to 1e-7 deg) and adds that point's local
coordinates, so the rules see the plan's local frame (x east, y north); the keeper's waypoints are
measured the same way from their mission items, so a leg's length and the aircraft's progress along
it come from one projection (ArduPilot's). ArduPilot's Lua numbers are float32: positions stay below
100 km (8 mm steps) and times are route seconds (|t| < 4096 s: 0.24 ms steps).

Failure rules (the script's, documented in docs/howto/onboard-timing.md): no start or no GPS time:
refuse to arm, in flight keep holding; start in the past: keep holding; GPS time lost: no release
(keep holding), after the release the mission's own speed items fly on; the release missed by more
than CMT_LAPS laps + CMT_GRACE s: keep holding, never fly the route late.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np

from flightsim.errors import FlightError
from flightsim.groundstation.fleet_plan import load_fleet_plan
from mission.parm import append_parameters
from planner.files.folder import PlanFolder
from planner.world.geodesy import geodetic_to_local, local_to_geodetic

PARAM_TABLE_KEY = 73  # ArduPilot's script parameter tables are keyed 0..200: no other script may use 73
PARAM_PREFIX = "CMT_"
START_WEEK_PARAM = "CMT_WEEK"
START_TOW_PARAM = "CMT_TOW"
MISS_LAPS_PARAM = "CMT_LAPS"
GRACE_PARAM = "CMT_GRACE"
KEEP_PARAM = "CMT_KEEP"
MISS_LAPS = 0  # default: a release later than the grace is never flown (docs/howto/onboard-timing.md)
GRACE_S = 3.0  # the arrival tolerance: a release this late still arrives within it
GPS_EPOCH_UNIX_S = 315_964_800  # 1980-01-06T00:00:00Z
GPS_LEAP_S = 18
WEEK_S = 604_800
TOW_STEP_S = 1.0 / 16.0  # float32 steps of a second of the week in [2^19, 2^20) s
# Scripting memory (docs/howto/onboard-timing.md): the loaded script takes 55 kB of Lua memory (lupa:
# 77 kB live after loading, 22 kB for an empty state), the wind solver's reused buffers up to 60 kB
# more; the heap also holds ArduPilot's bindings. 200 kB flew every SITL case; ArduPilot's sandbox
# has no collectgarbage(), so the peak on the vehicle was not read.
SCR_HEAP_SIZE = 200_000
# Lua VM instructions one run of update() may take before ArduPilot stops the script; the phase
# lock's lap choice in wind walks the whole arc for every lap count (measured peak: see the doc).
SCR_VM_I_COUNT = 4_000_000
# The phase lock starts this many laps before the gate time (the SITL ground station's earliest gate
# comes FleetOptions.hold_laps = 6 laps of the slowest UAV after the last capture): it bounds the arc the lap
# choice walks, hence the script's memory and instructions (a start an hour ahead: 50 laps, 150 M).
LOCK_LAPS = 8
TEMPLATE = "onboard.lua"


def start_params(utc_s: float) -> dict[str, float]:
    """The parameters that set the common route start t0 = `utc_s` (UTC seconds since 1970) on a
    vehicle: {START_WEEK_PARAM: GPS week, START_TOW_PARAM: GPS second of the week}, both exact in
    float32 (t0 rounded to TOW_STEP_S)."""
    if not math.isfinite(utc_s) or utc_s < GPS_EPOCH_UNIX_S:
        raise FlightError(f"start time: {utc_s!r} s UTC is not a time after the GPS epoch (1980-01-06)")
    gps_s = round((utc_s - GPS_EPOCH_UNIX_S + GPS_LEAP_S) / TOW_STEP_S) * TOW_STEP_S
    week = math.floor(gps_s / WEEK_S)
    return {START_WEEK_PARAM: float(week), START_TOW_PARAM: gps_s - week * WEEK_S}


def start_utc_s(params: dict[str, float]) -> float:
    """The inverse of `start_params`: UTC seconds of the start the two parameters hold."""
    return params[START_WEEK_PARAM] * WEEK_S + params[START_TOW_PARAM] + GPS_EPOCH_UNIX_S - GPS_LEAP_S


def onboard_inputs(plan_dir: Path | PlanFolder) -> list[dict]:
    """Per UAV, what the script bakes in: the numbers the ground station's rules run on
    (flightsim.groundstation.fleet_plan, read once from the plan folder's missions, schedules and .parm)."""
    fleet = load_fleet_plan(plan_dir if isinstance(plan_dir, PlanFolder) else Path(plan_dir))
    o = fleet.scenario.origin
    out = []
    for u in fleet.uavs:
        sch = u.schedule
        items = {it.seq: it for it in u.mission.items}
        cx, cy = (float(v) for v in u.hold.centre_xy_m)
        ref = local_to_geodetic(o, np.array([[cx, cy, 0.0]]))[0]
        ref_e7 = (round(ref[0] * 1e7), round(ref[1] * 1e7))
        ref_xy = geodetic_to_local(o, np.array([[ref_e7[0] / 1e7, ref_e7[1] / 1e7, 0.0]]))[0][:2]
        out.append(
            {
                "name": u.name,
                "ref_lat_e7": ref_e7[0],
                "ref_lng_e7": ref_e7[1],
                "ref_x": float(ref_xy[0]),
                "ref_y": float(ref_xy[1]),
                "hold": {
                    "cx": cx,
                    "cy": cy,
                    "r": float(u.hold.radius_m),
                    "dir": int(u.hold.direction),
                    "gx": float(u.hold.gate_xy_m[0]),
                    "gy": float(u.hold.gate_xy_m[1]),
                    "wx": float(u.hold.wind_mps[0]),
                    "wy": float(u.hold.wind_mps[1]),
                },
                "hold_seq": u.hold_seq,
                "release_seq": u.release_seq,
                "run_in_s": u.run_in_s,
                "nominal_tas_mps": u.nominal_tas_mps,
                "min_tas_mps": float(u.min_tas_mps),
                "max_tas_mps": float(u.max_tas_mps),
                "eas2tas_hold": float(u.eas2tas_hold),
                "lap_s": u.lap_s,
                "airspeed_min": u.parm.get("AIRSPEED_MIN", 0.0),
                "airspeed_max": u.parm.get("AIRSPEED_MAX", 1e3),
                "target_x": u.target_xy_m[0],
                "target_y": u.target_xy_m[1],
                "target_radius_m": u.target_radius_m,
                "arrival_s": float(sch["arrival_time_s"]),
                "keeper": {
                    "seqs": list(u.keeper_seqs),
                    "lat_e7": [round(items[s].lat_deg * 1e7) for s in u.keeper_seqs],
                    "lng_e7": [round(items[s].lon_deg * 1e7) for s in u.keeper_seqs],
                    "eta_s": [float(v) for v in u.keeper_eta_s],
                    "before_m": [float(v) for v in u.keeper_reached_before_m],
                    "leg_eas_mps": [float(v) for v in u.keeper_leg_eas_mps],
                    "arrival_s": u.arrival_s,
                    "eas_lo": float(u.eas_range_mps[0]),
                    "eas_hi": float(u.eas_range_mps[1]),
                },
            }
        )
    return out


def _lua(v, indent: str = "") -> str:
    """A Lua literal; floats as Python's shortest round-trip repr (same inputs, same bytes)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise FlightError(f"on-board script: a constant is {v!r}; every constant must be finite")
        return repr(v) if not v.is_integer() else f"{v:.1f}"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "{ " + ", ".join(_lua(x) for x in v) + " }"
    if isinstance(v, dict):
        inner = indent + "  "
        return "{\n" + "".join(f"{inner}{k} = {_lua(x, inner)},\n" for k, x in v.items()) + indent + "}"
    raise TypeError(type(v))


def rule_constants() -> dict[str, float]:
    """The numbers of the release and keeping rules, read from their Python specification (release.py,
    keeper.py's defaults, fleet.py's glue) so the script cannot drift from them."""
    import inspect

    from flightsim.groundstation import fleet, release
    from flightsim.groundstation.keeper import ScheduleKeeper

    kp = inspect.signature(ScheduleKeeper.__init__).parameters
    return {
        "freeze_s": release.FREEZE_S,
        "settle_s": release.SETTLE_S,
        "capture_tolerance": release.CAPTURE_TOLERANCE,
        "arc_step_rad": release.ARC_STEP_RAD,
        "newton_steps": release._NEWTON_STEPS,
        "established_band": release.ESTABLISHED_BAND,
        "established_course_deg": release.ESTABLISHED_COURSE_DEG,
        "established_s": release.ESTABLISHED_S,
        "release_resend_s": fleet.RELEASE_RESEND_S,
        "speed_deadband_mps": fleet.SPEED_DEADBAND_MPS,
        "speed_refresh_s": fleet.SPEED_REFRESH_S,
        **{
            f"keeper_{k}": float(kp[k].default)
            for k in ("max_scale", "stop_before_s", "resend_s", "rho_tau_s", "rho_window_s")
        },
    }


def script_text(inputs: dict) -> str:
    """The Lua script for one UAV: the template with its constants block."""
    consts = {
        "param_key": PARAM_TABLE_KEY,
        "param_prefix": PARAM_PREFIX,
        "miss_laps": float(MISS_LAPS),
        "grace_s": GRACE_S,
        "lock_laps": float(LOCK_LAPS),
        "rules": rule_constants(),
        **inputs,
    }
    block = "local C = " + _lua(consts)
    template = resources.files("flightsim.groundstation").joinpath(TEMPLATE).read_text(encoding="utf-8")
    return template.replace("-- @CONSTANTS@", block, 1)


def script_parameters() -> dict[str, float]:
    """The .parm lines the script needs (in file order)."""
    return {
        "SCR_ENABLE": 1,
        "SCR_HEAP_SIZE": SCR_HEAP_SIZE,
        "SCR_VM_I_COUNT": SCR_VM_I_COUNT,
        MISS_LAPS_PARAM: MISS_LAPS,
        GRACE_PARAM: GRACE_S,
        KEEP_PARAM: 1,
    }


def onboard_files(plan_dir: Path) -> list[tuple[Path, bytes]]:
    """Per UAV `<name>.lua` and `<name>.parm` with the scripting lines, as (path, bytes) for one
    atomic write; the mission files, schedules and .parm must be there (`cmpio mission DIR`)."""
    folder = PlanFolder(Path(plan_dir), FlightError)
    plan_dir = folder.path
    files = []
    for inputs in onboard_inputs(folder):
        name = inputs["name"]
        parm_path = plan_dir / f"{name}.parm"
        parm = append_parameters(
            folder.read(parm_path.name, "parameter", "parameters"),
            script_parameters(),
            [
                f"# On-board timing ({name}.lua in the SD card's APM/scripts/; docs/howto/onboard-timing.md):",
                "# scripting on, its memory and time; the script's own parameters (the start time",
                f"# {START_WEEK_PARAM}/{START_TOW_PARAM} is set after the pre-flight, not here).",
            ],
        )
        files.append((plan_dir / f"{name}.lua", script_text(inputs).encode("utf-8")))
        files.append((parm_path, parm))
    return files
