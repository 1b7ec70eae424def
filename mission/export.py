"""`plan.json` + `scenario.toml` -> per UAV `<name>.waypoints`, `<name>.plan`, `<name>.schedule.json` and
(ArduPilot) `<name>.parm`.

`export_missions` is what `cmpio plan` and `cmpio mission DIR` call. It reads and checks the plan,
chooses each UAV's common true airspeed so that its fly-by path, flown in the scenario's forecast wind,
reaches the target at the plan's common arrival time T (independent mode: the plan's cruise speed, the
UAV's own arrival time) and writes it as EAS items per leg (`mission.route_timing`); places every UAV's
hold and end loiter apart from the others' (`mission.hold`, `mission.end_loiter`); then builds,
validates, reads back and only then writes every file of every UAV at once (all or nothing). Every
problem is a `MissionError` with one line naming the file, the key and the allowed range.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mission.build import ALT_FRAMES, build_mission
from mission.circles import Circle
from mission.end_loiter import (
    ENTRY_S,
    TOLERANCE_MAX_S,
    EndRequest,
    Keepout,
    place_end_loiters,
    skew_tolerance_s,
    stack_offsets_m,
)
from mission.geofence import build_fence
from mission.hold import (
    HOLD_ALTITUDE_MARGIN_M,
    OUTSIDE_AREAS,
    Hold,
    HoldRequest,
    Stacking,
    first_leg_heading,
    hold_speed_band_tas_mps,
    loiter_radius_m,
    place_holds,
)
from mission.items import AUTOPILOT_ARDUPILOTMEGA, AUTOPILOT_PX4, MissionError
from mission.parm import format_parm, parse_parm, vehicle_parameters
from mission.precheck import validate_mission, validate_start_time
from mission.qgc_plan import format_plan, parse_plan, parse_plan_fence
from mission.reader import plan_digest
from mission.route_timing import RouteTiming, eas_for_tas_mps, route_for_tas, solve_route_speed
from mission.schedule import StartTiming, schedule_dict
from mission.vertical_profile import climb_limits_of, rate_limited_legs
from mission.wpl import format_waypoints, parse_waypoints
from planner.files.atomic import json_bytes
from planner.files.folder import PlanFolder, as_folder
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import geodetic_to_local, true_to_local_en
from planner.world.scenario import Scenario, Uav
from planner.world.terrain import terrain_height_m
from planner.world.wind_triangle import climbing_ground_speed_mps

# The end loiter is flown at the last leg's speed, 25 % above its minimum turn radius (about 25 deg of
# bank for a 30 deg limit: room for gusts in an unlimited loiter).
END_LOITER_RADIUS_FACTOR = 1.25
FIRMWARES = {"ardupilot": AUTOPILOT_ARDUPILOTMEGA, "px4": AUTOPILOT_PX4}
START_TARGET_TOLERANCE_M = 0.01  # the plan's first/last waypoint must be the scenario's start/target


@dataclass(frozen=True)
class _UavRoute:
    raw: dict
    uav: Uav
    route: RouteTiming
    arrival_s: float
    feasible: bool
    reasons: list[str]


def export_missions(
    plan_dir: Path | PlanFolder,
    alt_frame: str = "relative",
    firmware: str = "ardupilot",
    allow_infeasible: bool = False,
    start_time_utc: str | None = None,
    say: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write `<name>.waypoints`, `<name>.plan`, `<name>.schedule.json` and, for ArduPilot, `<name>.parm`
    for every UAV of `plan_dir/plan.json` into `plan_dir`; returns the paths written (per UAV in plan
    order). `start_time_utc`: ISO-8601 UTC time of the common route start (t = 0), written in every
    schedule; it must lie in the future. `say(text)`: told once every input is checked, before the
    phases and the files are built (the long part)."""
    folder = as_folder(plan_dir, MissionError)
    plan_dir = folder.path
    if alt_frame not in ALT_FRAMES:
        raise MissionError(f"alt_frame: {alt_frame!r} is not allowed; allowed {', '.join(ALT_FRAMES)}")
    if firmware not in FIRMWARES:
        raise MissionError(f"firmware: {firmware!r} is not allowed; allowed {', '.join(FIRMWARES)}")
    start_utc = None if start_time_utc is None else validate_start_time(start_time_utc)
    plan_path = plan_dir / "plan.json"
    plan = folder.plan(MissionError)  # the checks every command shares (planner/files/plan_file.py)
    scenario_path = plan_dir / "scenario.toml"
    scenario = folder.scenario(MissionError)
    if say is not None:
        say(
            f"missions: {len(plan['uavs'])} UAVs of {scenario.name}: phases (holds, run-ins, end loiters) and "
            f"{firmware} mission files ({alt_frame} altitudes) ..."
        )
    files = mission_files(plan, plan_path, scenario, scenario_path, plan_digest(folder), alt_frame, firmware,
                          allow_infeasible, start_utc)  # fmt: skip
    try:
        return folder.write(files)
    except OSError as err:
        where = err.filename or plan_dir
        raise MissionError(f"{where}: cannot write ({err.strerror}); no mission file was written") from None


