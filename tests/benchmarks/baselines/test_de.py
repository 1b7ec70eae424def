"""scipy differential evolution baseline, per UAV, on the planner's problem and budget."""

import numpy as np

from benchmarks.baselines.de import minimize_de
from planner.flocks import IndependentFlocks
from planner.plan import build_problems, seed_generator
from planner.world.scenario import scenario_from_dict
from tests.planner.conftest import flat_dict


def setup():
    s = scenario_from_dict(flat_dict(), "flat.toml")
    problems, encodings = build_problems(s)
    return problems, encodings, IndependentFlocks(problems, encodings)


def test_budget_initial_population_and_determinism():
    problems, encodings, flocks = setup()
    rng = seed_generator(5)
    init = flocks.initial(rng, 20)
    r = minimize_de(problems, encodings, 1010, rng, init=init)
    # 20 vectors, 1010 // 20 - 1 = 49 generations after the initial one: 1000 evaluations per UAV.
    assert r.iterations == 49
    assert r.evaluations == 2 * 1000
    np.testing.assert_array_equal(r.evaluations_per_iteration, 20 * np.arange(1, 51))
    # Generation 0 of the history is the best of the given initial population.
    for f, (p, e) in enumerate(zip(problems, encodings, strict=True)):
        np.testing.assert_allclose(r.best_objective_per_iteration[f, 0], p.evaluate(e.decode(init[f])).objective.min())
    assert (np.diff(r.best_objective_per_iteration, axis=1) <= 0).all()
    rng2 = seed_generator(5)
    r2 = minimize_de(problems, encodings, 1010, rng2, init=flocks.initial(rng2, 20))
    np.testing.assert_array_equal(r.X, r2.X)


def test_finds_a_feasible_near_straight_path_on_flat_ground():
    # A small budget (200 generations of 30): DE is still closing in, so the bound is loose.
    problems, encodings, _ = setup()
    r = minimize_de(problems, encodings, 6000, seed_generator(0), population=30)
    for p, e, x, obj in zip(problems, encodings, r.X, r.objective, strict=True):
        assert ((x >= e.lower) & (x <= e.upper + 1e-3)).all()
        ev = p.evaluate(e.decode(x))
        np.testing.assert_allclose(float(ev.objective), obj)
        assert bool(ev.feasible)
        assert float(ev.length_m) < 1.10 * np.linalg.norm(e.target_m - e.start_m)
