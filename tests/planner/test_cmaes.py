"""CMA-ES refinement: the same seed gives the same paths, the best objective never gets worse (on
its own), and from the route it plans feasible, short sets."""

from __future__ import annotations

import numpy as np
import pytest

from planner.cmaes import refine
from planner.flocks import IndependentFlocks
from planner.plan import build_problems, plan_scenario, seed_generator
from planner.route import route_position
from planner.scenario import load_scenario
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


def test_route_cma_plans_a_feasible_cooperative_set_of_the_paper_scenario():
    r = plan_scenario(load_scenario(PAPER), "route+cma", 2)
    assert r.feasible, r.reasons
    assert 79.0 < sum(u.length_m for u in r.uavs) / 1000 < 80.0  # the Theta* sum is 79.07 km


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
