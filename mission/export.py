"""`plan.json` + `scenario.toml` -> per UAV `<name>.waypoints`, `<name>.plan`, `<name>.schedule.json`.

`export_missions` is what `cmpio plan` and `cmpio mission DIR` call. It reads and checks the plan,
chooses each UAV's airspeed so that its fly-by path reaches the target at the plan's common arrival
time T (independent mode: at the plan's cruise speed, the UAV's own arrival time), builds, validates,
reads back and only then writes every file of every UAV at once (all or nothing). Every problem is
a `MissionError` with one line naming the file, the key and the allowed range.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from mission.build import ALT_FRAMES, TARGET_ACCEPTANCE_RADIUS_M, BuiltMission, build_mission
from mission.items import ARDUPLANE_MAX_RADIUS_M, AUTOPILOT_ARDUPILOTMEGA, AUTOPILOT_PX4, MissionError
from mission.qgc_plan import format_plan, parse_plan
from mission.reader import SCHEDULE_FORMAT, SCHEDULE_VERSION, read_json_object
from mission.timing import solve_common_airspeed
from mission.validate import validate_mission
from mission.wpl import format_waypoints, parse_waypoints
from planner.atomic import write_many_atomic
from planner.scenario import Scenario, ScenarioError, Uav, load_scenario

FIRMWARES = {"ardupilot": AUTOPILOT_ARDUPILOTMEGA, "px4": AUTOPILOT_PX4}
PLAN_FORMAT = "cmpio-plan"
PLAN_VERSION = 1
MODES = ("cooperative", "independent")
START_TARGET_TOLERANCE_M = 0.01  # the plan's first/last waypoint must be the scenario's start/target


def export_missions(
    plan_dir: Path, alt_frame: str = "relative", firmware: str = "ardupilot", allow_infeasible: bool = False
) -> list[Path]:
    """Write `<name>.waypoints`, `<name>.plan` and `<name>.schedule.json` for every UAV of
    `plan_dir/plan.json` into `plan_dir`; returns the paths written (per UAV in plan order)."""
    plan_dir = Path(plan_dir)
    if alt_frame not in ALT_FRAMES:
        raise MissionError(f"alt_frame: {alt_frame!r} is not allowed; allowed {', '.join(ALT_FRAMES)}")
    if firmware not in FIRMWARES:
        raise MissionError(f"firmware: {firmware!r} is not allowed; allowed {', '.join(FIRMWARES)}")
    plan_path = plan_dir / "plan.json"
    plan = _load_plan(plan_path)
    try:
        scenario = load_scenario(plan_dir / "scenario.toml")
    except ScenarioError as err:
        raise MissionError(str(err)) from None
    uavs = _check_plan(plan, plan_path, scenario, allow_infeasible)

    files: list[tuple[Path, bytes]] = []
    for i, (raw, uav) in enumerate(uavs):
        files.extend(_export_uav(plan, plan_path, i, raw, uav, scenario, alt_frame, firmware, allow_infeasible))
    try:
        return write_many_atomic(files)
    except OSError as err:
        raise MissionError(f"{err.filename or plan_dir}: cannot write ({err.strerror}); nothing was written") from None


# ---------------------------------------------------------------- plan.json


def _load_plan(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise MissionError(f"{path}: no such file; run `cmpio plan` first to write it")
    return read_json_object(path, "plan")


def _fail(path: Path, key: str, why: str) -> MissionError:
    return MissionError(f"{path}: {key}: {why}")


def _number(path: Path, key: str, val: Any, lo: float, hi: float) -> float:
    if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
        raise _fail(path, key, f"must be a finite number in [{lo:g}, {hi:g}], got {val!r}")
    if not lo <= val <= hi:
        raise _fail(path, key, f"{val:g} is out of range; allowed [{lo:g}, {hi:g}]")
    return float(val)


def _check_plan(plan: dict, path: Path, scenario: Scenario, allow_infeasible: bool) -> list[tuple[dict, Uav]]:
    if plan.get("format") != PLAN_FORMAT:
        raise _fail(path, "format", f"expected {PLAN_FORMAT!r}, got {plan.get('format')!r}")
    if plan.get("version") != PLAN_VERSION:
        raise _fail(path, "version", f"expected {PLAN_VERSION}, got {plan.get('version')!r}")
    if plan.get("mode") not in MODES:
        raise _fail(path, "mode", f"expected one of {', '.join(MODES)}, got {plan.get('mode')!r}")
    if not isinstance(plan.get("feasible"), bool):
        raise _fail(path, "feasible", f"must be true or false, got {plan.get('feasible')!r}")
    if plan["mode"] == "cooperative":
        _number(path, "arrival_time_s", plan.get("arrival_time_s"), 1e-3, 1e7)
    elif plan.get("arrival_time_s") is not None:
        raise _fail(path, "arrival_time_s", "must be null in independent mode")
    if not plan["feasible"] and not allow_infeasible:
        reasons = plan.get("reasons") or []
        why = f" ({'; '.join(str(r) for r in reasons)})" if reasons else ""
        raise _fail(
            path,
            "feasible",
            f"the plan is infeasible{why}; pass --allow-infeasible to write its missions anyway",
        )
    raw_uavs = plan.get("uavs")
    if not isinstance(raw_uavs, list) or not raw_uavs:
        raise _fail(path, "uavs", "must be a non-empty list of UAV entries")
    by_name = {u.name: u for u in scenario.uavs}
    seen: set[str] = set()
    out = []
    for i, raw in enumerate(raw_uavs):
        key = f"uavs[{i}]"
        if not isinstance(raw, dict):
            raise _fail(path, key, "must be an object")
        name = raw.get("name")
        if name not in by_name:
            raise _fail(
                path,
                f"{key}.name",
                f"{name!r} is not a UAV of scenario {scenario.name!r}; allowed {', '.join(by_name)}",
            )
        if name in seen:
            raise _fail(path, f"{key}.name", f"duplicate UAV {name!r}")
        seen.add(name)
        uav = by_name[name]
        wps = raw.get("waypoints_m")
        if not isinstance(wps, list) or len(wps) < 2:
            raise _fail(path, f"{key}.waypoints_m", "must be a list of at least 2 points [x, y, z] (start ... target)")
        for j, w in enumerate(wps):
            if not isinstance(w, list) or len(w) != 3:
                raise _fail(path, f"{key}.waypoints_m[{j}]", f"must be [x, y, z] in metres, got {w!r}")
            for c, val in enumerate(w):
                _number(path, f"{key}.waypoints_m[{j}][{c}]", val, -1e7, 1e7)
        for which, j, ref in (("start", 0, uav.start_m), ("target", len(wps) - 1, uav.target_m)):
            if math.dist(wps[j], ref) > START_TARGET_TOLERANCE_M:
                raise _fail(
                    path,
                    f"{key}.waypoints_m[{j}]",
                    f"{wps[j]} is not the scenario's {which} "
                    f"{list(ref)} of {name} (within {START_TARGET_TOLERANCE_M:g} m)",
                )
        if not isinstance(raw.get("feasible", True), bool):
            raise _fail(path, f"{key}.feasible", f"must be true or false, got {raw.get('feasible')!r}")
        if raw.get("feasible") is False and not allow_infeasible:
            raise _fail(
                path,
                f"{key}.feasible",
                f"{name}'s path is infeasible ({raw.get('violations')}); pass "
                "--allow-infeasible to write its missions anyway",
            )
        prof = uav.profile
        speed = raw.get("speed_mps")
        if isinstance(speed, bool) or not isinstance(speed, int | float) or not math.isfinite(speed):
            raise _fail(path, f"{key}.speed_mps", f"must be a number in [{prof.min_mps:g}, {prof.max_mps:g}]")
        if not prof.min_mps <= speed <= prof.max_mps and not allow_infeasible:
            raise _fail(
                path,
                f"{key}.speed_mps",
                f"{speed:g} m/s is outside profile {prof.name!r}'s "
                f"[min_mps, max_mps] = [{prof.min_mps:g}, {prof.max_mps:g}]; pass --allow-infeasible "
                "to write the missions anyway (speeds are then clamped)",
            )
        out.append((raw, uav))
    return out


# ---------------------------------------------------------------- one UAV


def _export_uav(
    plan: dict,
    plan_path: Path,
    index: int,
    raw: dict,
    uav: Uav,
    scenario: Scenario,
    alt_frame: str,
    firmware: str,
    allow_infeasible: bool,
) -> list[tuple[Path, bytes]]:
    prof = uav.profile
    key = f"uavs[{index}]"
    wps = np.array(raw["waypoints_m"], dtype=float)
    reasons: list[str] = []
    try:
        if plan["mode"] == "cooperative":
            arrival = float(plan["arrival_time_s"])
            sol = solve_common_airspeed(
                wps,
                arrival,
                prof.min_mps,
                prof.max_mps,
                prof.max_bank_deg,
                TARGET_ACCEPTANCE_RADIUS_M,
                ARDUPLANE_MAX_RADIUS_M,
            )
            speed, feasible = sol.speed_mps, sol.feasible
            if not feasible:
                if not allow_infeasible:
                    raise _fail(
                        plan_path,
                        f"{key}.waypoints_m",
                        f"{uav.name}: {sol.reason}; allowed airspeeds "
                        f"[{prof.min_mps:g}, {prof.max_mps:g}] m/s; pass --allow-infeasible to write "
                        "the missions anyway (speeds are then clamped)",
                    )
                reasons.append(sol.reason)
        else:
            speed = round(min(max(float(raw["speed_mps"]), prof.min_mps), prof.max_mps), 6)
            feasible = True
            arrival = None
        speeds = np.full(len(wps) - 1, speed)
        built = build_mission(scenario.origin, scenario.terrain, prof, wps, speeds, alt_frame)
        if arrival is None:  # independent: the UAV's own arrival at its speed
            arrival = built.path.arrival_s
    except ValueError as err:  # geometry the timing model cannot fly (e.g. a vertical leg)
        if isinstance(err, MissionError):
            raise
        raise _fail(plan_path, f"{key}.waypoints_m", f"{uav.name}: {err}") from None
    if not prof.min_mps <= raw["speed_mps"] <= prof.max_mps:
        feasible = False
        reasons.append(f"plan speed_mps {raw['speed_mps']:g} is outside [{prof.min_mps:g}, {prof.max_mps:g}]")
    if not plan["feasible"]:
        feasible = False
        reasons.append("the plan is infeasible: " + "; ".join(str(r) for r in plan.get("reasons") or []))
    if raw.get("feasible") is False:
        feasible = False
        reasons.append(f"{uav.name}'s path is infeasible: {raw.get('violations')}")

    out_dir = plan_path.parent
    wpl_path = out_dir / f"{uav.name}.waypoints"
    plan_file = out_dir / f"{uav.name}.plan"
    validate_mission(built.mission, prof, scenario.origin.base_altitude_msl_m, str(wpl_path))
    wpl_bytes = format_waypoints(built.mission)
    plan_bytes = format_plan(built.mission, FIRMWARES[firmware], float(speeds[0]))
    # Read what we are about to write: the files must say exactly what was built and validated.
    for data, parse, where in ((wpl_bytes, parse_waypoints, wpl_path), (plan_bytes, parse_plan, plan_file)):
        if parse(data, where) != built.mission:
            raise MissionError(f"{where}: internal error: the written file does not read back as built")
    schedule = schedule_dict(plan, uav, built, arrival, feasible, reasons, alt_frame, firmware)
    sched_bytes = (json.dumps(schedule, indent=2, allow_nan=False) + "\n").encode("utf-8")
    return [
        (wpl_path, wpl_bytes),
        (plan_file, plan_bytes),
        (out_dir / f"{uav.name}.schedule.json", sched_bytes),
    ]


def schedule_dict(
    plan: dict,
    uav: Uav,
    built: BuiltMission,
    arrival_s: float,
    feasible: bool,
    reasons: list[str],
    alt_frame: str,
    firmware: str,
) -> dict[str, Any]:
    """The `<name>.schedule.json` content; schema in MODEL.md. Times are seconds after the release."""
    path = built.path
    seqs = built.waypoint_seq
    legs = []
    for k in range(len(seqs) - 1):
        legs.append(
            {
                "from_seq": seqs[k],
                "to_seq": seqs[k + 1],
                "speed_mps": float(path.speeds_mps[k]),
                "flown_length_m": _r(path.leg_flown_m[k]),
                "start_s": _r(path.eta_s[k]),
                "end_s": _r(path.eta_s[k + 1]),
            }
        )
    waypoints = []
    for k, seq in enumerate(seqs):
        waypoints.append(
            {
                "seq": seq,
                "eta_s": _r(path.eta_s[k]),
                "acceptance_radius_m": built.acceptance_m[k],
                "turn_deg": _r(path.turn_deg[k]),
                "turn_radius_m": _r(path.turn_radius_m[k]),
                "fly_by_switch_m": _r(path.fly_by_switch_m[k]),
                "switch_distance_m": _r(path.switch_m[k]),
                "late_turn_extra_m": _r(path.late_turn_extra_m[k]),
                "bank_required_deg": _r(path.bank_required_deg[k]),
            }
        )
    predicted = path.arrival_s
    warnings = []
    for k, seq in enumerate(seqs[1:-1], start=1):
        if path.late_turn_extra_m[k] > 0:
            warnings.append(
                f"seq {seq}: the {path.turn_deg[k]:.0f} deg turn needs a {path.fly_by_switch_m[k]:.0f} m fly-by "
                f"switch distance, more than ArduPlane's {ARDUPLANE_MAX_RADIUS_M:g} m acceptance radius; "
                f"scheduled as a late turn, {path.late_turn_extra_m[k]:.0f} m longer"
            )
        if path.bank_required_deg[k] > uav.profile.max_bank_deg + 1e-6:
            warnings.append(
                f"seq {seq}: the legs around this {path.turn_deg[k]:.0f} deg turn are too short for a fly-by at "
                f"max_bank_deg; it needs {path.bank_required_deg[k]:.0f} deg of bank"
            )
    return {
        "format": SCHEDULE_FORMAT,
        "version": SCHEDULE_VERSION,
        "name": uav.name,
        "scenario": plan.get("scenario"),
        "mode": plan["mode"],
        "arrival_time_s": _r(arrival_s),
        "feasible": feasible,
        "reasons": reasons,
        "warnings": warnings,
        "alt_frame": alt_frame,
        "firmware": firmware,
        "home": {"lat_deg": built.home_lla[0], "lon_deg": built.home_lla[1], "alt_amsl_m": built.home_lla[2]},
        "release": {"seq": seqs[0], "t_s": 0.0, "position_m": [float(c) for c in uav.start_m]},
        "target_acceptance_radius_m": TARGET_ACCEPTANCE_RADIUS_M,
        "loiter": {"seq": len(built.mission.items) - 1, "radius_m": built.loiter_radius_m},
        "legs": legs,
        "waypoints": waypoints,
        "polyline_length_m": _r(path.polyline_length_m),
        "flown_length_m": _r(path.flown_length_m),
        "predicted_arrival_s": _r(predicted),
        "arrival_error_s": _r(predicted - arrival_s),
    }


def _r(x: float) -> float:
    """Schedule numbers at 1 mm / 1 ms: readable, and deterministic across platforms."""
    return round(float(x), 3)
