"""Plan a whole scenario: build the problems, run the optimizer, judge the result as a set.

`plan_scenario()` is the planner's public entry point; `PlanResult.to_dict()` is the content of
`plan.json` (no wall-clock time in it, so the same seed gives the same bytes).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from planner import compiled
from planner import cooperation as co
from planner import wind_timing as wt
from planner.encoding import Encoding, FloorGrid
from planner.files.plan_file import PLAN_FORMAT, PLAN_VERSION
from planner.flocks import UNFLYABLE_TIME_S, CooperativeFlocks, IndependentFlocks
from planner.optimizer import (
    ABLATIONS,
    CMA,
    DEFAULT_PLANNER,
    PLANNERS,
    PYCMA,
    ROUTE_PREFIX,
    OptimizeResult,
    minimize,
)
from planner.problem import PathProblem
from planner.violation_report import describe_violations
from planner.world.scenario import Algorithm, Scenario
from planner.world.terrain import TerrainGrid


@dataclass
class UavPlan:
    name: str
    profile: str
    waypoints_m: np.ndarray  # (n_wp, 3)
    length_m: float
    cost: dict[str, float]
    fitness: float
    feasible: bool
    violations: dict[str, float]
    speed_mps: float
    window_s: tuple[float, float]
    best_objective_per_iteration: list[float]
    coordination_per_iteration: list[float]


@dataclass
class PlanResult:
    scenario: str
    algorithm: str
    seed: int
    mode: str
    evaluations: int
    feasible: bool
    reasons: list[str]
    arrival_time_s: float | None
    separation: list[dict]
    uavs: list[UavPlan]

    def to_dict(self) -> dict:
        def r(x: float, nd: int = 3) -> float:
            return round(float(x), nd)

        return {
            "format": PLAN_FORMAT,
            "version": PLAN_VERSION,
            "scenario": self.scenario,
            "algorithm": self.algorithm,
            "seed": self.seed,
            "mode": self.mode,
            "evaluations": self.evaluations,
            "feasible": self.feasible,
            "reasons": self.reasons,
            "arrival_time_s": None if self.arrival_time_s is None else r(self.arrival_time_s),
            "separation": [
                {
                    "a": s["a"],
                    "b": s["b"],
                    "min_early_m": r(s["min_early_m"], 2),
                    "min_late_m": r(s["min_late_m"], 2),
                    **({"min_run_out_m": r(s["min_run_out_m"], 2)} if "min_run_out_m" in s else {}),
                }
                for s in self.separation
            ],
            "uavs": [
                {
                    "name": u.name,
                    "profile": u.profile,
                    "waypoints_m": [[r(v, 4) for v in p] for p in u.waypoints_m],
                    "length_m": r(u.length_m),
                    "cost": {k: r(v, 4) for k, v in u.cost.items()},
                    "fitness": r(u.fitness, 4),
                    "feasible": u.feasible,
                    "violations": {k: r(v, 4) for k, v in u.violations.items()},
                    "speed_mps": r(u.speed_mps, 4),
                    "window_s": [r(u.window_s[0]), r(u.window_s[1])],
                    "best_objective_per_iteration": [r(v, 3) for v in u.best_objective_per_iteration],
                    "coordination_per_iteration": [r(v, 4) for v in u.coordination_per_iteration],
                }
                for u in self.uavs
            ],
        }


def build_problems(scenario: Scenario) -> tuple[list[PathProblem], list[Encoding]]:
    grid = TerrainGrid.build(scenario.terrain, scenario.space)
    a = scenario.algorithm
    problems, encodings = [], []
    for i, u in enumerate(scenario.uavs):
        problem = PathProblem(scenario, i, grid)
        problems.append(problem)
        encodings.append(
            Encoding(
                start_m=np.array(u.start_m, dtype=float),
                target_m=np.array(u.target_m, dtype=float),
                n_wp=a.waypoints,
                lateral_limit_m=a.lateral_limit_m,
                z_min_m=0.0,
                z_max_m=u.profile.ceiling_m,
                floor_m=problem.floor_m,
                floor_grid=FloorGrid(grid.upper_m, grid.cell_m, u.profile.min_clearance_m),
                space_xy_m=(scenario.space.x_max_m, scenario.space.y_max_m),
            )
        )
    return problems, encodings


def seed_generator(seed: int, stream: int = 0) -> np.random.Generator:
    """All randomness of a run flows from one seed through SeedSequence."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stream])))


