"""CMA-ES refinement on the planner's encoding, cost and cooperative penalties.

One CMA-ES per flock (per UAV), in the flock's search box scaled to [0, 1]^D: by default all flocks'
strategies stacked in arrays (planner/batched_cmaes.py, `route+cma`), or the `cma` package's, one
object per flock (`route+pycma`); both search the box through cma's boundary transform. Every generation all
flocks ask for their candidates, which are evaluated in one call of the flock problem (the same
objective as PIO/CM-PIO: each path's cost and constraint penalties, plus the cooperative penalties
against the other flocks' current best paths), and told their objectives. As in planner/optimizer.py
the elites (each flock's best so far) are rescored every generation against the current reference,
and a candidate better than its flock's elite replaces it.

The result is the best whole set seen, not simply the last one: all flocks move their elites in the
same generation, so two UAVs can each step to a path that clears the other's old best and not its
new one (altiplano_tailwind, seed 27: 519 m apart where D + margin is 550 m). The rescoring of the
elites is the score of the set they form (each against the others), so the set with the least summed
objective -- in which a missed separation or timing counts the cooperative penalty -- is kept.

Why CMA-ES after the route stage: the route has found the corridor; what is left is a smooth local
problem of 18 coordinates per UAV (turn, climb and clearance limits, separation and timing), which a
covariance-adapting evolution strategy solves in far fewer evaluations than a flock. `cma` is the
reference implementation by its author (N. Hansen), maintained on PyPI; its per-object ask/tell were
three quarters of a 3-UAV plan, which is why the default stacks the strategies. Over 30 seeds on every
bundled scenario the two gave sets of the same length and fitness (no significant difference, paired
Wilcoxon; benchmarks/route_bench.py) in half the time (plateau_3uav: 0.14 s against 0.28 s).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from planner import unit_box
from planner.batched_cmaes import BatchedStrategies
from planner.optimizer import CMA, PYCMA, FlockProblem, OptimizeResult, final_result

if TYPE_CHECKING:
    import cma

GENERATIONS = 80  # with cma's default population of 4 + 3 ln(18) = 12: ~1000 evaluations per UAV
SIGMA0 = 0.05  # initial step size, as a fraction of each coordinate's box width (the route is close)
SIGMA0_RANDOM = 0.3  # the same from a random start
MAXSTD = 1 / 3  # what cma sets for bounds [0, 1] (its option maxstd_boundrange: 1/3 of the range)


# The unit box [0, 1]^D the strategies search, through cma's box transform (the one its "bounds"
# option uses), written out in planner/unit_box.py: `import cma` costs 1.2-1.8 s of start-up (its
# statistics and plotting imports), so only `route+pycma` imports it. The strategies run unbounded in
# the transform's genotype space and every flock's candidates go through the transform in one call,
# instead of one Python call per candidate inside ask() and the inverse lookups in tell() that
# {"bounds": [0, 1]} costs: the same search (tests/planner/test_cmaes.py checks the candidates are
# identical), a third less planning time.


def start_strategies(
    x0_unit: np.ndarray, sigma0: float, rng: np.random.Generator, generations: int
) -> list[cma.CMAEvolutionStrategy]:
    """One `cma` strategy per flock from x0_unit (F, D) in [0, 1], each drawing its samples from its own
    generator seeded from rng. cma's default draws from numpy's global generator, which its "seed"
    option reseeds (every strategy made reseeds all of them, and anything else using np.random
    shifts the plan); its "randn" option takes our generator instead, and "seed": nan leaves the
    global one alone."""
    import cma  # here, not at the top: see the unit box above

    options = {"verbose": -9, "maxiter": generations, "maxstd": MAXSTD, "seed": np.nan}
    return [
        cma.CMAEvolutionStrategy(unit_box.to_genotype(x), sigma0, {**options, "randn": normal_draws(rng)})
        for x in x0_unit
    ]


def normal_draws(rng: np.random.Generator) -> Callable[[int, int], np.ndarray]:
    gen = np.random.default_rng(int(rng.integers(1, 2**63 - 1)))
    return lambda lam, n: gen.standard_normal((lam, n))


def ask_unit(strategies: list[cma.CMAEvolutionStrategy]) -> tuple[list[list[np.ndarray]], np.ndarray]:
    """Every strategy's candidates (the genotypes to tell back) and their points in [0, 1], (F, lam, D)."""
    asked = [s.ask() for s in strategies]
    lam = min(len(a) for a in asked)
    return asked, unit_points(np.stack([np.stack(a[:lam]) for a in asked]))


