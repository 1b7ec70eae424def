"""Differential evolution baseline: `scipy.optimize.differential_evolution`, one run per UAV.

Same problem as CM-PIO: the objective is `PathProblem.evaluate(Encoding.decode(x)).objective`
(fitness eq 16 plus the feasibility penalty), the search box is the encoding's box, and the initial
population is the planner's Step-3 initialization (`Encoding.random_positions`, drawn from the same
generator as PIO's, so that the same seed starts every algorithm from the same flock).

Budget: scipy evaluates the initial population once and then `popsize_total` trial vectors per
generation, so a population of S and `maxiter = budget // S - 1` generations use at most `budget`
evaluations (`polish=False`, so none are added afterwards). `tol = atol = 0` keeps scipy from stopping
early on its population-spread criterion. DE/best/1/bin with scipy's defaults (mutation dithered in
[0.5, 1), recombination 0.7; Storn and Price 1997), `updating="deferred"` as `vectorized=True` requires.

Shapes: positions (D,) or (S, D); scipy's vectorized call passes x as (D, S).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from planner.encoding import Encoding
from planner.problem import PathProblem


@dataclass
class DeResult:
    """Shaped like `planner.optimizer.OptimizeResult` (one row per UAV)."""

    X: np.ndarray  # (F, D)
    objective: np.ndarray  # (F,)
    best_objective_per_iteration: np.ndarray  # (F, n_iter), generation 0 = the initial population
    evaluations_per_iteration: np.ndarray  # (n_iter,) cumulative evaluations per flock
    evaluations: int  # total over all flocks (vectors scored)
    iterations: int
    messages: list[str]


def _bounds(enc: Encoding) -> list[tuple[float, float]]:
    # scipy rejects lower == upper; a collapsed lateral range (a waypoint pinned to an edge) gets 1 mm.
    return [(lo, hi if hi > lo else lo + 1e-3) for lo, hi in zip(enc.lower, enc.upper, strict=True)]


def _recorder(best_seen: list[float]):
    def record(intermediate_result) -> None:
        best_seen.append(float(intermediate_result.fun))

    return record


def minimize_de(
    problems: list[PathProblem],
    encodings: list[Encoding],
    budget_per_flock: int,
    rng: np.random.Generator,
    population: int = 50,
    init: np.ndarray | None = None,
) -> DeResult:
    """Run DE for every UAV on its own. init: (F, S, D) initial populations (default: Step 3 from rng)."""
    F = len(problems)
    if init is None:
        init = np.stack([e.random_positions(rng, population) for e in encodings])
    S = init.shape[1]
    maxiter = max(1, budget_per_flock // S - 1)
    n_iter = maxiter + 1
    X_best, obj_best, hist, total, messages = [], [], np.full((F, n_iter), np.nan), 0, []
    for f, (prob, enc) in enumerate(zip(problems, encodings, strict=True)):
        bounds = _bounds(enc)
        x0 = np.clip(init[f], [b[0] for b in bounds], [b[1] for b in bounds])

        counter = [0]  # scipy's nfev counts calls, not vectors, when vectorized

        def cost(x: np.ndarray, prob=prob, enc=enc, counter=counter) -> np.ndarray:
            x = np.asarray(x).T  # (D, S) -> (S, D)
            counter[0] += x.shape[0] if x.ndim == 2 else 1
            return prob.evaluate(enc.decode(x)).objective

        best_seen = [float(cost(x0.T).min())]
        counter[0] = 0  # that was for the history only
        # scipy recognises the new-style callback by the parameter name `intermediate_result`.
        record = _recorder(best_seen)

        res = differential_evolution(
            cost,
            bounds,
            maxiter=maxiter,
            popsize=S,
            init=x0,
            tol=0.0,
            atol=0.0,
            polish=False,
            vectorized=True,
            updating="deferred",
            rng=rng,
            callback=record,
        )
        h = np.minimum.accumulate(np.array(best_seen[:n_iter]))
        hist[f, : len(h)] = h
        hist[f, len(h) :] = h[-1]
        X_best.append(res.x)
        obj_best.append(float(res.fun))
        total += counter[0]
        messages.append(str(res.message))
    evals = S * np.arange(1, n_iter + 1, dtype=np.int64)
    return DeResult(
        X=np.array(X_best),
        objective=np.array(obj_best),
        best_objective_per_iteration=hist,
        evaluations_per_iteration=evals,
        evaluations=total,
        iterations=maxiter,
        messages=messages,
    )
