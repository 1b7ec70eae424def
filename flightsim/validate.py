"""Flight validation of a plan folder: fly every UAV's mission file in JSBSim, check, write the outputs.

    report = fly_plan_dir(Path("plans/plateau"), runs=1, seed=0)
    print(report.table()); exit(0 if report.passed else 4)

The plan folder holds `scenario.toml` and per UAV `<name>.waypoints` (or `<name>.plan`) and
`<name>.schedule.json` (and `<name>.parm`, the ArduPlane parameters the autopilot flies by:
flightsim/vehicle_params.py). Each UAV flies the aircraft of its profile (`aircraft=` overrides it for
all) through the scenario's wind zones scaled by `wind_scale`. With a hold (the schedule's `start`
block) it begins on its hold circle at a phase and a hold time drawn from the run's generator
(HOLD_LAPS + U(0, 1) laps before the route start t = 0: takeoffs that went differently), is
phase-locked and released by the ground-station logic of flightsim/release.py, and flies until
`loiter_check_s` after the last arrival.

Written into the folder (atomically): `flight.json` (with `engine: "jsbsim"`, per UAV `waypoint_times`
[{seq, predicted_s, flown_s}] like the SITL engine's, and the releases), `<name>.trajectory.csv`,
`<name>.tlog` of the nominal flight (run 0: the given wind scale, turbulence and start seeded from
`seed`).

Monte Carlo (`runs` > 1): run 0 is the nominal flight; runs 1..N-1 draw the wind scale uniformly from
[monte_carlo_wind_scale_min, monte_carlo_wind_scale_max] of `scenario.flight` and new turbulence seeds
(one `np.random.SeedSequence(seed)` spawns every run's generator), flown on a local pool of 2
processes. The report then gives the median and worst arrival spread, the smallest separation and the
failure count; `passed` requires every run to pass.

Setup problems (a missing folder or mission file, an unknown aircraft, a bad wind scale, a malformed
mission or schedule file) raise `FlightError` with one line. Everything that happens in flight is a
failed check.
"""

from __future__ import annotations

import math
import statistics
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from flightsim.checks import FlightResult, check_flight
from flightsim.errors import FlightError
from flightsim.jsbsim_model import check_aircraft
from flightsim.navigator import HoldStart
from flightsim.outputs import flight_dict, write_outputs
from flightsim.release import HoldGeometry
from flightsim.route import RouteError, route_from_mission
from flightsim.simulate import LOITER_CHECK_S, Trace, UavSetup, simulate
from flightsim.vehicle_params import vehicle_params
from flightsim.wind import WindField
from mission.atmosphere import eas2tas
from mission.items import Mission, MissionError
from mission.reader import read_mission, read_schedule
from planner.scenario import Scenario, ScenarioError, load_scenario

MAX_WIND_SCALE = 10.0
MC_WORKERS = 2
HOLD_LAPS = 4.5  # laps of hold before the route start, plus U(0, 1): as the SITL worker's HOLD_LAPS


@dataclass(frozen=True)
class RunSummary:
    run: int
    wind_scale: float
    passed: bool
    arrival_spread_s: float | None
    min_separation_m: float | None
    failures: tuple[str, ...]