def mission_problem(
    plan: dict,
    plan_path: Path,
    scenario: Scenario,
    scenario_path: Path,
    alt_frame: str = "relative",
    firmware: str = "ardupilot",
    start_time_utc: str | None = None,
) -> tuple[str | None, list[tuple[Path, bytes]]]:
    """(why the missions of a feasible `plan`, plan.json's content, cannot be written, or None; and the
    files, built, validated and read back, ready to write): the planner's last stage (`cmpio plan`), so
    that a plan is reported feasible only when `cmpio mission` writes its files. It builds and checks every
    file exactly as `export_missions` does, in memory, with the digest of `plan` as plan.json will hold it."""
    try:
        start_utc = None if start_time_utc is None else validate_start_time(start_time_utc)
        digest = hashlib.sha256(json_bytes(plan)).hexdigest()
        return None, mission_files(plan, plan_path, scenario, scenario_path, digest, alt_frame, firmware, False,
                                   start_utc)  # fmt: skip
    except MissionError as err:
        return str(err), []


def mission_files(
    plan: dict,
    plan_path: Path,
    scenario: Scenario,
    scenario_path: Path,
    plan_sha256: str,
    alt_frame: str = "relative",
    firmware: str = "ardupilot",
    allow_infeasible: bool = False,
    start_utc: str | None = None,
) -> list[tuple[Path, bytes]]:
    """Every file of every UAV, built, validated and read back, not yet written: [(path, bytes)]."""
    if alt_frame not in ALT_FRAMES:
        raise MissionError(f"alt_frame: {alt_frame!r} is not allowed; allowed {', '.join(ALT_FRAMES)}")
    if firmware not in FIRMWARES:
        raise MissionError(f"firmware: {firmware!r} is not allowed; allowed {', '.join(FIRMWARES)}")
    uavs = _check_plan(plan, plan_path, scenario, allow_infeasible)
    routes = [_route(plan, plan_path, i, raw, uav, scenario, allow_infeasible) for i, (raw, uav) in enumerate(uavs)]
    holds, ends, warnings = _start_and_end(routes, scenario, scenario_path, allow_infeasible)
    for r in routes:  # legs the autopilot's climb or sink limit makes it fly below or above the plan
        limits = climb_limits_of(r.uav.profile)
        if limits is not None:
            warnings[r.uav.name].extend(rate_limited_legs(r.route.waypoints_m, r.route.tas_mps, limits))
        long_route = _long_route_warning(r.arrival_s, scenario)
        if long_route:
            warnings[r.uav.name].append(long_route)

    files: list[tuple[Path, bytes]] = []
    for i, r in enumerate(routes):
        start = StartTiming(holds[i], _run_in_s(r.route, holds[i], scenario), start_utc,
                            f"{r.uav.name}.parm" if firmware == "ardupilot" else None)  # fmt: skip
        files.extend(_files(plan, plan_path, i, r, start, ends[i], warnings[r.uav.name], scenario, alt_frame,
                            firmware, plan_sha256))  # fmt: skip
    return files


# ---------------------------------------------------------------- plan.json


