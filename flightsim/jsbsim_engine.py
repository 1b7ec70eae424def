"""Flight validation of a plan folder: fly every UAV's mission file in JSBSim, check, write the outputs.

    report = fly_plan_dir(Path("plans/plateau"), runs=1, seed=0)
    print(report.table()); exit(0 if report.passed else 4)

The plan folder holds `scenario.toml` and per UAV `<name>.waypoints` (or `<name>.plan`) and
`<name>.schedule.json` (and `<name>.parm`, the ArduPlane parameters the autopilot flies by:
flightsim/vehicle_params.py). Each UAV flies the aircraft of its profile (`aircraft=` overrides it for
all) through the scenario's wind zones scaled by `wind_scale`. With a hold (the schedule's `start`
block) it begins on its hold circle at a phase and a hold time drawn from the run's generator
(HOLD_LAPS + U(0, 1) laps before the route start t = 0: takeoffs that went differently), is
phase-locked and released by the ground-station logic of flightsim/groundstation/release.py, and flies until
`loiter_check_s` after the last arrival.

Written into the folder (atomically): `flight.json` (with `engine: "jsbsim"`, per UAV `waypoint_times`
[{seq, predicted_s, flown_s}] like the SITL engine's, and the releases), `<name>.trajectory.csv`,
`<name>.tlog` of the nominal flight (run 0: the given wind scale, the zones' turbulence and the start
seeded from `seed`).

The wind flown is the truth (flightsim/wind.py `for_flight`): the scenario's forecast (steady or
layered) plus the wind zones scaled by `wind_scale`; in the nominal flight the forecast exactly and
without the background turbulence (the air the SITL engine gives ArduPlane), in the Monte Carlo runs
with it.
Each UAV's arrival is checked against its own schedule's `arrival_time_s` (|error| <=
`flight.max_arrival_error_s`); flight.json has per UAV `planned_arrival_s` and `arrival_error_s`.

Monte Carlo (`runs` > 1, flightsim/monte_carlo.py): run 0 is the nominal flight; runs 1..N-1 each
draw a forecast error (flightsim/forecast_error.py), the zones' wind scale, new turbulence seeds and
hold starts from their own generator (one `np.random.SeedSequence(seed)` spawns every run's), flown
by `fly_monte_carlo_run` through one executor call (executors/: a local pool of `workers` processes,
by default one per core this process may use, or the Dask cluster at `scheduler`) from the plan's bytes
(flightsim/plan_inputs.py); run 0, the nominal flight, goes first into the same call, so the runs fill
every worker from the start. The results do not depend on the executor or the worker count. Every run's numbers go to
`monte_carlo.csv` and `monte_carlo.parquet`, its tracks to `monte_carlo_tracks.parquet`, the
statistics to the table and flight.json["monte_carlo"], the picture to `figures/monte_carlo.png`;
`passed` requires every run to pass.

Schedule keeping (`keep_schedule`): the ground station trims each UAV's EAS in flight to its
schedule (flightsim/groundstation/keeper.py, set up by flightsim/keeper_setup.py) in every run;
flight.json says `schedule_keeping`.

Setup problems (a missing folder or mission file, an unknown aircraft, a bad wind scale, a malformed
mission or schedule file) raise `FlightError` with one line. Everything that happens in flight is a
failed check.
"""