def unit_points(genotypes: np.ndarray) -> np.ndarray:
    """Genotypes of any shape -> their points in [0, 1] through the box transform, in one call."""
    return unit_box.to_unit(genotypes)


class PackageStrategies:
    """The `cma` package's strategies, one per flock, behind BatchedStrategies' ask/tell (in [0, 1])."""

    def __init__(self, x0_unit: np.ndarray, sigma0: float, rng: np.random.Generator, generations: int):
        self.strategies = start_strategies(x0_unit, sigma0, rng, generations)
        self._asked: list[list[np.ndarray]] = []

    def ask_unit(self) -> np.ndarray:
        self._asked, unit = ask_unit(self.strategies)
        return unit

    def tell(self, objective: np.ndarray) -> None:
        lam = objective.shape[1]
        for f, s in enumerate(self.strategies):
            s.tell(self._asked[f][:lam], objective[f].tolist())


class StackedStrategies:
    """planner/batched_cmaes.py's stacked strategies, searching [0, 1] through cma's box transform
    (`generations` is PackageStrategies' maxiter: refine() counts the generations here)."""

    def __init__(self, x0_unit: np.ndarray, sigma0: float, rng: np.random.Generator, generations: int):
        geno = unit_box.to_genotype(x0_unit)
        gen = np.random.default_rng(int(rng.integers(1, 2**63 - 1)))
        self.strategies = BatchedStrategies(geno, sigma0, gen, MAXSTD)
        self._asked = np.empty(0)

    def ask_unit(self) -> np.ndarray:
        self._asked = self.strategies.ask()
        return unit_points(self._asked)

    def tell(self, objective: np.ndarray) -> None:
        self.strategies.tell(self._asked, objective)


# What refine() may run, keyed by the planner's names (planner.optimizer): the stacked strategies
# (`cma`, the default: the same search, a fraction of the time) or the `cma` package's own, one object
# per flock (`pycma`).
STRATEGIES = {CMA: StackedStrategies, PYCMA: PackageStrategies}


def refine(
    problem: FlockProblem,
    x0: np.ndarray,
    rng: np.random.Generator,
    sigma0: float = SIGMA0,
    generations: int = GENERATIONS,
    callback: Callable[[int, int], None] | None = None,
    strategies: str = CMA,
) -> OptimizeResult:
    """CMA-ES from x0 (F, D) for every flock; the best position per flock and its history.
    `strategies`: a key of STRATEGIES."""
    lower, upper = problem.lower, problem.upper
    F = lower.shape[0]
    width = np.where(upper > lower, upper - lower, 1.0)

    search = STRATEGIES[strategies](np.clip((x0 - lower) / width, 0.0, 1.0), sigma0, rng, generations)
    elite_X = np.clip(x0, lower, upper)  # the start itself (not through the [0, 1] scaling)
    problem.set_reference(elite_X)
    e_obj, e_fco = problem.evaluate(elite_X[:, None, :])
    e_obj, e_fco = e_obj[:, 0], e_fco[:, 0]
    best_set, best_total = elite_X, float(e_obj.sum())  # the set elite_X as a whole, scored against itself
    evaluations = F
    best_hist = np.empty((F, generations))
    coop_hist = np.empty((F, generations))
    for g in range(generations):
        unit = search.ask_unit()
        lam = unit.shape[1]
        X = lower[:, None, :] + np.clip(unit, 0.0, 1.0) * width[:, None, :]
        o, c = problem.evaluate(np.concatenate([X, elite_X[:, None, :]], axis=1))
        evaluations += F * (lam + 1)
        obj, fco, e_obj, e_fco = o[:, :-1], c[:, :-1], o[:, -1], c[:, -1]
        if e_obj.sum() < best_total:  # the reference is elite_X: this is its score as a whole set
            best_set, best_total = elite_X, float(e_obj.sum())
        search.tell(obj)
        best = np.argmin(obj, axis=1)
        better = obj[np.arange(F), best] < e_obj
        elite_X = np.where(better[:, None], X[np.arange(F), best], elite_X)
        best_hist[:, g] = np.where(better, obj[np.arange(F), best], e_obj)
        coop_hist[:, g] = np.where(better, fco[np.arange(F), best], e_fco)
        problem.set_reference(elite_X)
        if callback:
            callback(g + 1, generations)
    result = final_result(problem, elite_X, best_hist, coop_hist, evaluations, generations)
    if result.objective.sum() <= best_total:
        return result
    return final_result(problem, best_set, best_hist, coop_hist, result.evaluations, generations)