def _fail(path: Path, key: str, why: str) -> MissionError:
    return MissionError(f"{path}: {key}: {why}")


def _check_plan(plan: dict, path: Path, scenario: Scenario, allow_infeasible: bool) -> list[tuple[dict, Uav]]:
    if not plan["feasible"] and not allow_infeasible:
        reasons = plan.get("reasons") or []
        why = f" ({'; '.join(str(r) for r in reasons)})" if reasons else ""
        raise _fail(
            path,
            "feasible",
            f"the plan is infeasible{why}; pass --allow-infeasible to write its missions anyway",
        )
    raw_uavs = plan["uavs"]
    by_name = {u.name: u for u in scenario.uavs}
    out = []
    for i, raw in enumerate(raw_uavs):
        key = f"uavs[{i}]"
        name = raw["name"]
        if name not in by_name:
            raise _fail(
                path,
                f"{key}.name",
                f"{name!r} is not a UAV of scenario {scenario.name!r}; allowed {', '.join(by_name)}",
            )
        uav = by_name[name]
        wps = raw["waypoints_m"]
        for which, j, ref in (("start", 0, uav.start_m), ("target", len(wps) - 1, uav.target_m)):
            if math.dist(wps[j], ref) > START_TARGET_TOLERANCE_M:
                raise _fail(
                    path,
                    f"{key}.waypoints_m[{j}]",
                    f"{wps[j]} is not the scenario's {which} "
                    f"{list(ref)} of {name} (within {START_TARGET_TOLERANCE_M:g} m)",
                )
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


# ---------------------------------------------------------------- one UAV's route


def _route(
    plan: dict, plan_path: Path, index: int, raw: dict, uav: Uav, scenario: Scenario, allow_infeasible: bool
) -> _UavRoute:
    """The common TAS, its EAS items and their timing (see mission.route_timing)."""
    prof = uav.profile
    key = f"uavs[{index}]"
    wps = np.array(raw["waypoints_m"], dtype=float)
    dt_k = scenario.atmosphere.temperature_offset_k
    reasons: list[str] = []
    try:
        if plan["mode"] == "cooperative":
            arrival = float(plan["arrival_time_s"])
            sol, route = solve_route_speed(
                wps,
                arrival,
                prof.min_mps,
                prof.max_mps,
                prof.max_bank_deg,
                scenario.origin,
                dt_k,
                scenario.wind,
                climb_limits_of(prof),
            )
            feasible = sol.feasible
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
            speed = min(max(float(raw["speed_mps"]), prof.min_mps), prof.max_mps)
            route = route_for_tas(
                wps,
                speed,
                prof.min_mps,
                prof.max_mps,
                prof.max_bank_deg,
                scenario.origin,
                dt_k,
                scenario.wind,
                climb_limits_of(prof),
            )
            feasible = True
            arrival = route.path.arrival_s  # independent: the UAV's own arrival at its speed
    except ValueError as err:  # geometry the timing model cannot fly (e.g. a vertical leg)
        if isinstance(err, MissionError):
            raise
        raise _fail(plan_path, f"{key}.waypoints_m", f"{uav.name}: {err}") from None
    if not math.isfinite(route.path.arrival_s):
        raise _fail(
            plan_path,
            f"{key}.waypoints_m",
            f"{uav.name}: the forecast wind of scenario.toml [wind] does "
            f"not let it hold its track on every leg at {float(route.tas_mps.max()):.2f} m/s TAS; allowed "
            f"airspeeds [{prof.min_mps:g}, {prof.max_mps:g}] m/s",
        )
    if not prof.min_mps <= raw["speed_mps"] <= prof.max_mps:
        feasible = False
        reasons.append(f"plan speed_mps {raw['speed_mps']:g} is outside [{prof.min_mps:g}, {prof.max_mps:g}]")
    if not plan["feasible"]:
        feasible = False
        reasons.append("the plan is infeasible: " + "; ".join(str(r) for r in plan.get("reasons") or []))
    if raw.get("feasible") is False:
        feasible = False
        reasons.append(f"{uav.name}'s path is infeasible: {raw.get('violations')}")
    return _UavRoute(raw, uav, route, arrival, feasible, reasons)