from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from executors import ExecutorError, open_executor
from flightsim.checks import FlightResult, check_flight
from flightsim.errors import FlightError
from flightsim.flight_inputs import load_flight_scenario, read_uav_mission
from flightsim.groundstation.release import HoldGeometry
from flightsim.jsbsim_model import check_aircraft
from flightsim.keeper_setup import keeper_setup
from flightsim.monte_carlo import (
    CSV_NAME,
    PARQUET_NAME,
    RunDraws,
    RunSummary,
    csv_bytes,
    draw_run,
    little_varies,
    parquet_bytes,
    statistics,
    table_lines,
)
from flightsim.monte_carlo_journal import Journal, JournalKey
from flightsim.monte_carlo_tracks import TRACKS_NAME, RunTracks, UavTrack, tracks_parquet_bytes
from flightsim.navigator import HoldStart
from flightsim.outputs import flight_dict, write_outputs
from flightsim.plan_inputs import PlanInputs
from flightsim.route import RouteError, route_from_mission
from flightsim.run_meter import RunMeter
from flightsim.simulate import LOITER_CHECK_S, Trace, UavSetup, simulate
from flightsim.vehicle_params import vehicle_params
from flightsim.wind import WindField
from mission.atmosphere import eas2tas
from mission.items import Mission, MissionError
from mission.reader import plan_digest, plan_digest_or_none, read_schedule
from planner.folder import PlanFolder, as_folder
from planner.scenario import FlightChecks, Scenario
from planner.wind import WindForecast

MAX_WIND_SCALE = 10.0
MAX_WORKERS = 256  # the local pool's largest size (results are the same for any count)
# The Monte Carlo's time estimate before it starts: simulated UAV-seconds a worker flies per second (the
# 200-run plateau_3uav Monte Carlo with schedule keeping: about 118 quiet, lower beside other work), the
# hold before the route start (HOLD_LAPS + 1 laps), and the limit above which --runs needs --force.
UAV_SECONDS_PER_WORKER_S = 80.0
HOLD_ALLOWANCE_S = 600.0
MAX_MONTE_CARLO_S = 6 * 3600.0
MAX_POOL_RESTARTS = 3  # a pool whose worker died is replaced this often before the Monte Carlo gives up
HOLD_LAPS = 4.5  # laps of hold before the route start, plus U(0, 1): as the SITL worker's HOLD_LAPS
MC_FIGURE = "figures/monte_carlo.png"


@dataclass(frozen=True)
class FlightReport:
    plan_dir: Path
    result: FlightResult  # the nominal flight (run 0)
    runs: tuple[RunSummary, ...]
    written: tuple[Path, ...]
    planned_s: dict = field(default_factory=dict)  # name -> the schedule's arrival_time_s
    waypoint_times: dict = field(default_factory=dict)  # name -> [{seq, predicted_s, flown_s}]
    flight_checks: FlightChecks | None = None  # the thresholds (for the Monte Carlo lines)
    keep_schedule: bool = False

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.runs)

    @property
    def monte_carlo(self) -> dict | None:
        if len(self.runs) < 2:
            return None
        return {
            **statistics(list(self.runs)),
            "schedule_keeping": self.keep_schedule,
            "csv": CSV_NAME,
            "figure": MC_FIGURE,
        }

    def table(self) -> str:
        res = self.result
        lines = [
            f"{'UAV':<10} {'planned s':>9} {'arrival s':>9} {'error s':>7} {'target':>6} {'clear m':>8} "
            f"{'wind s':>7} {'xtrack rms m':>12} {'alt rms m':>9} {'spd rms m/s':>11}"
        ]
        for u in res.uavs:
            planned = self.planned_s.get(u.name)
            err = None if u.arrival_time_s is None or planned is None else u.arrival_time_s - planned
            lines.append(
                f"{u.name:<10} {_f(planned, 1):>9} {_f(u.arrival_time_s, 1):>9} {_f(err, 2):>7} "
                f"{'yes' if u.reached_target else 'NO':>6} "
                f"{_f(u.min_clearance_m, 0):>8} {_f(sum(u.time_in_wind_zones_s), 1):>7} "
                f"{_f(u.xtrack.rms, 1):>12} {_f(u.altitude.rms, 1):>9} {_f(u.airspeed.rms, 2):>11}"
            )
        for p in res.pairs:
            lines.append(
                f"{p.a}-{p.b}: min separation {_f(p.min_early_m, 0)} m before "
                f"{res.phase_switch_s:.0f} s, {_f(p.min_late_m, 0)} m after"
            )
        lines.append(f"arrival spread {_f(res.arrival_spread_s, 2)} s")
        if any(self.waypoint_times.values()):
            lines.append("waypoint times (route clock, s): planned / flown / difference")
            for name, rows in self.waypoint_times.items():
                cells = [
                    f"{r['seq']}: {r['predicted_s']:.1f}/{_f(r['flown_s'], 1)}/"
                    f"{_f(None if r['flown_s'] is None else r['flown_s'] - r['predicted_s'], 2)}"
                    for r in rows
                ]
                lines.append(f"  {name}: " + ", ".join(cells))
        lines.append(f"schedule keeping {'on' if self.keep_schedule else 'off'}")
        mc = self.monte_carlo
        if mc and self.flight_checks is not None:
            lines.extend(table_lines(mc, self.flight_checks, self.keep_schedule))
            lines.append(
                f"  written: {self.plan_dir / CSV_NAME} (and {PARQUET_NAME}, {TRACKS_NAME}), "
                f"{self.plan_dir / MC_FIGURE}"
            )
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

    @property
    def planned_by_uav(self) -> dict[str, float]:
        return {n: float(sc["arrival_time_s"]) for n, sc in self.schedules.items()}


