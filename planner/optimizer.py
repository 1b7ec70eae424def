"""The optimization loop shared by PIO and CM-PIO, over one flock (sub-population) per UAV.

`minimize()` ties a flock problem, an algorithm, the iteration budget and a seeded generator
together, in the manner of pymoo's `minimize` and scipy's `rng=`. A flock problem evaluates all
flocks' pigeons at once and chooses each flock's leader X_gbest (Step 4 of the paper: in
cooperative planning, the leader is the most cooperative of the m best).

Shapes: X (F, M, D) with F flocks, M pigeons, D dimensions; objective (F, M).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from planner import cauchy, pio
from planner.world.scenario import Algorithm

ALGORITHMS = ("cm-pio", "pio")
# What `cmpio plan --algorithm` offers (planner/plan.py runs them): the flock algorithms, CMA-ES
# (planner/cmaes.py), and each seeded by the route stage (planner/route.py). "cma" runs the stacked
# strategies of planner/batched_cmaes.py, "pycma" the same algorithm as the `cma` package has it, one
# strategy object per flock (the reference the stacked one was measured against; 2-3x slower).
ROUTE_PREFIX = "route+"
CMA = "cma"
PYCMA = "pycma"
PLANNERS = (*ALGORITHMS, *(ROUTE_PREFIX + a for a in ALGORITHMS), ROUTE_PREFIX + CMA, CMA, ROUTE_PREFIX + PYCMA)
# The default of `plan_scenario` and `cmpio plan/run`: the shortest feasible sets in the cooperative
# benchmarks (benchmarks/route_bench.py; docs/model.md: Beyond the paper). CM-PIO stays as the paper has it.
DEFAULT_PLANNER = ROUTE_PREFIX + CMA
# Ablations of CM-PIO: the Cauchy mutation in one stage only (the other stage as in plain PIO).
ABLATIONS = ("cm-pio-mc", "cm-pio-lm")
_CAUCHY_MAP_COMPASS = {"cm-pio", "cm-pio-mc"}
_CAUCHY_LANDMARK = {"cm-pio", "cm-pio-lm"}


class FlockProblem(Protocol):
    lower: np.ndarray  # (F, D)
    upper: np.ndarray  # (F, D)

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Step 3: (F, n, D) random starting positions inside the box."""

    def set_reference(self, elite_X: np.ndarray) -> None:
        """Tell the problem each flock's current best (cooperation refers to the others' bests)."""

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X (F, M, D) -> (objective (F, M), coordination coefficient (F, M))."""

    def leaders(self, objective: np.ndarray, coordination: np.ndarray) -> np.ndarray:
        """Index (F,) of each flock's leader among its pigeons."""


@dataclass
class OptimizeResult:
    X: np.ndarray  # (F, D) best position of each flock
    objective: np.ndarray  # (F,)
    best_objective_per_iteration: np.ndarray  # (F, n_iter)
    coordination_per_iteration: np.ndarray  # (F, n_iter)
    evaluations: int
    iterations: int


