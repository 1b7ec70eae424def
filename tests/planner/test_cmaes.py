"""CMA-ES refinement: the same seed gives the same paths, the best objective never gets worse (on
its own), and from the route it plans feasible, short sets."""

from __future__ import annotations

import cma
import numpy as np
import pytest

from planner.cmaes import ask_unit, normal_draws, refine, start_strategies
from planner.flocks import IndependentFlocks
from planner.plan import build_problems, plan_scenario, seed_generator
from planner.route import route_position
from planner.world.scenario import load_scenario
from tests.cli.test_plan_cli import PAPER, ROOT


def test_independent_refinement_only_improves_and_is_reproducible():
    scenario = load_scenario(PAPER)
    problems, encodings = build_problems(scenario)
    flocks = IndependentFlocks(problems, encodings)
    x0 = np.stack([route_position(p, e) for p, e in zip(problems, encodings, strict=True)])
    start_obj, _ = flocks.evaluate(x0[:, None, :])
    a = refine(flocks, x0, seed_generator(3), generations=25)
    b = refine(flocks, x0, seed_generator(3), generations=25)
    assert np.array_equal(a.X, b.X)
    assert np.all(np.diff(a.best_objective_per_iteration, axis=1) <= 0)  # elites only get better
    assert np.all(a.objective <= start_obj[:, 0])
    assert a.evaluations == 3 * (1 + 25 * (12 + 1) + 1)  # cma's 12 candidates + the elite, per generation


@pytest.mark.slow
@pytest.mark.parametrize("name", ["plateau_3uav", "narrow_passage"])
def test_route_cma_plans_feasible_sets_shorter_than_cm_pio(name):
    scenario = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    r = plan_scenario(scenario, "route+cma", 1)
    assert r.feasible, r.reasons
    assert r.algorithm == "route+cma"
    assert plan_scenario(scenario, "route+cma", 1).uavs[0].waypoints_m.tolist() == r.uavs[0].waypoints_m.tolist()
    plain = plan_scenario(scenario, "cm-pio", 1)
    assert sum(u.length_m for u in r.uavs) < sum(u.length_m for u in plain.uavs)
    assert r.evaluations < plain.evaluations / 5


def test_an_unknown_algorithm_names_the_choices():
    with pytest.raises(ValueError, match="route\\+cma"):
        plan_scenario(load_scenario(PAPER), "route+pso", 1)


@pytest.mark.parametrize("algorithm", ["route+cma", "route+pycma"])
def test_route_cma_plans_a_feasible_cooperative_set_of_the_paper_scenario(algorithm):
    """The stacked strategies (the default) and the `cma` package's: two searches, both short and feasible."""
    r = plan_scenario(load_scenario(PAPER), algorithm, 2)
    assert r.feasible, r.reasons
    assert r.algorithm == algorithm
    assert 79.0 < sum(u.length_m for u in r.uavs) / 1000 < 80.0  # the Theta* sum is 79.07 km


def test_the_stacked_and_the_package_strategies_are_different_searches_from_one_start():
    scenario = load_scenario(PAPER)
    problems, encodings = build_problems(scenario)
    flocks = IndependentFlocks(problems, encodings)
    x0 = np.stack([route_position(p, e) for p, e in zip(problems, encodings, strict=True)])
    stacked = refine(flocks, x0, seed_generator(3), generations=10)
    package = refine(flocks, x0, seed_generator(3), generations=10, strategies="pycma")
    assert stacked.evaluations == package.evaluations  # the same budget: 12 candidates + the elite
    assert not np.array_equal(stacked.X, package.X)
    assert np.array_equal(np.clip(stacked.X, flocks.lower, flocks.upper), stacked.X)


def test_the_result_is_the_best_whole_set_seen_not_the_last_one():
    """altiplano_tailwind, seed 27: the last generation's elites came 519 m apart (D + margin 550 m)
    because two flocks stepped at once; an earlier set, feasible as a whole, is the plan now."""
    from planner.flocks import CooperativeFlocks

    scenario = load_scenario(ROOT / "scenarios" / "altiplano_tailwind.toml")
    r = plan_scenario(scenario, "route+cma", 27)
    assert r.feasible, r.reasons

    # The rule itself: no set of elites scored as a whole (each against the others: the last column
    # of an evaluation whose reference is those elites) has a lower summed objective than the result.
    problems, encodings = build_problems(scenario)
    flocks = CooperativeFlocks(scenario, problems, encodings)
    wholes: list[float] = []
    evaluate = flocks.evaluate

    def recording(X):
        o, c = evaluate(X)
        if np.array_equal(X[:, -1, :], flocks.ref_X):
            wholes.append(float(o[:, -1].sum()))
        return o, c

    flocks.evaluate = recording
    x0 = np.stack([route_position(p, e) for p, e in zip(problems, encodings, strict=True)])
    result = refine(flocks, x0, seed_generator(27), generations=30)
    assert len(wholes) >= 30
    assert result.objective.sum() <= min(wholes) + 1e-9


@pytest.mark.parametrize("sigma0", [0.05, 0.3, 2.0])
def test_the_unbounded_strategies_search_exactly_as_cma_with_bounds(sigma0):
    """ask_unit + tell(genotypes) is cma's own {"bounds": [0, 1]} search, without its per-candidate
    cost: same candidates every generation, to the bit. The objective pulls half the coordinates
    past the box (the boundary transform at work); sigma0 = 2 starts beyond cma's maxstd cap, which
    "bounds" sets from the range and MAXSTD must equal."""
    x0 = np.random.default_rng(7).uniform(0, 1, (3, 18))
    x0[:, 0], x0[:, 1] = 0.0, 1.0  # starts on the faces, as clipped route positions can be
    ours = start_strategies(x0, sigma0, seed_generator(5), generations=60)
    seeds = seed_generator(5)
    options = {"bounds": [0.0, 1.0], "verbose": -9, "maxiter": 60, "seed": np.nan}
    theirs = [cma.CMAEvolutionStrategy(x, sigma0, {**options, "randn": normal_draws(seeds)}) for x in x0]

    def f(u: np.ndarray) -> list[float]:
        return (((u[:, :9] - 1.3) ** 2).sum(axis=1) - u[:, 9:].sum(axis=1)).tolist()

    for _ in range(60):
        asked, unit = ask_unit(ours)
        for k, (mine, other) in enumerate(zip(ours, theirs, strict=True)):
            pheno = np.stack(other.ask())
            assert np.array_equal(unit[k], pheno)
            mine.tell(asked[k], f(unit[k]))
            other.tell(list(pheno), f(pheno))
    assert all(np.array_equal(a.mean, b.mean) for a, b in zip(ours, theirs, strict=True))


@pytest.mark.parametrize("algorithm", ["route+cma", "route+pycma"])
def test_planning_leaves_numpys_global_generator_alone(algorithm):
    """cma draws from np.random and reseeds it unless told otherwise: a plan would then reset the
    caller's global stream, and anything drawing from it between generations would shift the plan.
    Every draw here comes from the plan's seed."""
    scenario = load_scenario(PAPER)
    np.random.seed(1)  # noqa: NPY002 (the legacy global generator is what this test watches)
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    a = plan_scenario(scenario, algorithm, 2, cooperative=False)
    assert np.array_equal(np.random.get_state()[1], state)  # noqa: NPY002
    np.random.standard_normal(17)  # noqa: NPY002
    b = plan_scenario(scenario, algorithm, 2, cooperative=False)
    assert [u.waypoints_m.tolist() for u in a.uavs] == [u.waypoints_m.tolist() for u in b.uavs]