# ---------------------------------------------------------------- holds and end loiters of all UAVs


def _start_and_end(
    routes: list[_UavRoute], scenario: Scenario, scenario_path: Path, allow_infeasible: bool
) -> tuple[list[Hold], list[Circle], dict[str, list[str]]]:
    ms = scenario.mission
    holds_req, ends_req = [], []
    for r in routes:
        p, prof = r.route.waypoints_m, r.uav.profile
        # The hold is sized for the fastest speed of the phase lock's band: a circle sized for the first
        # leg's speed cannot be flown at the band's top within the bank limit, the aircraft drifts
        # outwards and falls behind the lock (measured in SITL: 429 m hold, 51 m/s, 7.6 s late). In wind
        # for its highest ground speed, that TAS + the forecast wind speed there.
        fastest = hold_speed_band_tas_mps(float(r.route.tas_mps[0]), prof)[1]
        hold_wind = _wind_speed_mps(scenario, [p[0, 2]])
        holds_req.append(HoldRequest(r.uav.name, p[0], first_leg_heading(p),
                                     loiter_radius_m(fastest, prof.max_bank_deg, ms.hold_radius_factor, hold_wind),
                                     prof, float(r.route.tas_mps[0])))  # fmt: skip
        last = p[-1, :2] - p[-2, :2]
        # The end loiter likewise, for the wind at the levels the stack may give it.
        levels = [p[-1, 2]]
        if ms.end_loiter == "stacked":
            levels = [p[-1, 2] + dz for dz in stack_offsets_m(ms.loiter_stack_m, len(routes))]
        ends_req.append(EndRequest(r.uav.name, p[-1], last / np.linalg.norm(last),
                                   loiter_radius_m(float(r.route.tas_mps[-1]), prof.max_bank_deg,
                                                   END_LOITER_RADIUS_FACTOR, _wind_speed_mps(scenario, levels)),
                                   prof))  # fmt: skip
    holds, hold_problems = place_holds(holds_req, ms.run_in_m, scenario.cooperation.early_separation_m,
                                       scenario.terrain, scenario.margins.separation_m,
                                       hold_stacking(scenario, routes))  # fmt: skip
    if hold_problems and not allow_infeasible:  # refused on its holds: said before the end loiters are placed
        _refuse(scenario_path, "mission.run_in_m", hold_problems[0][1])
    speeds = [float(r.route.tas_mps[-1]) for r in routes]  # the last legs' TAS, the end loiters' entry speed
    d = scenario.cooperation.late_separation_m
    keepout = Keepout(scenario.wind_zones, scenario.margins.wind_zone_m)
    ends, end_problems = place_end_loiters(ends_req, ms.end_loiter, ms.loiter_stack_m, d, scenario.terrain,
                                           speeds, keepout)  # fmt: skip
    warnings: dict[str, list[str]] = {r.uav.name: [] for r in routes}
    tight = [row for row in skew_tolerance_s(ends_req, ends, speeds, d) if row[2] < SKEW_WARN_S]
    if tight:
        other = "spread" if ms.end_loiter == "stacked" else "stacked"
        alt, _ = place_end_loiters(ends_req, other, ms.loiter_stack_m, d, scenario.terrain, speeds, keepout)
        alt_a, alt_b, alt_t, _ = min(skew_tolerance_s(ends_req, alt, speeds, d), key=lambda row: row[2])
        alt_text = f"{_skew_text(alt_t)} (its tightest pair, {alt_a} and {alt_b})"
        for a, b, tolerated, closest in tight:
            if tolerated < 0:  # d broken on a perfect schedule: refused like a static clash (96 UAVs, JSBSim)
                why = (
                    f"{a} and {b} come {closest:.0f} m close in the first {ENTRY_S:.0f} s on their end loiters "
                    f"even if they arrive at the same instant (d = {d:g} m) in every entry direction and level "
                    f'order tried; [mission] end_loiter = "{other}" tolerates {alt_text} here'
                )
                end_problems.append(([a, b], why))
                continue
            why = (
                f"{a} and {b} keep d = {d:g} m in the first {ENTRY_S:.0f} s on their end loiters only if they "
                f"arrive within {tolerated:.2f} s of each other (mission files alone fly 0.1-1.9 s apart in "
                f'ArduPlane SITL); [mission] end_loiter = "{other}" tolerates {alt_text} here'
            )
            warnings[a].append(why)
            warnings[b].append(why)
    for key, problems in (("mission.run_in_m", hold_problems), ("mission.end_loiter", end_problems)):
        for names, why in problems:
            if not allow_infeasible:
                _refuse(scenario_path, key, why)
            for n in names:
                warnings[n].append(why)
    return holds, ends, warnings