def minimize(
    problem: FlockProblem,
    algorithm: str,
    params: Algorithm,
    rng: np.random.Generator,
    callback: Callable[[int, int], None] | None = None,
) -> OptimizeResult:
    """Run PIO or CM-PIO on every flock; `callback(iteration, total)` after each iteration."""
    if algorithm not in ALGORITHMS + ABLATIONS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(ALGORITHMS + ABLATIONS)}")
    lower, upper = problem.lower, problem.upper
    F, D = lower.shape
    M = params.population
    total = params.map_compass_iterations + params.landmark_iterations
    vlim = params.velocity_limit_m

    # Step 3: random positions in the search box and random velocities in the speed range.
    X = problem.initial(rng, M)
    V = rng.uniform(-vlim, vlim, size=(F, M, D))
    obj, fco = problem.evaluate(X)
    evaluations = F * M
    best = np.argmin(obj, axis=1)
    elite_X = X[np.arange(F), best].copy()
    best_hist = np.empty((F, total))
    coop_hist = np.empty((F, total))

    def evaluate_with_elites(X):
        """Evaluate the pigeons and rescore the elites against the current reference in one call
        (the elites are that reference, so their scores change as the other flocks improve)."""
        nonlocal evaluations
        o, c = problem.evaluate(np.concatenate([X, elite_X[:, None, :]], axis=1))
        evaluations += F * (X.shape[1] + 1)
        return o[:, :-1], c[:, :-1], o[:, -1:], c[:, -1:]

    def step_bookkeeping(it: int, X, obj, fco, e_obj, e_fco):
        """Adopt pigeons better than the elites, record the history, pick the leaders (Step 4)."""
        nonlocal elite_X
        cand_X = np.concatenate([X, elite_X[:, None, :]], axis=1)
        cand_obj = np.concatenate([obj, e_obj], axis=1)
        cand_fco = np.concatenate([fco, e_fco], axis=1)
        new_best = np.argmin(cand_obj, axis=1)
        elite_X = cand_X[np.arange(F), new_best].copy()
        problem.set_reference(elite_X)
        best_hist[:, it] = cand_obj[np.arange(F), new_best]
        coop_hist[:, it] = cand_fco[np.arange(F), new_best]
        lead = problem.leaders(cand_obj, cand_fco)
        return cand_X[np.arange(F), lead]

    problem.set_reference(elite_X)
    e_obj, e_fco = problem.evaluate(elite_X[:, None, :])
    evaluations += F
    X_g = step_bookkeeping(0, X, obj, fco, e_obj, e_fco) if total else elite_X
    it = 0
    for Nc in range(1, params.map_compass_iterations + 1):
        X, V = pio.map_compass_update(X, V, X_g, Nc, params.map_compass_factor, vlim, lower, upper, rng)
        obj, fco, e_obj, e_fco = evaluate_with_elites(X)
        if algorithm in _CAUCHY_MAP_COMPASS:
            c1 = cauchy.cauchy_c1(rng, (F, M))
            X1 = cauchy.cauchy_map_compass(X, X_g, c1, lower, upper)
            obj1, fco1 = problem.evaluate(X1)
            evaluations += F * M
            take = obj1 < obj
            X, obj = cauchy.keep_better(X, obj, X1, obj1)
            fco = np.where(take, fco1, fco)
        X_g = step_bookkeeping(it, X, obj, fco, e_obj, e_fco)
        it += 1
        if callback:
            callback(it, total)

    n_flock = M
    for _ in range(params.landmark_iterations):
        if algorithm not in _CAUCHY_LANDMARK:
            n_flock = pio.landmark_keep(n_flock, params.min_landmark_flock)
            X = pio.landmark_update(X, obj, n_flock, rng)
        else:
            c2 = cauchy.cauchy_c2(rng, X.shape[:2], params.c2_max)
            X = cauchy.cauchy_landmark(X, X_g, c2)
        obj, fco, e_obj, e_fco = evaluate_with_elites(X)
        X_g = step_bookkeeping(it, X, obj, fco, e_obj, e_fco)
        it += 1
        if callback:
            callback(it, total)

    return final_result(problem, elite_X, best_hist, coop_hist, evaluations, total)


def final_result(
    problem: FlockProblem,
    elite_X: np.ndarray,
    best_hist: np.ndarray,
    coop_hist: np.ndarray,
    evaluations: int,
    iterations: int,
) -> OptimizeResult:
    """The elites scored once more against each other (the final reference), as the result."""
    problem.set_reference(elite_X)
    e_obj, _ = problem.evaluate(elite_X[:, None, :])
    return OptimizeResult(
        X=elite_X,
        objective=e_obj[:, 0],
        best_objective_per_iteration=best_hist,
        coordination_per_iteration=coop_hist,
        evaluations=evaluations + elite_X.shape[0],
        iterations=iterations,
    )