def plan_scenario(
    scenario: Scenario,
    algorithm: str = DEFAULT_PLANNER,
    seed: int = 0,
    cooperative: bool = True,
    callback: Callable[[int, int], None] | None = None,
) -> PlanResult:
    if algorithm not in PLANNERS + ABLATIONS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(PLANNERS)}")
    with compiled.choose(uses_kernels(scenario, algorithm)):  # the same plan either way, see planner/compiled.py
        problems, encodings = build_problems(scenario)
        flocks = (
            CooperativeFlocks(scenario, problems, encodings) if cooperative else IndependentFlocks(problems, encodings)
        )
        result = optimize(flocks, problems, encodings, algorithm, scenario.algorithm, seed_generator(seed), callback)
        waypoints = [e.decode(x) for e, x in zip(encodings, result.X, strict=True)]
        return judge(scenario, algorithm, seed, cooperative, waypoints, problems, result)


def evaluations_per_uav(scenario: Scenario, algorithm: str) -> int:
    """About how many candidate paths `algorithm` evaluates per UAV: CMA-ES's generations times its
    population (4 + 3 ln D) and elite, a flock algorithm's population times its iterations."""
    a = scenario.algorithm
    if algorithm.removeprefix(ROUTE_PREFIX) in (CMA, PYCMA):
        from planner.cmaes import GENERATIONS

        n_dim = 2 * (a.waypoints - 2)  # planner/encoding.py: a lateral offset and a height per free waypoint
        return GENERATIONS * (4 + int(3 * math.log(n_dim)) + 1)
    return a.population * (a.map_compass_iterations + a.landmark_iterations)


def uses_kernels(scenario: Scenario, algorithm: str = DEFAULT_PLANNER) -> bool:
    """Whether planning `scenario` with `algorithm` uses the compiled kernels (where they pay, planner/compiled.py)."""
    return compiled.pays(len(scenario.uavs), evaluations_per_uav(scenario, algorithm))


def prepare(scenario: Scenario, algorithm: str = DEFAULT_PLANNER, cooperative: bool = True) -> bool:
    """The one-off work of planning `scenario`, done ahead so that a caller can time it apart from the
    planning (timing.json): the terrain envelope (kept for plan_scenario), the planner's modules and,
    where they are used, the compiled kernels, loaded by one throwaway evaluation with its own generator
    (the plan's draws are untouched). Returns whether the kernels are used. Nothing it does changes a plan."""
    use = uses_kernels(scenario, algorithm)
    TerrainGrid.build(scenario.terrain, scenario.space)
    base = algorithm.removeprefix(ROUTE_PREFIX)
    modules = ["planner.route"] if algorithm.startswith(ROUTE_PREFIX) else []
    modules += ["planner.cmaes"] if base in (CMA, PYCMA) else []
    modules += ["cma"] if base == PYCMA else []
    for name in modules:
        importlib.import_module(name)
    if use:
        with compiled.choose(True):
            problems, encodings = build_problems(scenario)
            flocks = (
                CooperativeFlocks(scenario, problems, encodings)
                if cooperative
                else IndependentFlocks(problems, encodings)
            )
            X = flocks.initial(np.random.default_rng(0), 2)
            flocks.set_reference(X[:, 0])
            flocks.evaluate(X)
    return use


def optimize(
    flocks: IndependentFlocks,
    problems: list[PathProblem],
    encodings: list[Encoding],
    algorithm: str,
    params: Algorithm,
    rng: np.random.Generator,
    callback: Callable[[int, int], None] | None = None,
) -> OptimizeResult:
    """Run one of PLANNERS (or an ablation) on the flocks: for route+... the route stage first seeds
    them (`flocks.seed_positions`), then CMA-ES refines or the flock algorithm runs."""
    base = algorithm.removeprefix(ROUTE_PREFIX)
    seeds = None
    if algorithm.startswith(ROUTE_PREFIX):
        from planner.route import route_position

        seeds = [route_position(p, e) for p, e in zip(problems, encodings, strict=True)]
    flocks.seed_positions = seeds
    if base in (CMA, PYCMA):
        from planner.cmaes import SIGMA0, SIGMA0_RANDOM, refine

        start = flocks.initial(rng, 1)[:, 0]  # the route where there is one, else a random position
        sigma0 = SIGMA0 if seeds is not None and all(s is not None for s in seeds) else SIGMA0_RANDOM
        return refine(flocks, start, rng, sigma0, callback=callback, strategies=base)
    return minimize(flocks, base, params, rng, callback)