def _load_plan(plan_dir: Path | PlanFolder, aircraft: str | None, keep_schedule: bool = False) -> _Plan:
    folder = as_folder(plan_dir, FlightError)
    scenario = load_flight_scenario(folder)
    dtemp = scenario.atmosphere.temperature_offset_k
    setups, homes, n_items, arrivals, leg_times, schedules = [], {}, {}, [], [], {}
    digest = ""  # plan.json's plan_digest, read once at the first schedule
    for i, uav in enumerate(scenario.uavs):
        name = uav.name
        ac = aircraft or uav.profile.aircraft
        check_aircraft(ac)
        mission: Mission = read_uav_mission(folder, name, scenario)
        sched_path = folder.file(f"{name}.schedule.json")
        target_radius = None  # without a schedule: the target's own acceptance radius
        if folder.has(sched_path.name):
            try:
                digest = digest or plan_digest(folder)
                sched = read_schedule(sched_path, digest, folder)
            except MissionError as err:
                raise FlightError(str(err)) from None
            schedules[name] = sched
            arrivals.append(float(sched["arrival_time_s"]))
            target_radius = sched.get("target_acceptance_radius_m")
        params = vehicle_params(uav.profile, folder.file(f"{name}.parm"), folder)
        cruise = params.airspeed_cruise_eas_mps or uav.profile.cruise_mps
        route, why = None, ""
        try:
            route = route_from_mission(mission, scenario.origin, cruise, dtemp, params.wp_loiter_rad_m)
            slowest = min(w.eas_mps for w in route.waypoints)
            leg_times.append(route.planned_length_m() / max(slowest, 1.0))
        except RouteError as err:
            why = str(err)
        keeper = None
        if keep_schedule and route is not None and name in schedules:
            keeper = keeper_setup(name, schedules[name], route, params, uav.profile)
        setups.append(
            UavSetup(
                name=name,
                sysid=i + 1,
                aircraft=ac,
                profile=uav.profile,
                route=route,
                seed=0,
                route_error=why,
                params=params,
                target_radius_m=target_radius,
                temperature_offset_k=dtemp,
                keeper=keeper,
            )
        )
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
        k = float(
            eas2tas(
                scenario.origin.base_altitude_msl_m + float(st["hold_centre_m"][2]),
                scenario.atmosphere.temperature_offset_k,
            )
        )
        geom = HoldGeometry(
            tuple(float(v) for v in st["hold_centre_m"][:2]),
            float(st["hold_radius_m"]),
            1 if st["hold_direction"] == "cw" else -1,
            tuple(float(v) for v in st["gate_m"][:2]),
            tuple(float(v) for v in st.get("hold_wind_mps", (0.0, 0.0))),
        )
        nominal = float(sched["legs"][0]["speed_tas_mps"])
        lo, hi = (float(v) * k for v in st["hold_speed_range_eas_mps"])
        run_in = float(st["run_in_s"])
    except (KeyError, IndexError, TypeError, ValueError) as err:
        raise FlightError(
            f"{sched.get('name', '?')}.schedule.json: start block: {err!r} is missing or malformed"
        ) from None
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