def _refuse(scenario_path: Path, key: str, why: str) -> None:
    named = "launch_area" if OUTSIDE_AREAS in why else key  # the key the reason is about
    raise MissionError(
        f"{scenario_path}: {named}: {why}; pass --allow-infeasible to write the missions anyway "
        "(the schedules then warn)"
    )


# The entry into a hold swings this far outside the circle: a full-throttle climb-out (a vehicle without an
# airspeed sensor, for which TKOFF_OPTIONS 1 does not govern the throttle) ended at 74-94 m/s and swung
# 700 m out in ArduPlane SITL (plateau_3uav_paper, 2026-12-22); governed, 480 m. The larger one is taken.
HOLD_ENTRY_SWING_M = 700.0
HOLD_CLIMB_OUT_DEG = 11.0  # the takeoff's 15 deg pitch climbed 360 m over 1.8 km in SITL
MAX_HOLD_LEVELS = 6


def hold_stacking(scenario: Scenario, routes: list[_UavRoute]) -> Stacking:
    """Where holds may go besides their sides and run-ins (docs/phases.md): levels d + margins.separation_m
    apart (the end loiters' stack rule: what the plan allows two UAVs at their closest, plus the margin
    that covers the autopilots' altitude hold, 20 m in SITL), as many as fit under the lowest ceiling
    above the highest start with HOLD_ALTITUDE_MARGIN_M to spare; the entries' swing and climb-out; the
    wind zones with margins.wind_zone_m; the flight space and the launch area, where the scenario states one."""
    step = scenario.cooperation.late_separation_m + scenario.margins.separation_m
    room = min(r.uav.profile.ceiling_m - float(r.route.waypoints_m[0, 2]) for r in routes) - HOLD_ALTITUDE_MARGIN_M
    levels = max(0, min(MAX_HOLD_LEVELS, math.floor(room / step))) if step > 0 else 0
    return Stacking(
        levels=levels,
        step_m=step,
        swing_m=HOLD_ENTRY_SWING_M,
        climb_deg=HOLD_CLIMB_OUT_DEG,
        max_dive_deg=min(r.uav.profile.max_dive_deg for r in routes),
        zones=scenario.wind_zones,
        zone_margin_m=scenario.margins.wind_zone_m,
        areas=_start_areas(scenario),
    )


def _start_areas(scenario: Scenario) -> tuple[tuple[float, float, float, float], ...]:
    """The flight space and the launch area, where the scenario states one (else (): not bounded)."""
    if scenario.launch_area is None:
        return ()
    sp = scenario.space
    return ((0.0, sp.x_max_m, 0.0, sp.y_max_m), scenario.launch_area.box)


# How closely an autopilot holds the commanded airspeed over a whole route, as a fraction: ArduPlane
# SITL flew 0.11-0.15 m/s TAS off its demand at 50 m/s (0.22-0.30 %, sign drawn per vehicle and
# flight from its EKF3 vertical-velocity bias; docs/validation.md, "crosswind_75km, measured leg by leg").
SPEED_HOLD_FRACTION = 0.003