def judge(scenario, algorithm, seed, cooperative, waypoints, problems, result=None) -> PlanResult:
    """Evaluate a set of paths: each path's cost and constraints, then timing and separation."""
    uavs = scenario.uavs
    prof = [u.profile for u in uavs]
    reasons: list[str] = []
    evals = [p.evaluate(w) for p, w in zip(problems, waypoints, strict=True)]
    lengths = np.array([float(e.length_m) for e in evals])
    vmin, vmax = co.planning_speed_range(np.array([p.min_mps for p in prof]), np.array([p.max_mps for p in prof]))
    vcruise = np.array([p.cruise_mps for p in prof])
    fc, base = scenario.wind, scenario.origin.base_altitude_msl_m
    if fc.is_calm:
        windows = co.arrival_window(lengths, vmin, vmax)
        cruise_times = lengths / vcruise
    else:  # eq 34 in the forecast wind (planner.wind_timing)
        windows = np.stack(
            [wt.arrival_window_s(w, lo, hi, fc, base) for w, lo, hi in zip(waypoints, vmin, vmax, strict=True)]
        )
        cruise_times = np.array(
            [float(wt.path_time_s(w, v, fc, base)) for w, v in zip(waypoints, vcruise, strict=True)]
        )
        reasons.extend(_unflyable_legs(uavs, waypoints, vmax, fc, base))
        # An unflyable path (+inf) is written as UNFLYABLE_TIME_S: plan.json holds finite numbers only.
        windows, cruise_times = np.minimum(windows, UNFLYABLE_TIME_S), np.minimum(cruise_times, UNFLYABLE_TIME_S)
    for u, e, prob, w in zip(uavs, evals, problems, waypoints, strict=True):
        if not bool(e.feasible):
            reasons.extend(
                describe_violations(prob, w, u.name, e.violations) or [f"{u.name}: path violates its constraints"]
            )

    if cooperative:
        arr = co.common_arrival_time(windows, cruise_times)
        T = arr.time_s
        late, early = arr.late_uav, arr.early_uav
        if not arr.feasible:
            reasons.append(
                f"arrival windows do not overlap (eq 35): {uavs[late].name} cannot arrive before "
                f"{arr.overlap_s[0]:.1f} s but {uavs[early].name} must arrive by "
                f"{arr.overlap_s[1]:.1f} s (gap {arr.gap_s:.1f} s)"
            )
            if not fc.is_calm:
                reasons.extend(_outside_windows(uavs, windows, T))
        if fc.is_calm:
            speeds = lengths / T
        else:
            speeds = np.array(
                [
                    float(wt.tas_for_time_mps(w, T, lo, hi, fc, base))
                    for w, lo, hi in zip(waypoints, vmin, vmax, strict=True)
                ]
            )
        times = np.full(len(uavs), T)
    else:
        T = None
        speeds = vcruise.copy()
        times = cruise_times

    # Separation on a common clock (exact, see cooperation.min_separation). Cooperative: everyone
    # arrives at T. Independent: each at its cruise speed, holding at its target once arrived.
    c = scenario.cooperation
    split = c.early_phase_fraction * float(times.max())
    sep_margin = scenario.margins.separation_m
    D_plan, d_plan = c.early_separation_m + sep_margin, c.late_separation_m + sep_margin
    separation = []
    for a, b in combinations(range(len(uavs)), 2):
        e_min, l_min = (float(v) for v in co.min_separation(waypoints[a], times[a], waypoints[b], times[b], split))
        row = {"a": uavs[a].name, "b": uavs[b].name, "min_early_m": e_min, "min_late_m": l_min}
        separation.append(row)
        if cooperative:
            m = scenario.margins
            r_min = float(
                co.run_out_separation_m(
                    waypoints[a][-1],
                    co.run_out_velocity_mps(waypoints[a], times[a]),
                    waypoints[b][-1],
                    co.run_out_velocity_mps(waypoints[b], times[b]),
                    m.run_out_s,
                    m.arrival_skew_s,
                )
            )
            row["min_run_out_m"] = r_min
            if r_min < c.late_separation_m:
                reasons.append(
                    f"{uavs[a].name} and {uavs[b].name} come {r_min:.0f} m close flying straight on "
                    f"for margins.run_out_s = {m.run_out_s:g} s past their targets, arriving up to "
                    f"margins.arrival_skew_s = {m.arrival_skew_s:g} s apart; d = {c.late_separation_m:g} m"
                )
            if e_min < D_plan:
                reasons.append(
                    f"{uavs[a].name} and {uavs[b].name} come {e_min:.0f} m close before "
                    f"{c.early_phase_fraction:.0%} of the flight time; D = {c.early_separation_m:g} m "
                    f"+ margins.separation_m = {sep_margin:g} m"
                )
            if l_min < d_plan:
                reasons.append(
                    f"{uavs[a].name} and {uavs[b].name} come {l_min:.0f} m close after "
                    f"{c.early_phase_fraction:.0%} of the flight time; d = {c.late_separation_m:g} m "
                    f"+ margins.separation_m = {sep_margin:g} m"
                )

    n_iter = result.best_objective_per_iteration.shape[1] if result is not None else 0
    plans = []
    for i, (u, e) in enumerate(zip(uavs, evals, strict=True)):
        plans.append(
            UavPlan(
                name=u.name,
                profile=u.profile.name,
                waypoints_m=waypoints[i],
                length_m=float(e.length_m),
                cost={"distance_m": float(e.distance_m), "altitude_m": float(e.altitude_m), "threat": float(e.threat)},
                fitness=float(e.fitness),
                feasible=bool(e.feasible),
                violations={k: float(v) for k, v in e.violations.items() if float(v) > 0},
                speed_mps=float(speeds[i]),
                window_s=(float(windows[i, 0]), float(windows[i, 1])),
                best_objective_per_iteration=(result.best_objective_per_iteration[i].tolist() if n_iter else []),
                coordination_per_iteration=(
                    result.coordination_per_iteration[i].tolist() if n_iter and cooperative else []
                ),
            )
        )
    return PlanResult(
        scenario=scenario.name,
        algorithm=algorithm,
        seed=seed,
        mode="cooperative" if cooperative else "independent",
        evaluations=int(result.evaluations) if result is not None else 0,
        feasible=not reasons,
        reasons=reasons,
        arrival_time_s=T,
        separation=separation,
        uavs=plans,
    )


