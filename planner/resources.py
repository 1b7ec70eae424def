"""What a plan will cost before it starts: memory, path evaluations and time, and a limit on them.

The figures are measured on the 2-core, 24 GiB machine the project is developed on (cooperative
plateau_3uav, cm-pio, 3 to 5 iterations; `benchmarks/planner_bench.py` has the throughput at full length):

- the flocks and their evaluation scale with UAVs x population x waypoints: 340 MB for 3 UAVs at population
  1000 x 100 waypoints (about 1.1 kB per UAV-path-waypoint), on top of about 80 MB of program;
- the terrain envelope holds about 3 float arrays of its 50 m nodes (20 km square: 1.3 MB a grid; 200 km
  square: 128 MB a grid, 0.3 GB peak while it is built, 40 s);
- time: 6-13 microseconds per UAV-path-waypoint-iteration (the default plateau_3uav plan: 1.2-2.3 s).

- the CMA-ES stage (`route+cma`, `cma`, `route+pycma`) keeps a D x D covariance per UAV, D = 2 (waypoints - 2),
  about CMA_ARRAYS such arrays at once, and decomposes it every generation (numpy's eigh: 0.5 ns x D^3 on
  one idle core, up to 10 ns x D^3 with the BLAS threads of a loaded 2-core machine; a 251-waypoint plan
  of 3 UAVs spent more than 300 s there). With 11 waypoints that is nothing; with 1000 (D = 1996) it is
  0.6 GB and hours: the fuzzed plan that ran 12 minutes in silence at 670 MB (issue 30).

`plan_estimate` turns a scenario into those numbers (with a leg-length factor: legs are sampled for the
terrain check every 400 m, so a larger space costs more per waypoint); `check_plan_resources` refuses a plan
that needs more than half of this machine's memory or more than MAX_PLAN_S, with one line that says what
it needs and what to lower, unless `force` (the CLI's `--force`). Before that, and whatever `force`, it
refuses what no plan can fly (`check_flyable`): more waypoints than a profile's legs allow within its
length, or a top speed whose turns do not fit the flight space.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from planner.optimizer import CMA, PYCMA
from planner.world.scenario import Scenario, ScenarioError

G_MPS2 = 9.80665

PROGRAM_BYTES = 80e6
BYTES_PER_PATH_WAYPOINT = 1.2e3  # per UAV, population member and waypoint
SECONDS_PER_PATH_WAYPOINT_ITERATION = 13e-6  # the slow end of the measured range
GRID_CELL_M = 50.0  # planner.world.terrain.TerrainGrid's fine cell
GRID_ARRAYS = 3.0  # the envelope, the filter's output and the coarse grid, at their peak
REFERENCE_DIAGONAL_M = 28_284.0  # plateau_3uav's 20 km square, where the figures were measured
MEMORY_FRACTION = 0.5  # of the machine's physical memory
MAX_PLAN_S = 2 * 3600.0
CMA_ARRAYS = 6.0  # C, B, the rank-one and rank-mu updates, the symmetrised C and eigh's work space
EIGH_SECONDS_PER_D3 = 1e-8  # the slow end measured (498 x 498 under load: 0.3-1.2 s)
CMA_GENERATIONS = 80  # planner.cmaes.GENERATIONS (not imported: that module is the planner's, loaded later)
WARN_PLAN_S = 120.0  # the CLI says how long a plan will take when it is longer than this


@dataclass(frozen=True)
class PlanEstimate:
    memory_bytes: float
    evaluations: int  # path evaluations: UAVs x population x iterations
    seconds: float


def physical_memory_bytes() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # not a POSIX system that says: assume 8 GiB
        return 8.0 * 2**30


def _uses_cma(algorithm: str | None) -> bool:
    return algorithm is not None and algorithm.rsplit("+", 1)[-1] in (CMA, PYCMA)


def plan_estimate(scenario: Scenario, algorithm: str | None = None) -> PlanEstimate:
    """Memory, path evaluations and seconds of a plan; `algorithm` (a planner.optimizer.PLANNERS name) adds
    the CMA-ES stage's covariances where it has one."""
    alg, sp = scenario.algorithm, scenario.space
    n_uav = len(scenario.uavs)
    legs = max(1.0, math.hypot(sp.x_max_m, sp.y_max_m) / REFERENCE_DIAGONAL_M)
    path_waypoints = n_uav * alg.population * alg.waypoints * legs
    nodes = (math.ceil(sp.x_max_m / GRID_CELL_M) + 1) * (math.ceil(sp.y_max_m / GRID_CELL_M) + 1)
    memory = PROGRAM_BYTES + nodes * 8.0 * GRID_ARRAYS + path_waypoints * BYTES_PER_PATH_WAYPOINT
    iterations = alg.map_compass_iterations + alg.landmark_iterations
    seconds = path_waypoints * iterations * SECONDS_PER_PATH_WAYPOINT_ITERATION
    if _uses_cma(algorithm):
        dim = 2.0 * (alg.waypoints - 2)
        memory += CMA_ARRAYS * n_uav * dim * dim * 8.0
        seconds += CMA_GENERATIONS * n_uav * EIGH_SECONDS_PER_D3 * dim**3
    return PlanEstimate(memory, n_uav * alg.population * iterations, seconds)


