"""The Monte Carlo's flights: run 0 (the nominal flight) and runs 1..N-1 of any flight engine, flown
through one executor call and journaled as they finish.

    shared = MonteCarloInputs(PlanInputs.read(folder), None, 1.0, 120.0, False)   # engine "jsbsim"
    nominal = fly_runs(executor, shared, seqs, journal, meter, plan)

Each run is a function of its arguments only (`fly_monte_carlo_run`): a worker (executors/: a local
process or a Dask worker that does not share this file system) unpacks the plan's bytes
(flightsim/plan_inputs.py), asks the engine named in `shared` to load them once (flightsim/engine.py
`Engine.load`), flies the run with the draws of its own generator (`Engine.fly`) and checks it
(`engine.check`, the same checks for every engine). An engine that cannot fly Monte Carlo runs is
refused before anything flies, with its own reason (`Engine.monte_carlo_refusal`).

The draws and statistics are flightsim/monte_carlo.py's, the journal flightsim/monte_carlo_journal.py's;
the outputs (monte_carlo.csv, the figure) are written by flightsim/fly.py.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from executors import ExecutorError
from flightsim.checks import FlightResult
from flightsim.engine import Engine, EngineOptions, LoadedPlan, check, engine_named
from flightsim.errors import FlightError
from flightsim.monte_carlo import RunDraws, RunSummary
from flightsim.monte_carlo_journal import Journal
from flightsim.monte_carlo_tracks import RunTracks, UavTrack
from flightsim.plan_inputs import PlanInputs
from flightsim.run_meter import RunMeter
from flightsim.simulate import Trace
from planner.files.folder import PlanFolder

MAX_WORKERS = 256  # the local pool's largest size (results are the same for any count)
# The Monte Carlo's time estimate before it starts: simulated UAV-seconds a worker flies per second (the
# 200-run plateau_3uav Monte Carlo with schedule keeping: about 118 quiet, lower beside other work), the
# hold before the route start (up to HOLD_LAPS + 1 laps before the gate, then the run-in: plateau_3uav's
# longest 5.5 x 86.8 + 32.6 = 510 s), and the limit above which --runs needs --force.
UAV_SECONDS_PER_WORKER_S = 80.0
HOLD_ALLOWANCE_S = 600.0
MAX_MONTE_CARLO_S = 6 * 3600.0
MAX_POOL_RESTARTS = 3  # a pool whose worker died is replaced this often before the Monte Carlo gives up


@dataclass(frozen=True)
class MonteCarloInputs:
    """What every Monte Carlo run shares: sent once to each worker (executors/)."""

    inputs: PlanInputs
    aircraft: str | None
    wind_scale: float
    loiter_check_s: float
    keep_schedule: bool
    engine: str = "jsbsim"  # flightsim/engine.py ENGINES

    def options(self) -> EngineOptions:
        return EngineOptions(self.aircraft, self.keep_schedule, self.loiter_check_s)


_PLANS: dict[tuple, tuple[Engine, LoadedPlan]] = {}  # in a worker: the plans it has loaded (one per Monte Carlo)
_PLANS_LOCK = threading.Lock()  # a Dask worker may run tasks in threads


def _worker_plan(shared: MonteCarloInputs) -> tuple[Engine, LoadedPlan]:
    key = (shared.engine, shared.inputs.digest, shared.aircraft, shared.keep_schedule, shared.loiter_check_s)
    with _PLANS_LOCK:
        if key not in _PLANS:
            with shared.inputs.unpacked() as d:
                _PLANS.clear()  # one Monte Carlo at a time per worker is the common case: keep memory flat
                engine = engine_named(shared.engine)
                _PLANS[key] = (engine, engine.load(PlanFolder(d, FlightError), shared.options()))
        return _PLANS[key]


def track_of(traces: list[Trace]) -> RunTracks:
    return {tr.name: UavTrack.of(tr.t_s, tr.xyz_m) for tr in traces}


def fly_monte_carlo_run(
    shared: MonteCarloInputs, item: tuple[int, np.random.SeedSequence]
) -> tuple[RunSummary, RunTracks]:
    """One Monte Carlo run, on whatever worker the executor picks: a function of its arguments only."""
    run, seq = item
    engine, plan = _worker_plan(shared)
    flown = engine.fly(plan, run, seq, shared.wind_scale)
    return RunSummary.of(run, flown.draws, check(plan, flown)), track_of(flown.traces)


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
    engine, plan = _worker_plan(shared)
    flown = engine.fly(plan, 0, seq, shared.wind_scale)
    return Nominal(flown.draws, flown.traces, check(plan, flown))


def monte_carlo_estimate_s(plan: LoadedPlan, runs: int, workers: int, loiter_check_s: float) -> float:
    """Wall seconds `runs` flights of the plan take on `workers` processes flying at once (at most
    one per core: the caller passes min(pool, usable_cores())), by UAV_SECONDS_PER_WORKER_S."""
    per_uav_s = (plan.planned_arrival_s or plan.max_time_s) + loiter_check_s + HOLD_ALLOWANCE_S
    return runs * len(plan.scenario.uavs) * per_uav_s / UAV_SECONDS_PER_WORKER_S / min(workers, runs)


def at_once(executor) -> int:
    """How many runs fly at once: a local pool's processes beyond the cores only share them."""
    from executors.local import LocalPool

    return min(executor.workers, usable_cores()) if isinstance(executor, LocalPool) else executor.workers


