"""Standard inertia-weight particle swarm optimization, a baseline for CM-PIO.

The global-best PSO of Kennedy and Eberhart (1995) with the inertia weight of Shi and Eberhart
(1998, "A modified particle swarm optimizer"), decreased linearly from 0.9 to 0.4 over the run as in
Shi and Eberhart (1999, "Empirical study of particle swarm optimization"); acceleration constants
c1 = c2 = 2 (Kennedy and Eberhart 1995); velocity clamped per dimension to Vmax = 20 % of the search
range ("often set at about 10-20 % of the dynamic range of the variable", Eberhart and Shi 2001,
"Particle swarm optimization: developments, applications and resources"). Particles that leave the
box are put back on its face and lose the velocity component that took them out (absorbing walls,
Robinson and Rahmat-Samii 2004).

It runs on the same flock problem as `planner.optimizer.minimize` (`initial`, `evaluate`, `lower`,
`upper`, `set_reference`, `leaders`) with the same Step-3 initialization, and stops after a fixed
number of fitness evaluations per flock (the budget), so it can be compared with CM-PIO at equal cost.

Shapes: X, V (F, M, D) with F flocks, M particles, D dimensions; objective (F, M).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.optimizer import FlockProblem


@dataclass(frozen=True)
class PsoParams:
    particles: int = 50  # M, the same flock size as Table 4's PIO population
    w_start: float = 0.9
    w_end: float = 0.4
    c1: float = 2.0  # cognitive (own best)
    c2: float = 2.0  # social (flock best)
    vmax_fraction: float = 0.2  # Vmax = vmax_fraction * (upper - lower)


@dataclass
class PsoResult:
    """Shaped like `planner.optimizer.OptimizeResult`, plus the evaluation count behind each iteration."""

    X: np.ndarray  # (F, D) best position of each flock
    objective: np.ndarray  # (F,)
    best_objective_per_iteration: np.ndarray  # (F, n_iter), iteration 0 = the initial swarm
    evaluations_per_iteration: np.ndarray  # (n_iter,) cumulative evaluations per flock
    evaluations: int  # total over all flocks
    iterations: int


def iterations_for_budget(budget_per_flock: int, particles: int) -> int:
    """Velocity updates that fit into the budget after the initial swarm (one evaluation per particle each)."""
    return max(0, budget_per_flock // particles - 1)


def minimize_pso(
    problem: FlockProblem, budget_per_flock: int, rng: np.random.Generator, params: PsoParams | None = None
) -> PsoResult:
    """Run PSO on every flock for at most `budget_per_flock` evaluations per flock."""
    p = params or PsoParams()
    lower, upper = problem.lower, problem.upper
    F = lower.shape[0]
    M = p.particles
    n_iter = iterations_for_budget(budget_per_flock, M)
    lo, hi = lower[:, None, :], upper[:, None, :]
    vmax = p.vmax_fraction * (hi - lo)

    X = problem.initial(rng, M)  # the same Step 3 as PIO and CM-PIO
    V = rng.uniform(-1.0, 1.0, size=X.shape) * vmax
    obj, fco = problem.evaluate(X)
    P, P_obj = X.copy(), obj.copy()  # personal bests
    rows = np.arange(F)
    g = problem.leaders(P_obj, fco)
    G = P[rows, g].copy()
    problem.set_reference(G)
    hist = np.empty((F, n_iter + 1))
    hist[:, 0] = P_obj.min(1)
    evals = np.empty(n_iter + 1, dtype=np.int64)
    evals[0] = M

    for t in range(1, n_iter + 1):
        w = p.w_start - (p.w_start - p.w_end) * (t - 1) / max(n_iter - 1, 1)
        r1 = rng.random(X.shape)
        r2 = rng.random(X.shape)
        V = w * V + p.c1 * r1 * (P - X) + p.c2 * r2 * (G[:, None, :] - X)
        V = np.clip(V, -vmax, vmax)
        X = X + V
        out = (lo > X) | (hi < X)
        X = np.clip(X, lo, hi)
        V = np.where(out, 0.0, V)
        obj, fco = problem.evaluate(X)
        better = obj < P_obj
        P = np.where(better[:, :, None], X, P)
        P_obj = np.where(better, obj, P_obj)
        g = problem.leaders(P_obj, np.where(better, fco, 0.0))
        G = P[rows, g].copy()
        problem.set_reference(G)
        hist[:, t] = P_obj.min(1)
        evals[t] = evals[t - 1] + M

    best = np.argmin(P_obj, axis=1)
    return PsoResult(
        X=P[rows, best].copy(),
        objective=P_obj[rows, best].copy(),
        best_objective_per_iteration=hist,
        evaluations_per_iteration=evals,
        evaluations=int(F * evals[-1]),
        iterations=n_iter,
    )
