"""`cmpio fly DIR`: fly every UAV's mission file with a flight engine, check, write the outputs.

    report = fly_plan_dir(Path("plans/plateau"), runs=1, seed=0)
    print(report.table()); exit(0 if report.passed else 4)

The engine (flightsim/engine.py: `engine="jsbsim"`, the default) loads the plan folder's inputs and flies;
the checks (flightsim/checks.py) and the outputs are made here, once, from whatever engine flew.

Written into the folder (atomically, one batch): `flight.json` (with `engine`, per UAV `waypoint_times`
[{seq, predicted_s, flown_s}] like the SITL engine's, and the releases), `<name>.trajectory.csv`,
`<name>.tlog` of the nominal flight (run 0: the given wind scale, the zones' turbulence and the start
seeded from `seed`). Each UAV's arrival is checked against its own schedule's `arrival_time_s` (|error|
<= `flight.max_arrival_error_s`); flight.json has per UAV `planned_arrival_s` and `arrival_error_s`.

Monte Carlo (`runs` > 1): run 0 is the nominal flight; runs 1..N-1 each draw a forecast error
(flightsim/forecast_error.py), the zones' wind scale, new turbulence seeds and hold starts from their
own generator (one `np.random.SeedSequence(seed)` spawns every run's, flightsim/monte_carlo.py), flown
through the engine interface by one executor call (flightsim/monte_carlo_flights.py; executors/: a
local pool of `workers` processes, by default one per core this process may use, or the Dask cluster
at `scheduler`) from the plan's bytes (flightsim/plan_inputs.py); run 0 goes first into the same call,
so the runs fill every worker from the start. The results do not depend on the executor or the worker
count. Every run's numbers go to `monte_carlo.csv` and `monte_carlo.parquet`, its tracks to
`monte_carlo_tracks.parquet`, the statistics to the table and flight.json["monte_carlo"], the picture
to `figures/monte_carlo.png`; `passed` requires every run to pass.

The ArduPlane SITL engine flies into a folder of its own: its flight.json, tlogs and trajectories go
to `DIR/ardupilot/` as one batch (flightsim/sitl_report.py), the files above are left as they are.

Setup problems (a missing folder or mission file, an unknown aircraft, a bad wind scale, a malformed
mission or schedule file) raise `FlightError` with one line. Everything that happens in flight is a
failed check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from executors import ExecutorError, open_executor
from flightsim.checks import FlightResult, fmt, pair_lines
from flightsim.engine import Engine, EngineOptions, LoadedPlan, check, engine_named
from flightsim.errors import FlightError
from flightsim.monte_carlo import (
    CSV_NAME,
    PARQUET_NAME,
    RunSummary,
    csv_bytes,
    little_varies,
    parquet_bytes,
    statistics,
    table_lines,
)
from flightsim.monte_carlo_flights import (
    MAX_POOL_RESTARTS,
    MAX_WORKERS,
    MonteCarloInputs,
    Nominal,
    at_once,
    check_monte_carlo,
    default_workers,
    fly_runs,
    track_of,
)
from flightsim.monte_carlo_journal import Journal, JournalKey
from flightsim.monte_carlo_tracks import TRACKS_NAME, tracks_parquet_bytes
from flightsim.outputs import flight_dict, trace_files, write_outputs
from flightsim.plan_inputs import PlanInputs
from flightsim.run_meter import RunMeter
from flightsim.simulate import LOITER_CHECK_S, Trace
from flightsim.sitl_report import SitlReport, write_sitl_flight
from mission.reader import plan_digest_or_none
from planner.files.folder import PlanFolder
from planner.world.scenario import FlightChecks

MAX_WIND_SCALE = 10.0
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
            lines.append(
                f"{u.name:<10} {fmt(u.planned_arrival_s, 1):>9} {fmt(u.arrival_time_s, 1):>9} "
                f"{fmt(u.arrival_error_s, 2):>7} {'yes' if u.reached_target else 'NO':>6} "
                f"{fmt(u.min_clearance_m, 0):>8} {fmt(sum(u.time_in_wind_zones_s), 1):>7} "
                f"{fmt(u.xtrack.rms, 1):>12} {fmt(u.altitude.rms, 1):>9} {fmt(u.airspeed.rms, 2):>11}"
            )
        lines.extend(pair_lines(res))
        lines.append(f"arrival spread {fmt(res.arrival_spread_s, 2)} s")
        if any(self.waypoint_times.values()):
            lines.append("waypoint times (route clock, s): planned / flown / difference")
            for name, rows in self.waypoint_times.items():
                cells = [
                    f"{r['seq']}: {r['predicted_s']:.1f}/{fmt(r['flown_s'], 1)}/"
                    f"{fmt(None if r['flown_s'] is None else r['flown_s'] - r['predicted_s'], 2)}"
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


def _check_wind_scale(wind_scale: float) -> float:
    try:
        ws = float(wind_scale)
    except (TypeError, ValueError):
        raise FlightError(f"wind_scale: {wind_scale!r} is not a number; allowed [0, {MAX_WIND_SCALE:g}]") from None
    if not math.isfinite(ws) or not 0.0 <= ws <= MAX_WIND_SCALE:
        raise FlightError(f"wind_scale: {wind_scale!r} is out of range; allowed [0, {MAX_WIND_SCALE:g}]")
    return ws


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
    engine: str | Engine = "jsbsim",
) -> FlightReport | SitlReport:
    """Fly, check and write the outputs of a plan folder (see the module docstring). A Monte Carlo
    estimated to take more than MAX_MONTE_CARLO_S is refused unless `force`. Its runs fly on a local
    pool of `workers` processes (default: one per core this process may use, `default_workers`), or
    on the Dask cluster whose scheduler is at `scheduler` (else $CMPIO_SCHEDULER): executors/.
    `warn(text)`: told, once every input is checked, when the Monte Carlo would draw almost nothing.
    `engine`: an Engine, or the name of one (flightsim/engine.py ENGINES). An engine that keeps logs
    of its own (SITL: `Flown.folder`) is reported by flightsim/sitl_report.py into DIR/<engine name>/,
    a SitlReport."""
    plan_dir = Path(plan_dir)
    eng = engine_named(engine) if isinstance(engine, str) else engine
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
    refusal = eng.monte_carlo_refusal() if runs > 1 else None
    if refusal is not None:  # before anything is read or opened
        raise FlightError(f"--runs {runs}: {refusal}")
    options = EngineOptions(aircraft, bool(keep_schedule), float(loiter_check_s))
    plan = eng.load(PlanFolder(plan_dir, FlightError), options)
    if runs == 1:
        return _fly_and_write(
            eng, plan_dir, plan, aircraft, ws, 1, seed, progress, float(loiter_check_s), bool(keep_schedule), None
        )
    say = _Forward()
    try:
        executor = open_executor(scheduler, workers, say=say, max_restarts=MAX_POOL_RESTARTS)
    except ExecutorError as err:
        raise FlightError(f"--scheduler: {err}") from None
    with executor:
        check_monte_carlo(eng, plan_dir, plan, runs, at_once(executor), float(loiter_check_s), force)
        quiet = little_varies(plan.scenario.flight, str(plan_dir / "scenario.toml"))
        if quiet and warn is not None:
            warn(quiet)
        return _fly_and_write(
            eng,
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
    eng: Engine,
    plan_dir: Path,
    plan: LoadedPlan,
    aircraft: str | None,
    ws: float,
    runs: int,
    seed: int,
    progress: bool,
    loiter_check_s: float,
    keep_schedule: bool,
    executor,
    say: _Forward | None = None,
) -> FlightReport | SitlReport:
    seqs = np.random.SeedSequence(seed).spawn(runs)
    journal = None
    made = {}  # the Monte Carlo's: run 0's trajectory and tlog files, made while the other runs fly
    if runs == 1:  # one flight, here, with a bar of its route seconds
        bar = None
        if progress:
            from tqdm import tqdm

            total = round(plan.planned_arrival_s or plan.max_time_s) + round(loiter_check_s)
            bar = tqdm(total=total, unit="route s", desc=f"flying {plan_dir.name}", leave=False, disable=None)

        def tick(t_s: float) -> None:  # the hold (t < 0) shows as 0
            bar.update(max(0, min(round(t_s), bar.total) - bar.n))

        flown = eng.fly(plan, 0, seqs[0], ws, tick if bar is not None else None)
        if bar is not None:
            bar.close()
        if flown.folder is not None:  # the engine's own logs: DIR/<engine>/, the files in DIR untouched
            return write_sitl_flight(plan_dir, eng.name, plan, flown, keep_schedule)
        draws0, traces, res = flown.draws, flown.traces, check(plan, flown)
        summaries = [RunSummary.of(0, draws0, res)]
    else:  # run 0 and the others in one executor call
        inputs = PlanInputs.read(plan_dir)
        key = JournalKey(inputs.digest, seed, ws, loiter_check_s, aircraft, keep_schedule)
        journal = Journal.open(plan_dir, key)
        meter = RunMeter(runs - 1, len([k for k in journal.done if k < runs]), progress)
        if say is not None:
            say.to = lambda text: meter.say(f"Monte Carlo: {text}")

        def on_nominal(nom: Nominal) -> None:
            made["files"] = trace_files(plan_dir, nom.traces, plan.home_alt_amsl_m, plan.n_items)
            _import_the_end()

        try:
            shared = MonteCarloInputs(inputs, aircraft, ws, loiter_check_s, keep_schedule, eng.name)
            nominal = fly_runs(executor, shared, seqs, journal, meter, plan, on_nominal)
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
    aircraft_names = plan.aircraft_by_uav
    flight = flight_dict(
        res, plan.scenario.name, aircraft_names, ws, seed, report.monte_carlo, plan_sha256=plan_digest_or_none(plan_dir)
    )
    flight["passed"] = report.passed
    flight["engine"] = eng.name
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
    written = write_outputs(plan_dir, traces, flight, plan.home_alt_amsl_m, plan.n_items, extra, made.get("files"))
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


def _import_the_end() -> None:
    """What the end of a Monte Carlo imports (matplotlib, 0.4 s), imported while its runs fly. Not pyarrow
    (0.1 s): importing it starts threads, and a pool whose worker died is replaced by forking this process."""
    import flightsim.monte_carlo_figure  # noqa: F401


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