def check_monte_carlo(
    engine: Engine, plan_dir: Path, plan: LoadedPlan, runs: int, workers: int, loiter_check_s: float, force: bool
) -> None:
    """Refuse, before anything flies, a Monte Carlo the engine cannot fly, or one estimated to take more
    than MAX_MONTE_CARLO_S (unless `force`)."""
    refusal = engine.monte_carlo_refusal()
    if refusal is not None:
        raise FlightError(f"--runs {runs}: {refusal}")
    if force:
        return
    est = monte_carlo_estimate_s(plan, runs, workers, loiter_check_s)
    if est > MAX_MONTE_CARLO_S:
        raise FlightError(
            f"{plan_dir}: --runs {runs}: {runs} flights of {len(plan.scenario.uavs)} UAVs take about "
            f"{est / 3600:.1f} h on {min(workers, runs)} worker(s); allowed "
            f"{MAX_MONTE_CARLO_S / 3600:g} h; fly fewer runs, or pass --force (an interrupted "
            "Monte Carlo resumes where it stopped)"
        )


def fly_runs(
    executor,
    shared: MonteCarloInputs,
    seqs: list[np.random.SeedSequence],
    journal: Journal,
    meter: RunMeter,
    plan: LoadedPlan,
    on_nominal: Callable[[Nominal], None] | None = None,
) -> Nominal:
    """Run 0 and the runs 1..N-1 the journal lacks, in one executor call (run 0 first); each run k > 0
    is journaled as it finishes (a worker that dies has its runs flown again: executors/). Returns run 0.
    `on_nominal(run 0)` is called as soon as run 0 is back, while the other runs still fly: the outputs
    made from run 0 alone are made there, not after the last run, when all but one core would wait."""
    runs = len(seqs)
    items = {0: (0, seqs[0])} | {k: (k, seqs[k]) for k in range(1, runs) if k not in journal.done}
    n_at_once = at_once(executor)
    est_s = monte_carlo_estimate_s(plan, len(items), n_at_once, shared.loiter_check_s)
    one_s = monte_carlo_estimate_s(plan, len(items), 1, shared.loiter_check_s)
    meter.say(
        f"Monte Carlo: {len(items) - 1} runs and the nominal flight to fly on {executor.description} "
        f"({min(n_at_once, len(items))} at once), about {est_s / 60:.1f} min (one worker: {one_s / 60:.1f} min)"
    )
    nominal = None
    try:
        for key, out in executor.map_unordered(fly_pool_item, shared, items):
            if key == 0:
                nominal = out
                if on_nominal is not None:
                    on_nominal(out)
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