@dataclass(frozen=True)
class FlightReport:
    plan_dir: Path
    result: FlightResult  # the nominal flight (run 0)
    runs: tuple[RunSummary, ...]
    written: tuple[Path, ...]
    planned_s: dict = field(default_factory=dict)  # name -> the schedule's arrival_time_s
    waypoint_times: dict = field(default_factory=dict)  # name -> [{seq, predicted_s, flown_s}]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.runs)

    @property
    def monte_carlo(self) -> dict | None:
        if len(self.runs) < 2:
            return None
        spreads = [r.arrival_spread_s for r in self.runs]
        known = [s for s in spreads if s is not None]
        seps = [r.min_separation_m for r in self.runs if r.min_separation_m is not None]
        return {
            "runs": len(self.runs),
            "median_spread_s": None if not known else round(statistics.median(known), 3),
            "worst_spread_s": None if None in spreads or not known else round(max(known), 3),
            "min_separation_m": None if not seps else round(min(seps), 3),
            "failed_runs": sum(not r.passed for r in self.runs),
            "wind_scales": [round(r.wind_scale, 4) for r in self.runs],
        }

    def table(self) -> str:
        res = self.result
        lines = [f"{'UAV':<10} {'planned s':>9} {'arrival s':>9} {'error s':>7} {'target':>6} {'clear m':>8} "
                 f"{'wind s':>7} {'xtrack rms m':>12} {'alt rms m':>9} {'spd rms m/s':>11}"]
        for u in res.uavs:
            planned = self.planned_s.get(u.name)
            err = None if u.arrival_time_s is None or planned is None else u.arrival_time_s - planned
            lines.append(
                f"{u.name:<10} {_f(planned, 1):>9} {_f(u.arrival_time_s, 1):>9} {_f(err, 2):>7} "
                f"{'yes' if u.reached_target else 'NO':>6} "
                f"{_f(u.min_clearance_m, 0):>8} {_f(sum(u.time_in_wind_zones_s), 1):>7} "
                f"{_f(u.xtrack.rms, 1):>12} {_f(u.altitude.rms, 1):>9} {_f(u.airspeed.rms, 2):>11}")
        for p in res.pairs:
            lines.append(f"{p.a}-{p.b}: min separation {_f(p.min_early_m, 0)} m before "
                         f"{res.phase_switch_s:.0f} s, {_f(p.min_late_m, 0)} m after")
        lines.append(f"arrival spread {_f(res.arrival_spread_s, 2)} s")
        if any(self.waypoint_times.values()):
            lines.append("waypoint times (route clock, s): planned / flown / difference")
            for name, rows in self.waypoint_times.items():
                cells = [f"{r['seq']}: {r['predicted_s']:.1f}/{_f(r['flown_s'], 1)}/"
                         f"{_f(None if r['flown_s'] is None else r['flown_s'] - r['predicted_s'], 2)}"
                         for r in rows]
                lines.append(f"  {name}: " + ", ".join(cells))
        mc = self.monte_carlo
        if mc:
            lines.append(f"Monte Carlo {mc['runs']} runs: median spread {_f(mc['median_spread_s'], 2)} s, "
                         f"worst {_f(mc['worst_spread_s'], 2)} s, min separation {_f(mc['min_separation_m'], 0)} m, "
                         f"{mc['failed_runs']} failed")
        lines.extend(f"FAIL: {f}" for f in res.failures)
        lines.append("PASSED" if self.passed else "FAILED")
        return "\n".join(lines)


def _f(x: float | None, nd: int) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{nd}f}"


# ---------------------------------------------------------------- setup


@dataclass(frozen=True)
class _Plan:
    scenario: Scenario
    setups: tuple[UavSetup, ...]  # seeds 0, no start; filled per run
    planned_arrival_s: float | None
    home_alt_amsl_m: dict[str, float]
    n_items: dict[str, int]
    max_time_s: float
    schedules: dict[str, dict]  # name -> schedule (UAVs that have one)


def _load_plan(plan_dir: Path, aircraft: str | None) -> _Plan:
    plan_dir = Path(plan_dir)
    if not plan_dir.is_dir():
        raise FlightError(f"{plan_dir}: no such plan folder")
    try:
        scenario = load_scenario(plan_dir / "scenario.toml")
    except ScenarioError as err:
        raise FlightError(str(err)) from None
    dtemp = scenario.atmosphere.temperature_offset_k
    setups, homes, n_items, arrivals, leg_times, schedules = [], {}, {}, [], [], {}
    for i, uav in enumerate(scenario.uavs):
        name = uav.name
        ac = aircraft or uav.profile.aircraft
        check_aircraft(ac)
        mission_path = next((plan_dir / f"{name}{ext}" for ext in (".waypoints", ".plan")
                             if (plan_dir / f"{name}{ext}").is_file()), None)
        if mission_path is None:
            raise FlightError(f"{plan_dir}: no mission file for {name} ({name}.waypoints or {name}.plan)")
        try:
            mission: Mission = read_mission(mission_path)
        except MissionError as err:
            raise FlightError(str(err)) from None
        sched_path = plan_dir / f"{name}.schedule.json"
        target_radius = None  # without a schedule: the target's own acceptance radius
        if sched_path.is_file():
            try:
                sched = read_schedule(sched_path)
            except MissionError as err:
                raise FlightError(str(err)) from None
            schedules[name] = sched
            arrivals.append(float(sched["arrival_time_s"]))
            target_radius = sched.get("target_acceptance_radius_m")
        params = vehicle_params(uav.profile, plan_dir / f"{name}.parm")
        cruise = params.airspeed_cruise_eas_mps or uav.profile.cruise_mps
        route, why = None, ""
        try:
            route = route_from_mission(mission, scenario.origin, cruise, dtemp, params.wp_loiter_rad_m)
            slowest = min(w.eas_mps for w in route.waypoints)
            leg_times.append(route.planned_length_m() / max(slowest, 1.0))
        except RouteError as err:
            why = str(err)
        setups.append(UavSetup(name=name, sysid=i + 1, aircraft=ac, profile=uav.profile, route=route, seed=0,
                               route_error=why, params=params, target_radius_m=target_radius,
                               temperature_offset_k=dtemp))
        homes[name] = mission.home_alt_amsl_m
        n_items[name] = len(mission.items)
    planned = max(arrivals) if arrivals else None
    horizon = max([planned or 0.0, *leg_times])
    return _Plan(scenario, tuple(setups), planned, homes, n_items, 1.5 * horizon + 120.0, schedules)