def _fly(
    plan: _Plan, draws: RunDraws, rng: np.random.Generator, progress=None, loiter_check_s: float = LOITER_CHECK_S
) -> tuple[list[Trace], FlightResult]:
    seeds = rng.integers(1, 2**31 - 1, size=len(plan.setups))
    setups = []
    for i, s in enumerate(plan.setups):
        sched = plan.schedules.get(s.name)
        start = None if sched is None else _hold_start(plan.scenario, sched, rng)
        setups.append(replace(s, seed=int(seeds[i]), start=start))
    truth = draws.forecast_error.truth(plan.scenario.wind)
    wind = WindField.for_flight(
        plan.scenario, truth, draws.zone_wind_scale, background_turbulence=draws.background_turbulence
    )
    traces = simulate(
        setups, plan.scenario, wind, plan.max_time_s + loiter_check_s, progress=progress, loiter_check_s=loiter_check_s
    )
    return traces, check_flight(traces, plan.scenario, plan.planned_arrival_s, plan.planned_by_uav)


def tailwind_error_mps(plan: _Plan, truth: WindForecast) -> float:
    """RunDraws.tailwind_error_mps: (truth - forecast) along each route's start-to-target direction at
    its mean altitude, averaged over the UAVs that have a route."""
    fc, base_m = plan.scenario.wind, plan.scenario.origin.base_altitude_msl_m
    vals = []
    for s in plan.setups:
        if s.route is None:
            continue
        a, b = np.array(s.route.waypoints[0].xyz_m), np.array(s.route.target.xyz_m)
        d = (b - a)[:2] / max(float(np.linalg.norm((b - a)[:2])), 1e-9)
        alt = base_m + float(np.mean([w.xyz_m[2] for w in s.route.waypoints]))
        vals.append(float((truth.vector_mps(alt) - fc.vector_mps(alt)) @ d))
    return float(np.mean(vals)) if vals else 0.0


@dataclass(frozen=True)
class MonteCarloInputs:
    """What every Monte Carlo run shares: sent once to each worker (executors/)."""

    inputs: PlanInputs
    aircraft: str | None
    wind_scale: float
    loiter_check_s: float
    keep_schedule: bool


_PLANS: dict[tuple, _Plan] = {}  # in a worker: the plans it has loaded (one per Monte Carlo)
_PLANS_LOCK = threading.Lock()  # a Dask worker may run tasks in threads


def _worker_plan(shared: MonteCarloInputs) -> _Plan:
    key = (shared.inputs.digest, shared.aircraft, shared.keep_schedule)
    with _PLANS_LOCK:
        if key not in _PLANS:
            with shared.inputs.unpacked() as d:
                _PLANS.clear()  # one Monte Carlo at a time per worker is the common case: keep memory flat
                _PLANS[key] = _load_plan(d, shared.aircraft, shared.keep_schedule)
        return _PLANS[key]


def track_of(traces: list[Trace]) -> RunTracks:
    return {tr.name: UavTrack.of(tr.t_s, tr.xyz_m) for tr in traces}


def fly_monte_carlo_run(
    shared: MonteCarloInputs, item: tuple[int, np.random.SeedSequence]
) -> tuple[RunSummary, RunTracks]:
    """One Monte Carlo run, on whatever worker the executor picks: a function of its arguments only."""
    run, seq = item
    plan = _worker_plan(shared)
    rng = np.random.default_rng(seq)
    draws = draw_run(run, rng, plan.scenario.flight, shared.wind_scale)
    draws = replace(draws, tailwind_error_mps=tailwind_error_mps(plan, draws.forecast_error.truth(plan.scenario.wind)))
    traces, res = _fly(plan, draws, rng, loiter_check_s=shared.loiter_check_s)
    return RunSummary.of(run, draws, res), track_of(traces)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, which a container or `taskset` narrows)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity call on this platform
        return max(1, os.cpu_count() or 1)


def default_workers() -> int:
    """The local pool's size when none is given: one process per usable core."""
    return min(MAX_WORKERS, usable_cores())


