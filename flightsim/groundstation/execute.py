"""`cmpio execute DIR --link UAV1=CONN ...`: fly a plan folder's missions on vehicles over MAVLink links.

    report = execute(Path("runs/plateau"), {"UAV1": "udpin:0.0.0.0:14551", ...}, ExecuteOptions(), out_dir)

Steps: open the links (one per distinct connection string; vehicles told apart by sysid); pre-flight
every vehicle and print the go/no-go table (`preflight`); with every vehicle go and the operator's
confirmation, run the operation (`fleet`) with one live line per UAV; then judge the flight from the
received telemetry with the same checks as a simulated one (`report`) and write, into the execution
folder, `execution.json` (checks, releases, events, link losses, separation warnings, the pre-flight
table), one `<UAV>.trajectory.csv` per UAV and one `<UAV>.tlog` (written live while flying, so a
crash of the ground station keeps the telemetry up to that moment).

The SITL engine (`cmpio fly --engine ardupilot`) runs this same function on the links of the SITL
vehicles it starts: one ground station in the code.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from flightsim.checks import fmt, pair_lines
from flightsim.errors import FlightError
from flightsim.groundstation.fleet import Fleet, FleetOptions, FleetResult, to_earliest_gate_s
from flightsim.groundstation.fleet_plan import FleetPlan
from flightsim.groundstation.link import LinkError, LinkHub, f32
from flightsim.groundstation.preflight import VehicleCheck, check_fleet, go_table
from flightsim.groundstation.report import (
    fleet_traces,
    judge,
    survivors_spread_s,
    waypoint_times,
    what_happened,
)
from flightsim.outputs import flight_dict, trajectory_csv
from planner.files.folder import PlanFolder

EXECUTION_JSON = "execution.json"


@dataclass(frozen=True)
class ExecuteOptions:
    fleet: FleetOptions = field(default_factory=FleetOptions)
    check_params: bool = False  # only read and compare the .parm's parameters, never set them
    max_clock_skew_s: float = 1.0
    identify_timeout_s: float = 30.0  # the wait for each vehicle's heartbeat
    start_in_s: float | None = None  # on-board timing: the route start this long after the go (None: estimated)
    engine: str = "execute"  # or "ardupilot" (SITL): named in execution.json


def parse_links(pairs: tuple[str, ...], links_file: Path | None, names: list[str]) -> dict[str, str]:
    """UAV name -> connection string from `--link NAME=CONN` options and a `--links` TOML file
    (`[links]` table or top-level `NAME = "CONN"` keys); every UAV of the plan must have one."""
    out: dict[str, str] = {}
    if links_file is not None:
        try:
            data = tomllib.loads(Path(links_file).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
            raise FlightError(f"{links_file}: cannot read the links file ({err})") from None
        table = data.get("links", data)
        for k, v in table.items():
            if not isinstance(v, str) or not v:
                raise FlightError(f'{links_file}: {k}: a connection string, e.g. "udpin:0.0.0.0:14550"')
            out[k] = v
    for p in pairs:
        name, sep, conn = p.partition("=")
        if not sep or not name or not conn:
            raise FlightError(f"--link {p}: expected NAME=CONNECTION, e.g. --link UAV1=udpin:0.0.0.0:14550")
        out[name] = conn
    unknown = sorted(set(out) - set(names))
    if unknown:
        raise FlightError(f"--link: {', '.join(unknown)} is not a UAV of this plan (its UAVs: {', '.join(names)})")
    missing = [n for n in names if n not in out]
    if missing:
        raise FlightError(f"--link: no link for {', '.join(missing)}; give --link NAME=CONNECTION for every UAV")
    return out


@dataclass
class ExecutionReport:
    out_dir: Path
    checks: list[VehicleCheck]
    go: bool
    result: object | None = None  # FlightResult
    fleet_result: FleetResult | None = None
    written: tuple[Path, ...] = ()
    data: dict = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.result is not None and self.result.passed and not self.data.get("aborted")

    def table(self) -> str:
        if self.result is None:
            return go_table(self.checks)
        res = self.result
        lines = [
            f"{'UAV':<10} {'planned s':>9} {'arrival s':>9} {'error s':>7} {'clear m':>8} {'wind s':>7}  what happened"
        ]
        for u in res.uavs:
            v = self.data["vehicles"].get(u.name, {})
            what = what_happened(v)
            lines.append(
                f"{u.name:<10} {fmt(u.planned_arrival_s, 1):>9} {fmt(u.arrival_time_s, 1):>9} "
                f"{fmt(u.arrival_error_s, 2):>7} {fmt(u.min_clearance_m, 0):>8} "
                f"{fmt(sum(u.time_in_wind_zones_s), 1):>7}  {what}"
            )
        lines.extend(pair_lines(res))
        lines.append(
            f"arrival spread {fmt(res.arrival_spread_s, 2)} s (of the vehicles that arrived: "
            f"{fmt(self.data.get('survivors_spread_s'), 2)} s); {len(self.data.get('separation_warnings', []))} "
            "separation warnings"
        )
        lines.extend(f"FAIL: {f}" for f in res.failures)
        if self.data.get("aborted"):
            lines.append("ABORTED by the operator")
        lines.append(f"written: {self.out_dir / EXECUTION_JSON}")
        lines.append("PASSED" if self.passed else "FAILED")
        return "\n".join(lines)


def open_links(fleet: FleetPlan, conns: dict[str, str], out_dir: Path) -> tuple[LinkHub, dict]:
    hub = LinkHub()
    links = {}
    try:
        for u in fleet.uavs:
            links[u.name] = hub.attach(u.name, conns[u.name], u.sysid, out_dir / f"{u.name}.tlog")
    except LinkError as err:
        hub.close()
        raise FlightError(str(err)) from None
    return hub, links


def execute(
    fleet: FleetPlan,
    conns: dict[str, str],
    options: ExecuteOptions,
    out_dir: Path,
    confirm=None,
    hooks=None,
    display=None,
    say=print,
    on_fleet=None,
) -> ExecutionReport:
    """Pre-flight, confirm (`confirm(table) -> bool`; None: go without asking), fly, judge, write.
    `on_fleet(fleet)` is called with the running `Fleet` (e.g. to hook its `abort` to Ctrl-C)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    hub, links = open_links(fleet, conns, out_dir)
    if hooks is not None and hasattr(hooks, "links_opened"):
        hooks.links_opened(links)  # a simulator's helpers that must answer from the start (SITL's terrain)
    try:
        checks = check_fleet(
            fleet,
            links,
            options.check_params,
            options.max_clock_skew_s,
            say,
            options.identify_timeout_s,
            options.fleet.onboard,
        )
        table = go_table(checks)
        go = all(c.go for c in checks)
        report = ExecutionReport(out_dir, checks, go)
        say(table)
        if not go:
            report.written = tuple(_write(out_dir, fleet, report, options))
            return report
        if confirm is not None and not confirm(table):
            report.data["declined"] = True
            report.written = tuple(_write(out_dir, fleet, report, options))
            return report
        fopt = options.fleet
        sched_t0 = _schedule_start(fleet)
        if fopt.start_time_utc_s is None and sched_t0 is not None:
            fopt = replace(fopt, start_time_utc_s=sched_t0)
        if fopt.onboard:
            fopt = _set_onboard_start(fleet, links, checks, fopt, options.start_in_s, report, say)
            if fopt is None:
                report.written = tuple(_write(out_dir, fleet, report, options))
                return report
        runner = Fleet(fleet, links, fopt, hooks, display)
        for v, c in zip(runner.vehicles, checks, strict=True):
            v.clock = c.clock  # the clock the pre-flight already set
            v.failsafe = c.failsafe
        if on_fleet is not None:
            on_fleet(runner)
        fr = runner.run()
        report.fleet_result = fr
        _judge(fleet, report, fr)
        report.written = tuple(_write(out_dir, fleet, report, options))
        return report
    finally:
        hub.close()


