"""Inertia-weight PSO baseline on the flock-problem interface."""

import numpy as np

from benchmarks.baselines.pso import PsoParams, iterations_for_budget, minimize_pso
from planner.flocks import IndependentFlocks
from planner.plan import build_problems, seed_generator
from planner.world.scenario import scenario_from_dict
from tests.planner.conftest import flat_dict


class Sphere:
    """F flocks, each minimizing |x - centre_f|^2 in a box; records what it was asked to evaluate."""

    def __init__(self, centres: np.ndarray, half_width: float = 10.0) -> None:
        self.centres = centres
        self.lower = np.full_like(centres, -half_width)
        self.upper = np.full_like(centres, half_width)
        self.seen: list[np.ndarray] = []

    def initial(self, rng, n):
        return rng.uniform(self.lower[:, None, :], self.upper[:, None, :], (len(self.centres), n, self.lower.shape[1]))

    def set_reference(self, elite_X):
        pass

    def evaluate(self, X):
        self.seen.append(X.copy())
        obj = ((X - self.centres[:, None, :]) ** 2).sum(-1)
        return obj, np.zeros_like(obj)

    def leaders(self, objective, coordination):
        return np.argmin(objective, axis=1)


def test_converges_on_a_sphere_per_flock_within_the_box_and_budget():
    centres = np.array([[1.0, -2.0, 3.0], [-4.0, 0.5, 0.0]])
    prob = Sphere(centres)
    r = minimize_pso(prob, budget_per_flock=3000, rng=np.random.default_rng(1), params=PsoParams(particles=20))
    np.testing.assert_allclose(r.X, centres, atol=1e-3)
    assert r.evaluations == 2 * 3000 == sum(x.shape[0] * x.shape[1] for x in prob.seen)
    assert r.iterations == iterations_for_budget(3000, 20) == 149
    assert all(((x >= prob.lower[:, None]) & (x <= prob.upper[:, None])).all() for x in prob.seen)
    h = r.best_objective_per_iteration
    assert h.shape == (2, 150) and (np.diff(h, axis=1) <= 0).all()  # best-so-far never worsens
    np.testing.assert_array_equal(r.evaluations_per_iteration, 20 * np.arange(1, 151))


def test_budget_never_exceeded_when_not_a_multiple_of_the_swarm():
    prob = Sphere(np.zeros((1, 2)))
    r = minimize_pso(prob, budget_per_flock=1019, rng=np.random.default_rng(0), params=PsoParams(particles=50))
    assert r.evaluations == 1000


def test_starts_from_the_planners_step3_flock_and_same_seed_same_result():
    s = scenario_from_dict(flat_dict(), "flat.toml")
    problems, encodings = build_problems(s)
    flocks = IndependentFlocks(problems, encodings)
    want0 = flocks.initial(seed_generator(3), 50)
    seen = []
    evaluate = flocks.evaluate
    flocks.evaluate = lambda X: (seen.append(X.copy()), evaluate(X))[1]
    r1 = minimize_pso(flocks, 6000, seed_generator(3))
    np.testing.assert_array_equal(seen[0], want0)
    flocks.evaluate = evaluate
    r2 = minimize_pso(flocks, 6000, seed_generator(3))
    np.testing.assert_array_equal(r1.X, r2.X)
    # On flat ground the best path is close to the straight line and feasible.
    for p, e, x in zip(problems, encodings, r1.X, strict=True):
        ev = p.evaluate(e.decode(x))
        assert bool(ev.feasible)
        assert float(ev.length_m) < 1.05 * np.linalg.norm(e.target_m - e.start_m)