def _long_route_warning(arrival_s: float, scenario) -> str | None:
    """A route so long that the autopilot's airspeed error alone can take a UAV past the arrival check."""
    reach_s = SPEED_HOLD_FRACTION * arrival_s
    allowed = scenario.flight.max_arrival_error_s
    if not math.isfinite(arrival_s) or reach_s <= allowed:
        return None
    return (
        f"the route takes {arrival_s:.0f} s; an autopilot holds its airspeed to about "
        f"+-{100 * SPEED_HOLD_FRACTION:.1f} % (ArduPlane SITL: 0.11-0.15 m/s TAS), so from the mission files "
        f"alone it can arrive {reach_s:.1f} s off T, more than [flight] max_arrival_error_s = {allowed:g} s: "
        "fly it with schedule keeping (cmpio fly --keep-schedule; on a real vehicle the ground station's "
        "speed trims) or plan shorter routes"
    )


SKEW_WARN_S = 2.0  # end loiters that tolerate less arrival skew than this are warned about


def _skew_text(tolerated_s: float) -> str:
    if tolerated_s >= TOLERANCE_MAX_S:
        return f"{TOLERANCE_MAX_S:g} s or more"
    return f"{tolerated_s:.2f} s" if tolerated_s >= 0 else "no skew at all"


def _wind_speed_mps(scenario: Scenario, z_m: list[float]) -> float:
    """The strongest forecast wind speed at the local heights z_m (0 in a calm forecast)."""
    if scenario.wind.is_calm:
        return 0.0
    alt = scenario.origin.base_altitude_msl_m + np.asarray(z_m, dtype=float)
    return float(np.max(np.hypot(*scenario.wind.vector_mps(alt).T)))


def _run_in_s(route: RouteTiming, hold: Hold, scenario: Scenario) -> float:
    """The run-in G -> S at the release item's EAS (the first leg's) at the hold altitude, in the forecast
    wind (wind triangle along the run-in's track, which is the first leg's heading, on the run-in's grade:
    `climbing_ground_speed_mps`; level when the hold is at S's altitude). The wind is taken at
    the run-in's mean altitude, as a leg's, in local components at its middle: a raised hold's run-in
    descends to S, and in a wind that changes with height the hold altitude's wind is not the one flown
    (JSBSim, layered_plateau: a 4.5 km run-in descending 126 m lost 1.3 m/s of tailwind and reached S
    1.1 s late). The TAS stays the hold altitude's (EAS held: 0.1 % slower per 40 m lower, < 0.1 s)."""
    alt = scenario.origin.base_altitude_msl_m + hold.gate_m[2]
    tas = float(route.eas_mps[0]) * float(eas2tas(alt, scenario.atmosphere.temperature_offset_k))
    if scenario.wind.is_calm:
        return hold.run_in_m / tas
    run = np.asarray(route.waypoints_m[0], dtype=float) - np.asarray(hold.gate_m, dtype=float)
    horizontal = max(float(np.hypot(run[0], run[1])), 1e-9)
    track = run[:2] / horizontal
    grade = float(run[2]) / horizontal  # a raised hold's run-in descends
    middle = 0.5 * (np.asarray(hold.gate_m, dtype=float) + route.waypoints_m[0])
    wind_alt = scenario.origin.base_altitude_msl_m + float(middle[2])
    wind = true_to_local_en(scenario.origin, middle, scenario.wind.vector_mps(wind_alt))[0]
    gs = float(climbing_ground_speed_mps(tas, grade, track, wind))
    if not gs > 0:
        raise MissionError(
            f"scenario.toml: wind: the forecast wind at the hold altitude does not let the run-in "
            f"to the route start be flown at {tas:.1f} m/s TAS"
        )
    return hold.run_in_m / gs


# ---------------------------------------------------------------- one UAV's files