def _gb(x: float) -> str:
    return f"{x / 1e9:.1f} GB"


def max_waypoints(max_length_m: float, min_leg_m: float) -> float:
    """The most waypoints (start and target included) a path can have: every leg at least min_leg_m (eq 2)
    and the whole path at most max_length_m (eq 1)."""
    return math.inf if min_leg_m <= 0.0 else math.floor(max_length_m / min_leg_m) + 1


def turn_radius_m(speed_mps: float, bank_deg: float) -> float:
    return speed_mps**2 / (G_MPS2 * math.tan(math.radians(bank_deg)))


def check_flyable(scenario: Scenario, path: str) -> None:
    """ScenarioError (one line, the key and its allowed range) where no plan can be flown, before any
    planning: more waypoints than a profile's legs allow (every path would break eq 1 or eq 2, however
    long the planner searched), or a profile whose top speed turns on a hold circle wider than the flight
    space (the holds, run-ins and fly-by arcs are sized by that radius; 400 m/s at 30 degrees of bank
    turns on 28 km)."""
    alg, sp = scenario.algorithm, scenario.space
    used = {u.profile.name: u.profile for u in scenario.uavs}
    for p in used.values():
        most = max_waypoints(p.max_length_m, p.min_leg_m)
        if alg.waypoints > most:
            raise ScenarioError(
                f"{path}: algorithm.waypoints: {alg.waypoints} waypoints make {alg.waypoints - 1} legs of at least "
                f"profiles.{p.name}.min_leg_m = {p.min_leg_m:g} m, longer than profiles.{p.name}.max_length_m = "
                f"{p.max_length_m:g} m: no path can be feasible; allowed [3, {most:g}]"
            )
    side_m = min(sp.x_max_m, sp.y_max_m)
    factor = scenario.mission.hold_radius_factor
    for p in used.values():
        hold_m = factor * turn_radius_m(p.max_mps, p.max_bank_deg)
        if 2.0 * hold_m > side_m:
            top = math.sqrt(G_MPS2 * math.tan(math.radians(p.max_bank_deg)) * side_m / (2.0 * factor))
            raise ScenarioError(
                f"{path}: profiles.{p.name}.max_mps: {p.max_mps:g} m/s at max_bank_deg = {p.max_bank_deg:g} turns "
                f"on a hold circle {hold_m / 1000:.1f} km in radius (mission.hold_radius_factor {factor:g}), wider "
                f"than the {sp.x_max_m / 1000:g} x {sp.y_max_m / 1000:g} km flight space; allowed "
                f"[min_mps, {math.floor(top):g}] m/s here (or a larger space or bank)"
            )


def check_plan_resources(
    scenario: Scenario,
    path: str,
    force: bool = False,
    memory_bytes: float | None = None,
    algorithm: str | None = None,
) -> PlanEstimate:
    """The estimate; ScenarioError (one line) if no plan can be flown (`check_flyable`, whatever `force`)
    or if it is over a limit and not `force`."""
    check_flyable(scenario, path)
    est = plan_estimate(scenario, algorithm)
    if force:
        return est
    have = physical_memory_bytes() if memory_bytes is None else memory_bytes
    alg = scenario.algorithm
    what = (
        f"{len(scenario.uavs)} UAVs x population {alg.population} x {alg.waypoints} waypoints over a "
        f"{scenario.space.x_max_m / 1000:g} x {scenario.space.y_max_m / 1000:g} km space"
    )
    if est.memory_bytes > MEMORY_FRACTION * have:
        raise ScenarioError(
            f"{path}: algorithm: {what} needs about {_gb(est.memory_bytes)} of memory; allowed "
            f"{_gb(MEMORY_FRACTION * have)} (half of this machine's {_gb(have)}); lower "
            "algorithm.population or algorithm.waypoints, or pass --force"
        )
    if est.seconds > MAX_PLAN_S:
        raise ScenarioError(
            f"{path}: algorithm: {what} and {alg.map_compass_iterations + alg.landmark_iterations} "
            f"iterations ({est.evaluations} path evaluations) take about {est.seconds / 3600:.1f} h; "
            f"allowed {MAX_PLAN_S / 3600:g} h; lower algorithm.population, the iterations or "
            "algorithm.waypoints, or pass --force"
        )
    return est