@dataclass(frozen=True)
class Nominal:
    """Run 0 flown on a worker: what the outputs are written from (trajectories, tlogs, flight.json)."""

    draws: RunDraws
    traces: list[Trace]
    result: FlightResult


def fly_pool_item(shared: MonteCarloInputs, item: tuple[int, np.random.SeedSequence]):
    """What the executor flies for `cmpio fly --runs N`: run 0 -> Nominal, run k > 0 -> fly_monte_carlo_run."""
    run, seq = item
    if run != 0:
        return fly_monte_carlo_run(shared, item)
    plan = _worker_plan(shared)
    draws, traces, res = _fly_nominal(plan, shared.wind_scale, seq, None, shared.loiter_check_s)
    return Nominal(draws, traces, res)


def _fly_nominal(
    plan: _Plan, ws: float, seq: np.random.SeedSequence, tick, loiter_check_s: float
) -> tuple[RunDraws, list[Trace], FlightResult]:
    """Run 0: the forecast as the truth, its draws from its own generator (flightsim/monte_carlo.py)."""
    rng0 = np.random.default_rng(seq)
    draws0 = draw_run(0, rng0, plan.scenario.flight, ws)
    traces, res = _fly(plan, draws0, rng0, tick, loiter_check_s)
    return draws0, traces, res


def monte_carlo_estimate_s(plan: _Plan, runs: int, workers: int, loiter_check_s: float) -> float:
    """Wall seconds `runs` flights of the plan take on `workers` processes flying at once (at most
    one per core: the caller passes min(pool, usable_cores())), by UAV_SECONDS_PER_WORKER_S."""
    per_uav_s = (plan.planned_arrival_s or plan.max_time_s) + loiter_check_s + HOLD_ALLOWANCE_S
    return runs * len(plan.setups) * per_uav_s / UAV_SECONDS_PER_WORKER_S / min(workers, runs)


def _at_once(executor) -> int:
    """How many runs fly at once: a local pool's processes beyond the cores only share them."""
    from executors.local import LocalPool

    return min(executor.workers, usable_cores()) if isinstance(executor, LocalPool) else executor.workers


def _check_monte_carlo_time(plan_dir: Path, plan: _Plan, runs: int, workers: int, loiter_check_s: float) -> None:
    est = monte_carlo_estimate_s(plan, runs, workers, loiter_check_s)
    if est > MAX_MONTE_CARLO_S:
        raise FlightError(
            f"{plan_dir}: --runs {runs}: {runs} flights of {len(plan.setups)} UAVs take about "
            f"{est / 3600:.1f} h on {min(workers, runs)} worker(s); allowed "
            f"{MAX_MONTE_CARLO_S / 3600:g} h; fly fewer runs, or pass --force (an interrupted "
            "Monte Carlo resumes where it stopped)"
        )


def _fly_runs(
    executor,
    shared: MonteCarloInputs,
    seqs: list[np.random.SeedSequence],
    journal: Journal,
    meter: RunMeter,
    plan: _Plan,
) -> Nominal:
    """Run 0 and the runs 1..N-1 the journal lacks, in one executor call (run 0 first); each run k > 0
    is journaled as it finishes (a worker that dies has its runs flown again: executors/). Returns run 0."""
    runs = len(seqs)
    items = {0: (0, seqs[0])} | {k: (k, seqs[k]) for k in range(1, runs) if k not in journal.done}
    at_once = _at_once(executor)
    est_s = monte_carlo_estimate_s(plan, len(items), at_once, shared.loiter_check_s)
    one_s = monte_carlo_estimate_s(plan, len(items), 1, shared.loiter_check_s)
    meter.say(
        f"Monte Carlo: {len(items) - 1} runs and the nominal flight to fly on {executor.description} "
        f"({min(at_once, len(items))} at once), about {est_s / 60:.1f} min (one worker: {one_s / 60:.1f} min)"
    )
    nominal = None
    try:
        for key, out in executor.map_unordered(fly_pool_item, shared, items):
            if key == 0:
                nominal = out
                continue
            summary, tracks = out
            journal.add(summary, tracks)
            meter.tick(summary.passed)
    except ExecutorError as err:
        raise FlightError(
            f"Monte Carlo: {err}; the finished runs are kept in {journal.path} and the same command resumes"
        ) from None
    except KeyboardInterrupt:
        meter.say(
            f"Monte Carlo: interrupted; {len(journal.done)} finished runs are kept in {journal.path}, "
            "the same command flies only the rest"
        )
        raise
    return nominal


