"""What a plan will cost before it starts: memory, path evaluations and time, and a limit on them.

The figures are measured on the 2-core, 24 GiB machine the project is developed on (cooperative
plateau_3uav, cm-pio, 3 to 5 iterations; `benchmarks/planner_bench.py` has the throughput at full length):

- the flocks and their evaluation scale with UAVs x population x waypoints: 340 MB for 3 UAVs at population
  1000 x 100 waypoints (about 1.1 kB per UAV-path-waypoint), on top of about 80 MB of program;
- the terrain envelope holds about 3 float arrays of its 50 m nodes (20 km square: 1.3 MB a grid; 200 km
  square: 128 MB a grid, 0.3 GB peak while it is built, 40 s);
- time: 6-13 microseconds per UAV-path-waypoint-iteration (the default plateau_3uav plan: 1.2-2.3 s).

`plan_estimate` turns a scenario into those numbers (with a leg-length factor: legs are sampled for the
terrain check every 400 m, so a larger space costs more per waypoint); `check_plan_resources` refuses a plan
that needs more than half of this machine's memory or more than MAX_PLAN_S, with one line that says what
it needs and what to lower, unless `force` (the CLI's `--force`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from planner.scenario import Scenario, ScenarioError

PROGRAM_BYTES = 80e6
BYTES_PER_PATH_WAYPOINT = 1.2e3  # per UAV, population member and waypoint
SECONDS_PER_PATH_WAYPOINT_ITERATION = 13e-6  # the slow end of the measured range
GRID_CELL_M = 50.0  # planner.terrain.TerrainGrid's fine cell
GRID_ARRAYS = 3.0  # the envelope, the filter's output and the coarse grid, at their peak
REFERENCE_DIAGONAL_M = 28_284.0  # plateau_3uav's 20 km square, where the figures were measured
MEMORY_FRACTION = 0.5  # of the machine's physical memory
MAX_PLAN_S = 2 * 3600.0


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


def plan_estimate(scenario: Scenario) -> PlanEstimate:
    alg, sp = scenario.algorithm, scenario.space
    n_uav = len(scenario.uavs)
    legs = max(1.0, math.hypot(sp.x_max_m, sp.y_max_m) / REFERENCE_DIAGONAL_M)
    path_waypoints = n_uav * alg.population * alg.waypoints * legs
    nodes = (math.ceil(sp.x_max_m / GRID_CELL_M) + 1) * (math.ceil(sp.y_max_m / GRID_CELL_M) + 1)
    memory = PROGRAM_BYTES + nodes * 8.0 * GRID_ARRAYS + path_waypoints * BYTES_PER_PATH_WAYPOINT
    iterations = alg.map_compass_iterations + alg.landmark_iterations
    seconds = path_waypoints * iterations * SECONDS_PER_PATH_WAYPOINT_ITERATION
    return PlanEstimate(memory, n_uav * alg.population * iterations, seconds)


def _gb(x: float) -> str:
    return f"{x / 1e9:.1f} GB"


def check_plan_resources(
    scenario: Scenario, path: str, force: bool = False, memory_bytes: float | None = None
) -> PlanEstimate:
    """The estimate; ScenarioError (one line) if it is over a limit and not `force`."""
    est = plan_estimate(scenario)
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