def _set_onboard_start(fleet, links, checks, fopt: FleetOptions, start_in_s, report, say) -> FleetOptions | None:
    """On-board timing: the common route start t0 as each vehicle's start parameters (one start, two
    float32 parameters: flightsim.groundstation.onboard.start_params), set and read back on every
    vehicle before the first launch. t0: the schedules' start_time_utc, else `start_in_s` (default: 4
    minutes per UAV for the launches and captures, plus the holds' laps and the longest run-in) after now
    on the vehicles' clock."""
    from flightsim.groundstation.onboard import start_params

    t0 = fopt.start_time_utc_s
    if t0 is None:
        now = sorted(c.clock.utc_now() for c in checks if c.clock.utc_now() is not None)[len(checks) // 2]
        default_s = 240.0 * len(fleet.uavs) + to_earliest_gate_s(fleet.uavs, fopt.hold_laps)
        t0 = now + (start_in_s if start_in_s is not None else default_s)
    params = start_params(t0)
    bad = []
    for u in fleet.uavs:
        for name, value in params.items():
            got = links[u.name].set_param(name, value)
            if got is None or f32(got) != f32(value):
                bad.append(f"{u.name}: {name} = {got}, wanted {value}")
    say(f"on-board start: route start t0 = UTC {t0:.2f} s set on every vehicle ({', '.join(params)})")
    report.data["onboard_start_utc_s"] = t0
    if bad:
        report.go = False
        report.data["onboard_start_errors"] = bad
        say("no-go: the start could not be set on every vehicle: " + "; ".join(bad))
        return None
    return replace(fopt, start_time_utc_s=t0)


def _schedule_start(fleet: FleetPlan) -> float | None:
    """The schedules' common route start (UTC s), when the missions were written with one."""
    from datetime import datetime

    t = {u.schedule["start"].get("start_time_utc") for u in fleet.uavs}
    t.discard(None)
    if len(t) != 1:
        return None
    return datetime.fromisoformat(next(iter(t)).replace("Z", "+00:00")).timestamp()


def _judge(fleet: FleetPlan, report: ExecutionReport, fr: FleetResult) -> None:
    if fr.t0_utc_s is None:
        report.data.update(_base(fr))
        return
    trs = fleet_traces(fleet, fr)
    res = judge(fleet, trs)
    report.result = res
    report.data.update(_base(fr))
    report.data["survivors_spread_s"] = survivors_spread_s(res)
    report.data["waypoint_times"] = {
        u.name: [
            {"seq": s, "predicted_s": p, "flown_s": f}
            for s, p, f in waypoint_times(u, next(v.events for v in fr.vehicles if v.name == u.name), fr.t0_utc_s)
        ]
        for u in fleet.uavs
    }
    report.data["_traces"] = trs


def _base(fr: FleetResult) -> dict:
    return {
        "t0_utc_s": fr.t0_utc_s,
        "ended": fr.ended,
        "aborted": fr.aborted,
        "separation_warnings": fr.breaches,
        "vehicles": fr.summary(),
    }


def _write(out_dir: Path, fleet: FleetPlan, report: ExecutionReport, options: ExecuteOptions) -> list[Path]:
    trs = report.data.pop("_traces", [])
    body: dict = {"format": "cmpio-execution", "version": 1, "engine": options.engine}
    if report.result is not None:
        body.update(
            flight_dict(
                report.result,
                fleet.scenario.name,
                {u.name: "vehicle" for u in fleet.uavs},
                1.0,
                0,
                plan_sha256=fleet.plan_sha256,
            )
        )
        body["format"] = "cmpio-execution"
        body["passed"] = report.passed
    body["go"] = report.go
    body["schedule_keeping"] = options.fleet.keep_schedule
    body["preflight"] = {
        c.name: {"conn": c.conn, "sysid": c.sysid, "go": c.go, "checks": c.results, "failsafe": c.failsafe}
        for c in report.checks
    }
    body.update(report.data)
    files = [(out_dir / f"{tr.name}.trajectory.csv", trajectory_csv(tr)) for tr in trs]
    files.append(
        (out_dir / EXECUTION_JSON, (json.dumps(body, indent=1, allow_nan=False, default=_jsonable) + "\n").encode())
    )
    return PlanFolder(out_dir, FlightError).write(files)


def _jsonable(x):
    if hasattr(x, "item"):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")


def execution_folder(plan_dir: Path, out: Path | None) -> Path:
    """`--out`, else a new `DIR/executions/<UTC time>/` (an earlier execution is never overwritten)."""
    if out is not None:
        return out
    import time

    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    base = plan_dir / "executions" / stamp
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{stamp}-{n}")
    return path