def fly_plan_dir(
    plan_dir: Path,
    aircraft: str | None = None,
    wind_scale: float = 1.0,
    runs: int = 1,
    seed: int = 0,
    progress: bool = True,
    loiter_check_s: float = LOITER_CHECK_S,
    keep_schedule: bool = False,
    workers: int | None = None,
    force: bool = False,
    scheduler: str | None = None,
    warn=None,
) -> FlightReport:
    """Fly, check and write the outputs of a plan folder (see the module docstring). A Monte Carlo
    estimated to take more than MAX_MONTE_CARLO_S is refused unless `force`. Its runs fly on a local
    pool of `workers` processes (default: one per core this process may use, `default_workers`), or
    on the Dask cluster whose scheduler is at `scheduler` (else $CMPIO_SCHEDULER): executors/.
    `warn(text)`: told, once every input is checked, when the Monte Carlo would draw almost nothing."""
    plan_dir = Path(plan_dir)
    ws = _check_wind_scale(wind_scale)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise FlightError(f"runs: {runs!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FlightError(f"seed: {seed!r} must be an integer >= 0")
    if not isinstance(loiter_check_s, int | float) or not 0.0 <= loiter_check_s <= 3600.0:
        raise FlightError(f"loiter_check_s: {loiter_check_s!r} must be a number of seconds in [0, 3600]")
    if workers is None:
        workers = default_workers()
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise FlightError(f"workers: {workers!r} must be an integer in [1, {MAX_WORKERS}]")
    plan = _load_plan(plan_dir, aircraft, bool(keep_schedule))
    if runs == 1:
        return _fly_and_write(
            plan_dir, plan, aircraft, ws, 1, seed, progress, float(loiter_check_s), bool(keep_schedule), None
        )
    say = _Forward()
    try:
        executor = open_executor(scheduler, workers, say=say, max_restarts=MAX_POOL_RESTARTS)
    except ExecutorError as err:
        raise FlightError(f"--scheduler: {err}") from None
    with executor:
        if not force:
            _check_monte_carlo_time(plan_dir, plan, runs, _at_once(executor), float(loiter_check_s))
        quiet = little_varies(plan.scenario.flight, str(plan_dir / "scenario.toml"))
        if quiet and warn is not None:
            warn(quiet)
        return _fly_and_write(
            plan_dir,
            plan,
            aircraft,
            ws,
            runs,
            seed,
            progress,
            float(loiter_check_s),
            bool(keep_schedule),
            executor,
            say,
        )


class _Forward:
    """The executor's notices (a worker died), shown by the run meter once it exists."""

    def __init__(self) -> None:
        self.to = None

    def __call__(self, text: str) -> None:
        if self.to is not None:
            self.to(text)


def _fly_and_write(
    plan_dir: Path,
    plan: _Plan,
    aircraft: str | None,
    ws: float,
    runs: int,
    seed: int,
    progress: bool,
    loiter_check_s: float,
    keep_schedule: bool,
    executor,
    say: _Forward | None = None,
) -> FlightReport:
    seqs = np.random.SeedSequence(seed).spawn(runs)
    journal = None
    if runs == 1:  # one flight, here, with a bar of its route seconds
        bar = None
        if progress:
            from tqdm import tqdm

            total = round(plan.planned_arrival_s or plan.max_time_s) + round(loiter_check_s)
            bar = tqdm(total=total, unit="route s", desc=f"flying {plan_dir.name}", leave=False, disable=None)

        def tick(t_s: float) -> None:  # the hold (t < 0) shows as 0
            bar.update(max(0, min(round(t_s), bar.total) - bar.n))

        draws0, traces, res = _fly_nominal(plan, ws, seqs[0], tick if bar is not None else None, loiter_check_s)
        if bar is not None:
            bar.close()
        summaries = [RunSummary.of(0, draws0, res)]
    else:  # run 0 and the others in one executor call
        inputs = PlanInputs.read(plan_dir)
        key = JournalKey(inputs.digest, seed, ws, loiter_check_s, aircraft, keep_schedule)
        journal = Journal.open(plan_dir, key)
        meter = RunMeter(runs - 1, len([k for k in journal.done if k < runs]), progress)
        if say is not None:
            say.to = lambda text: meter.say(f"Monte Carlo: {text}")
        try:
            shared = MonteCarloInputs(inputs, aircraft, ws, loiter_check_s, keep_schedule)
            nominal = _fly_runs(executor, shared, seqs, journal, meter, plan)
        finally:
            meter.close()
        draws0, traces, res = nominal.draws, nominal.traces, nominal.result
        summaries = [RunSummary.of(0, draws0, res)]
        summaries.extend(journal.done[k] for k in range(1, runs))
    planned_by = plan.planned_by_uav
    wp_times = {tr.name: _waypoint_times(plan.schedules.get(tr.name), tr) for tr in traces}
    report = FlightReport(
        plan_dir, res, tuple(summaries), (), planned_by, wp_times, plan.scenario.flight, keep_schedule
    )
    aircraft_names = {s.name: s.aircraft for s in plan.setups}
    flight = flight_dict(
        res, plan.scenario.name, aircraft_names, ws, seed, report.monte_carlo, plan_sha256=plan_digest_or_none(plan_dir)
    )
    flight["passed"] = report.passed
    flight["engine"] = "jsbsim"
    flight["schedule_keeping"] = keep_schedule
    flight["loiter_check_s"] = loiter_check_s
    flight["releases"] = {
        tr.name: {"released_s": _r(tr.released_s), "release_error_s": _r(tr.release_error_s)} for tr in traces
    }
    flight["waypoint_times"] = wp_times
    extra = []
    if runs > 1:
        tracks = {0: track_of(traces), **{k: journal.tracks[k] for k in range(1, runs)}}
        extra = [
            (plan_dir / CSV_NAME, csv_bytes(summaries)),
            (plan_dir / PARQUET_NAME, parquet_bytes(summaries)),
            (plan_dir / TRACKS_NAME, tracks_parquet_bytes(tracks, flight["plan_sha256"])),
        ]
    written = write_outputs(plan_dir, traces, flight, plan.home_alt_amsl_m, plan.n_items, extra)
    if runs > 1:
        # here, not at the top: matplotlib is 0.2 s of every single flight's and every worker's start-up
        from flightsim.monte_carlo_figure import write_monte_carlo_figure

        title = (
            f"{plan.scenario.name}: {runs} Monte Carlo flights, seed {seed}, schedule keeping "
            f"{'on' if keep_schedule else 'off'}"
        )
        written.append(write_monte_carlo_figure(plan_dir / MC_FIGURE, summaries, plan.scenario.flight, title))
        journal.remove()  # every run is in monte_carlo.csv now
    else:  # a single flight: no Monte Carlo files of an earlier call left to contradict flight.json
        PlanFolder(plan_dir).remove(CSV_NAME, PARQUET_NAME, TRACKS_NAME, MC_FIGURE)
    return FlightReport(
        plan_dir, res, tuple(summaries), tuple(written), planned_by, wp_times, plan.scenario.flight, keep_schedule
    )


def _r(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), 3)


def _waypoint_times(sched: dict | None, tr: Trace) -> list[dict]:
    """Per scheduled waypoint: the schedule's time and when the autopilot completed it (route clock)."""
    if sched is None:
        return []
    return [
        {"seq": int(w["seq"]), "predicted_s": float(w["eta_s"]), "flown_s": _r(tr.reached_s.get(int(w["seq"])))}
        for w in sched.get("waypoints", [])
    ]