def _unflyable_legs(uavs, waypoints, vmax, forecast, base_altitude_msl_m) -> list[str]:
    """Reasons for legs that the forecast wind does not let a UAV fly even at its top planning speed."""
    from planner.world.wind_triangle import ground_speed_mps

    out = []
    for u, w, v in zip(uavs, waypoints, vmax, strict=True):
        d = np.diff(w, axis=0)
        h = np.hypot(d[:, 0], d[:, 1])
        track = d[:, :2] / np.maximum(h, 1e-9)[:, None]
        wind = wt.leg_winds_mps(w, forecast, base_altitude_msl_m)
        gs = ground_speed_mps(v * h / np.maximum(np.hypot(h, d[:, 2]), 1e-9), track, wind)
        for k in np.flatnonzero(np.isnan(gs) & (h > 0)):
            cross = abs(float(wind[k, 0] * track[k, 1] - wind[k, 1] * track[k, 0]))
            out.append(
                f"{u.name}: leg {k} cannot be flown in the forecast wind at {v:.1f} m/s "
                f"(crosswind {cross:.1f} m/s, wind {float(np.hypot(*wind[k])):.1f} m/s)"
            )
    return out


def _outside_windows(uavs, windows: np.ndarray, arrival_s: float) -> list[str]:
    """Per UAV whose window (in the forecast wind) misses T: by how many seconds."""
    out = []
    for u, (lo, hi) in zip(uavs, windows, strict=True):
        if lo > arrival_s:
            out.append(
                f"{u.name}: in the forecast wind it cannot arrive before {lo:.1f} s, "
                f"{lo - arrival_s:.1f} s after T = {arrival_s:.1f} s"
            )
        elif hi < arrival_s:
            out.append(
                f"{u.name}: in the forecast wind it must arrive by {hi:.1f} s, "
                f"{arrival_s - hi:.1f} s before T = {arrival_s:.1f} s"
            )
    return out
