"""`<name>.schedule.json` version 2: what the mission file will make the UAV do, and when.

Times are seconds after the common route start (t = 0: the UAV reaches its route start S), 1 ms;
lengths 1 mm. Schema in docs/reference/files.md ("`<name>.schedule.json`"); `mission.reader.read_schedule` checks it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mission.build import BuiltMission
from mission.circles import Circle
from mission.hold import Hold
from mission.items import ARDUPLANE_MAX_RADIUS_M
from mission.reader import SCHEDULE_FORMAT, SCHEDULE_VERSION
from mission.route_timing import TARGET_ACCEPTANCE_RADIUS_M, leg_mean_alt_amsl_m
from planner.world.scenario import Uav


@dataclass(frozen=True)
class StartTiming:
    hold: Hold
    run_in_s: float
    start_time_utc: str | None
    parm_file: str | None  # None: no .parm (PX4)


def operator_text(name: str, built: BuiltMission, start: StartTiming) -> str:
    """What the operator does to fly this UAV's part of the common start."""
    load = f"load {start.parm_file} (MAVProxy `param load {start.parm_file}`), " if start.parm_file else ""
    when = f" ({start.start_time_utc})" if start.start_time_utc else ""
    return (
        f"{load}upload {name}.waypoints (or {name}.plan), take off in AUTO: {name} climbs to the hold "
        f"altitude and circles ({start.hold.circle.direction}) around the hold centre H at mission item "
        f"{built.hold_seq}; release it with MISSION_SET_CURRENT {built.release_seq} when it crosses the gate "
        f"heading along its first leg, {start.run_in_s:.1f} s (release_time_s) before the common route start{when}; "
        "`cmpio fly --engine ardupilot` does this automatically in SITL"
    )


def schedule_dict(
    plan: dict,
    uav: Uav,
    built: BuiltMission,
    start: StartTiming,
    end_loiter: Circle,
    arrival_s: float,
    feasible: bool,
    reasons: list[str],
    warnings: list[str],
    alt_frame: str,
    firmware: str,
    base_altitude_msl_m: float,
    temperature_offset_k: float,
    wind: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The schedule content (see the module docstring)."""
    route = built.route
    path = route.path
    seqs = built.waypoint_seq
    mean_alt = leg_mean_alt_amsl_m(route.waypoints_m, base_altitude_msl_m)
    legs = []
    for k in range(len(seqs) - 1):
        legs.append(
            {
                "from_seq": seqs[k],
                "to_seq": seqs[k + 1],
                "speed_tas_mps": _r(route.tas_mps[k]),
                "speed_eas_mps": float(route.eas_mps[k]),
                "mean_alt_amsl_m": _r(mean_alt[k]),
                "flown_length_m": _r(path.leg_flown_m[k]),
                "ground_speed_mps": _r(path.ground_speed_mps[k]),
                "wind_mps": [_r(path.wind_mps[k, 0]), _r(path.wind_mps[k, 1])],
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
                "acceptance_radius_m": float(route.acceptance_m[k]),
                "turn_deg": _r(path.turn_deg[k]),
                "turn_radius_m": _r(path.turn_radius_m[k]),
                "fly_by_switch_m": _r(path.fly_by_switch_m[k]),
                "switch_distance_m": _r(path.switch_m[k]),
                "late_turn_extra_m": _r(path.late_turn_extra_m[k]),
                "bank_required_deg": _r(path.bank_required_deg[k]),
            }
        )
    warnings = list(warnings)
    for k, seq in enumerate(seqs[1:-1], start=1):
        if path.fly_by_switch_m[k] > ARDUPLANE_MAX_RADIUS_M:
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
    hold = start.hold
    predicted = path.arrival_s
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
        "temperature_offset_k": temperature_offset_k,
        "wind": wind if wind is not None else {"from_deg": 0.0, "speed_mps": 0.0, "layers": []},
        "parameter_file": start.parm_file,
        "home": {"lat_deg": built.home_lla[0], "lon_deg": built.home_lla[1], "alt_amsl_m": built.home_lla[2]},
        "start": {
            "hold_seq": built.hold_seq,
            "release_seq": built.release_seq,
            "route_start_seq": seqs[0],
            "hold_centre_m": [_r(c) for c in hold.circle.centre_m],
            "hold_radius_m": hold.circle.radius_m,
            "hold_radius_written_m": built.hold_radius_written_m,
            "hold_direction": hold.circle.direction,
            "gate_m": [_r(c) for c in hold.gate_m],
            "run_in_m": hold.run_in_m,
            "run_in_s": _r(start.run_in_s),
            "release_time_s": _r(-start.run_in_s),
            "hold_speed_eas_mps": built.hold_eas_mps,
            "start_time_utc": start.start_time_utc,
            "operator": operator_text(uav.name, built, start),
        },
        "target_acceptance_radius_m": TARGET_ACCEPTANCE_RADIUS_M,
        "loiter": {
            "seq": built.loiter_seq,
            "centre_m": [_r(c) for c in end_loiter.centre_m],
            "radius_m": end_loiter.radius_m,
            "radius_written_m": built.loiter_radius_written_m,
            "direction": end_loiter.direction,
        },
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