def _files(
    plan: dict,
    plan_path: Path,
    index: int,
    r: _UavRoute,
    start: StartTiming,
    end_loiter: Circle,
    warnings: list[str],
    scenario: Scenario,
    alt_frame: str,
    firmware: str,
    plan_sha256: str,
) -> list[tuple[Path, bytes]]:
    uav, prof, route = r.uav, r.uav.profile, r.route
    base = scenario.origin.base_altitude_msl_m
    dt_k = scenario.atmosphere.temperature_offset_k
    hold = start.hold.circle
    hold_eas = float(eas_for_tas_mps(float(route.tas_mps[0]), np.array([base + hold.centre_m[2]]), dt_k,
                                     prof.min_mps, prof.max_mps)[0])  # fmt: skip
    built = build_mission(scenario.origin, scenario.terrain, route, hold, hold_eas, end_loiter, dt_k, alt_frame)

    highest = base + max(float(route.waypoints_m[:, 2].max()), hold.centre_m[2], end_loiter.centre_m[2])
    # The phase lock's airspeeds must lie inside the vehicle's airspeed range too (ArduPlane ignores the rest).
    k_hold = float(eas2tas(base + hold.centre_m[2], dt_k))
    band_tas = hold_speed_band_tas_mps(float(route.tas_mps[0]), prof)
    band_eas = (math.ceil(band_tas[0] / k_hold * 100) / 100, math.floor(band_tas[1] / k_hold * 100) / 100)
    eas_items = [hold_eas, *band_eas, *(float(v) for v in route.eas_mps)]
    params = vehicle_parameters(index, eas_items, float(route.eas_mps[0]),
                                prof.min_mps / float(eas2tas(highest, dt_k)), prof.max_bank_deg,
                                built.loiter_radius_written_m)  # fmt: skip
    out_dir = plan_path.parent
    wpl_path = out_dir / f"{uav.name}.waypoints"
    plan_file = out_dir / f"{uav.name}.plan"

    def ground_amsl_m(lat: float, lon: float) -> float:  # the reference of frame-10 altitudes
        xy = geodetic_to_local(scenario.origin, np.array([[lat, lon, base]]))
        return base + float(terrain_height_m(scenario.terrain, xy[:, 0], xy[:, 1])[0])

    airspeeds = (params["AIRSPEED_MIN"], params["AIRSPEED_MAX"])
    validate_mission(built.mission, prof, base, str(wpl_path), airspeeds, ground_amsl_m)
    wpl_bytes = format_waypoints(built.mission)
    fence, fence_warnings = build_fence(scenario, built.mission, uav.name)
    warnings.extend(fence_warnings)
    plan_bytes = format_plan(built.mission, FIRMWARES[firmware], float(route.eas_mps[0]), fence)
    # Read what we are about to write: the files must say exactly what was built and validated.
    for data, parse, where in ((wpl_bytes, parse_waypoints, wpl_path), (plan_bytes, parse_plan, plan_file)):
        if parse(data, where) != built.mission:
            raise MissionError(f"{where}: internal error: the written file does not read back as built")
    if parse_plan_fence(plan_bytes, plan_file) != fence:
        raise MissionError(f"{plan_file}: internal error: the geofence does not read back as built")
    schedule = schedule_dict(plan, uav, built, start, end_loiter, r.arrival_s, r.feasible, r.reasons, warnings,
                             alt_frame, firmware, base, dt_k, scenario.wind.as_dict())  # fmt: skip
    schedule["start"]["hold_speed_range_eas_mps"] = list(band_eas)
    schedule["plan_sha256"] = plan_sha256
    if not scenario.wind.is_calm:
        # the wind the ground station's phase lock flies the hold in (flightsim.groundstation.release), local components
        w = true_to_local_en(
            scenario.origin, np.asarray(hold.centre_m, dtype=float), scenario.wind.vector_mps(base + hold.centre_m[2])
        )[0]
        schedule["start"]["hold_wind_mps"] = [round(float(w[0]), 3) + 0.0, round(float(w[1]), 3) + 0.0]
    sched_bytes = (json.dumps(schedule, indent=2, allow_nan=False) + "\n").encode("utf-8")
    files = [(wpl_path, wpl_bytes), (plan_file, plan_bytes), (out_dir / f"{uav.name}.schedule.json", sched_bytes)]
    if start.parm_file:
        parm_path = out_dir / start.parm_file
        parm_bytes = format_parm(uav.name, params)
        if parse_parm(parm_bytes, str(parm_path)) != {k: float(v) for k, v in params.items()}:
            raise MissionError(f"{parm_path}: internal error: the written file does not read back as built")
        files.append((parm_path, parm_bytes))
    return files