def _hold_start(scenario: Scenario, sched: dict, rng: np.random.Generator) -> HoldStart | None:
    """The schedule's hold as the SITL worker sets up its ReleaseController, with the start drawn:
    a phase on the circle and HOLD_LAPS + U(0, 1) laps of hold before the route start."""
    st = sched.get("start")
    if not isinstance(st, dict):
        return None
    try:
        k = float(eas2tas(scenario.origin.base_altitude_msl_m + float(st["hold_centre_m"][2]),
                          scenario.atmosphere.temperature_offset_k))
        geom = HoldGeometry(tuple(float(v) for v in st["hold_centre_m"][:2]), float(st["hold_radius_m"]),
                            1 if st["hold_direction"] == "cw" else -1, tuple(float(v) for v in st["gate_m"][:2]))
        nominal = float(sched["legs"][0]["speed_tas_mps"])
        lo, hi = (float(v) * k for v in st["hold_speed_range_eas_mps"])
        run_in = float(st["run_in_s"])
    except (KeyError, IndexError, TypeError, ValueError) as err:
        raise FlightError(f"{sched.get('name', '?')}.schedule.json: start block: {err!r} is missing or "
                          f"malformed") from None
    phase = float(rng.uniform(0.0, 2.0 * math.pi))
    laps = HOLD_LAPS + float(rng.uniform(0.0, 1.0))
    lap_s = 2.0 * math.pi * geom.radius_m / nominal
    return HoldStart(geom, -run_in, nominal, lo, hi, k, -laps * lap_s, phase)


def _check_wind_scale(wind_scale: float) -> float:
    try:
        ws = float(wind_scale)
    except (TypeError, ValueError):
        raise FlightError(f"wind_scale: {wind_scale!r} is not a number; allowed [0, {MAX_WIND_SCALE:g}]") from None
    if not math.isfinite(ws) or not 0.0 <= ws <= MAX_WIND_SCALE:
        raise FlightError(f"wind_scale: {wind_scale!r} is out of range; allowed [0, {MAX_WIND_SCALE:g}]")
    return ws


# ---------------------------------------------------------------- flying


def _fly(plan: _Plan, wind_scale: float, rng: np.random.Generator, progress=None,
         loiter_check_s: float = LOITER_CHECK_S) -> tuple[list[Trace], FlightResult]:
    seeds = rng.integers(1, 2**31 - 1, size=len(plan.setups))
    setups = []
    for i, s in enumerate(plan.setups):
        sched = plan.schedules.get(s.name)
        start = None if sched is None else _hold_start(plan.scenario, sched, rng)
        setups.append(replace(s, seed=int(seeds[i]), start=start))
    wind = WindField.from_scenario(plan.scenario, wind_scale)
    traces = simulate(setups, plan.scenario, wind, plan.max_time_s + loiter_check_s, progress=progress,
                      loiter_check_s=loiter_check_s)
    return traces, check_flight(traces, plan.scenario, plan.planned_arrival_s)


def _summary(run: int, wind_scale: float, res: FlightResult) -> RunSummary:
    return RunSummary(run, wind_scale, res.passed, res.arrival_spread_s, res.min_separation_m, res.failures)


