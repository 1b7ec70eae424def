"""The report of a flight an engine flew into a log folder of its own (the ArduPlane SITL engine's):
the checks, `flight.json` and the folder put in place as `DIR/<engine name>/`.

    flown = engine.fly(plan, 0, seq, 1.0)               # flightsim/ardupilot/engine.py: Flown.folder
    report = write_sitl_flight(plan_dir, engine.name, plan, flown, keep_schedule=False)
    print(report.table())

The engine hands over its traces, what only it knows (`flown.extra["sitl"]`: the ground station's
execution record and the SITL findings, flightsim/ardupilot/engine.py SitlFlight) and a new folder
beside `DIR/<engine name>/` holding its logs (tlogs, trajectories, SITL's output). Here the traces are
judged by the checks every engine's flight gets (flightsim/engine.py `check`), `flight.json` (the
execution record with the checks' verdict and the findings) is written into that folder, and the folder
replaces `DIR/<engine name>/` in one rename through the plan folder (planner/files/folder.py). Whatever
fails before that rename removes the new folder and leaves the last one in place; the files of the
JSBSim flight in DIR are never touched.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

from flightsim.checks import FlightResult, fmt, pair_lines
from flightsim.engine import Flown, LoadedPlan, check
from flightsim.errors import FlightError
from flightsim.groundstation.execute import EXECUTION_JSON
from flightsim.groundstation.report import what_happened
from flightsim.outputs import flight_dict
from planner.files.atomic import json_bytes
from planner.files.folder import PlanFolder

# flight.json's keys that the checks decide (they replace the worker's own in the execution record)
CHECKED_KEYS = (
    "passed",
    "arrival_spread_s",
    "min_separation_m",
    "reference_time_s",
    "reference_time_source",
    "phase_switch_s",
    "failures",
    "uavs",
    "pairs",
)


@dataclass(frozen=True)
class SitlReport:
    plan_dir: Path
    result: FlightResult | None  # None: the pre-flight said no-go, nothing flew
    written: tuple[Path, ...]
    t0_s: float | None  # the route start, UTC s of the vehicles' (simulated) clock
    waypoint_times: dict  # name -> [(seq, predicted_s, flown_s | None)]
    planned_s: dict  # name -> the schedule's arrival_time_s
    release_latency_s: dict  # name -> simulated s from the ground station's release to the vehicle's jump
    earth_shift_s: dict = field(default_factory=dict)  # name -> SITL's spherical Earth's share of the arrival
    ground_notes: tuple[str, ...] = ()  # items SITL's flat ground reaches
    execution: dict = field(default_factory=dict)  # flight.json as written
    traces: tuple = ()  # what the checks were made from (flightsim/simulate.py Trace, route clock)

    @property
    def passed(self) -> bool:
        return self.result is not None and self.result.passed

    def table(self) -> str:
        """Per UAV: arrival vs plan, clearance, wind-zone time, what happened; per pair: separation; per
        waypoint: the schedule's time beside ArduPlane's; then the failures."""
        if self.result is None:
            pre = self.execution.get("preflight", {})
            lines = [
                f"{n}: {'; '.join(f'{k}: {v}' for k, v in c['checks'].items() if v != 'ok')}" for n, c in pre.items()
            ]
            return "\n".join(["SITL pre-flight NO-GO:", *lines, "FAILED"])
        res = self.result
        vehicles = self.execution.get("vehicles", {})
        lines = [
            f"{'UAV':<10} {'planned s':>9} {'arrival s':>9} {'error s':>7} {'sphere s':>8} {'clear m':>8} "
            f"{'wind s':>7}  what happened"
        ]
        for u in res.uavs:
            what = what_happened(vehicles.get(u.name, {}))
            lines.append(
                f"{u.name:<10} {fmt(u.planned_arrival_s, 1):>9} {fmt(u.arrival_time_s, 1):>9} "
                f"{fmt(u.arrival_error_s, 2):>7} {fmt(self.earth_shift_s.get(u.name), 2):>8} "
                f"{fmt(u.min_clearance_m, 0):>8} {fmt(sum(u.time_in_wind_zones_s), 1):>7}  {what}"
            )
        lines.extend(pair_lines(res, " (loiters included)"))
        lines.append(
            f"arrival spread {fmt(res.arrival_spread_s, 2)} s (of the vehicles that arrived: "
            f"{fmt(self.execution.get('survivors_spread_s'), 2)} s)"
        )
        lines.append(
            "sphere s: what SITL's spherical Earth adds to an arrival flown on the mission files alone (a "
            "real aircraft flies the WGS84 distance; schedule keeping trims it away); the checks use the "
            "flown times as they are"
        )
        lines.append("waypoint times (route clock, s): planned / ArduPlane / difference")
        for name, rows in self.waypoint_times.items():
            cells = [f"{seq}: {p:.1f}/{fmt(f, 1)}/{fmt(None if f is None else f - p, 2)}" for seq, p, f in rows]
            lines.append(f"  {name}: " + ", ".join(cells))
        lines.extend(f"note: {n}" for n in self.ground_notes)
        lines.extend(f"FAIL: {f}" for f in res.failures)
        lines.append("PASSED" if self.passed else "FAILED")
        return "\n".join(lines)


def write_sitl_flight(plan_dir: Path, name: str, plan: LoadedPlan, flown: Flown, keep_schedule: bool) -> SitlReport:
    """Judge the flight, write flight.json into the engine's new folder (`flown.folder`) and put that
    folder in place as DIR/`name`/ (module docstring). The new folder is gone afterwards either way."""
    plan_dir = Path(plan_dir).resolve()
    staged = Path(flown.folder)
    try:
        sitl = flown.extra["sitl"]
        record = dict(sitl.execution)  # the ground station's execution record, in its order
        result = None
        if "uavs" in record and sitl.t0_s is not None:  # else the pre-flight said no-go: nothing to check
            result = check(plan, flown)
            vehicles = {n: "vehicle" for n in plan.planned_by_uav}
            checked = flight_dict(result, plan.scenario.name, vehicles, 1.0, 0)
            for key in CHECKED_KEYS:
                record[key] = checked[key]
        record.update(
            {
                "engine": name,
                "schedule_keeping": bool(keep_schedule),
                "route_start_t0_s": sitl.t0_s,
                **sitl.findings,
            }
        )
        new = PlanFolder(staged, FlightError)
        new.write_one("flight.json", json_bytes(record))
        logs = [
            *new.names(lambda n: n.endswith(".trajectory.csv")),
            *new.names(lambda n: n.endswith(".tlog")),
        ]
        final = PlanFolder(plan_dir, FlightError).replace_folder(name, staged)
    finally:
        if staged.exists():
            shutil.rmtree(staged, ignore_errors=True)
    written = tuple(final / n for n in ("flight.json", *logs, EXECUTION_JSON))
    return SitlReport(
        plan_dir,
        result,
        written,
        sitl.t0_s,
        sitl.waypoint_times,
        sitl.planned_s,
        sitl.release_latency_s,
        sitl.earth_shift_s,
        sitl.ground_notes,
        record,
        tuple(flown.traces),
    )