def _mc_run(args: tuple[str, str | None, int, float, np.random.SeedSequence, float]) -> RunSummary:
    plan_dir, aircraft, run, wind_scale, seq, loiter_check_s = args
    plan = _load_plan(Path(plan_dir), aircraft)
    _, res = _fly(plan, wind_scale, np.random.default_rng(seq), loiter_check_s=loiter_check_s)
    return _summary(run, wind_scale, res)


def fly_plan_dir(plan_dir: Path, aircraft: str | None = None, wind_scale: float = 1.0, runs: int = 1,
                 seed: int = 0, progress: bool = True, loiter_check_s: float = LOITER_CHECK_S) -> FlightReport:
    """Fly, check and write the outputs of a plan folder (see the module docstring)."""
    plan_dir = Path(plan_dir)
    ws = _check_wind_scale(wind_scale)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise FlightError(f"runs: {runs!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FlightError(f"seed: {seed!r} must be an integer >= 0")
    if not isinstance(loiter_check_s, int | float) or not 0.0 <= loiter_check_s <= 3600.0:
        raise FlightError(f"loiter_check_s: {loiter_check_s!r} must be a number of seconds in [0, 3600]")
    plan = _load_plan(plan_dir, aircraft)
    seqs = np.random.SeedSequence(seed).spawn(runs)

    bar = None
    if progress:
        from tqdm import tqdm

        total = round(plan.planned_arrival_s or plan.max_time_s) + round(loiter_check_s)
        bar = tqdm(total=total, unit="route s", desc=f"flying {plan_dir.name}", leave=False, disable=None)

    def tick(t_s: float) -> None:  # the hold (t < 0) shows as 0
        bar.update(max(0, min(round(t_s), bar.total) - bar.n))

    traces, res = _fly(plan, ws, np.random.default_rng(seqs[0]), tick if bar is not None else None,
                       loiter_check_s)
    if bar is not None:
        bar.close()
    summaries = [_summary(0, ws, res)]
    if runs > 1:
        fl = plan.scenario.flight
        draws = np.random.default_rng(seqs[0].spawn(1)[0]).uniform(
            fl.monte_carlo_wind_scale_min, fl.monte_carlo_wind_scale_max, size=runs - 1)
        jobs = [(str(plan_dir), aircraft, k, float(draws[k - 1]), seqs[k], float(loiter_check_s))
                for k in range(1, runs)]
        with ProcessPoolExecutor(max_workers=MC_WORKERS) as pool:
            it = pool.map(_mc_run, jobs)
            if progress:
                from tqdm import tqdm

                it = tqdm(it, total=len(jobs), unit="run", desc="Monte Carlo", leave=False, disable=None)
            summaries.extend(it)
    planned_by = {n: float(sc["arrival_time_s"]) for n, sc in plan.schedules.items()}
    wp_times = {tr.name: _waypoint_times(plan.schedules.get(tr.name), tr) for tr in traces}
    report = FlightReport(plan_dir, res, tuple(summaries), (), planned_by, wp_times)
    aircraft_names = {s.name: s.aircraft for s in plan.setups}
    flight = flight_dict(res, plan.scenario.name, aircraft_names, ws, seed, report.monte_carlo)
    flight["passed"] = report.passed
    flight["engine"] = "jsbsim"
    flight["loiter_check_s"] = loiter_check_s
    flight["releases"] = {tr.name: {"released_s": _r(tr.released_s), "release_error_s": _r(tr.release_error_s)}
                          for tr in traces}
    flight["waypoint_times"] = wp_times
    written = write_outputs(plan_dir, traces, flight, plan.home_alt_amsl_m, plan.n_items)
    return FlightReport(plan_dir, res, tuple(summaries), tuple(written), planned_by, wp_times)


def _r(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), 3)


def _waypoint_times(sched: dict | None, tr: Trace) -> list[dict]:
    """Per scheduled waypoint: the schedule's time and when the autopilot completed it (route clock)."""
    if sched is None:
        return []
    return [{"seq": int(w["seq"]), "predicted_s": float(w["eta_s"]), "flown_s": _r(tr.reached_s.get(int(w["seq"])))}
            for w in sched.get("waypoints", [])]
