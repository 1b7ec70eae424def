"""The resource estimate before planning: what it counts, the limits, --force."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from planner.resources import MAX_PLAN_S, check_plan_resources, plan_estimate
from planner.scenario import ScenarioError, load_scenario

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.toml"))


def _with(sc, **alg):
    return dataclasses.replace(sc, algorithm=dataclasses.replace(sc.algorithm, **alg))


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_every_bundled_scenario_plans_on_a_small_machine(toml):
    est = check_plan_resources(load_scenario(toml), str(toml), memory_bytes=4 * 2**30)
    assert est.memory_bytes < 0.5e9 and est.seconds < 60.0


def test_the_estimate_grows_with_the_flocks_the_space_and_the_iterations():
    sc = load_scenario(SCENARIOS[0])
    base = plan_estimate(sc)
    assert plan_estimate(_with(sc, population=2 * sc.algorithm.population)).evaluations == 2 * base.evaluations
    wide = dataclasses.replace(sc, space=dataclasses.replace(sc.space, x_max_m=200_000.0, y_max_m=200_000.0))
    assert plan_estimate(wide).memory_bytes > base.memory_bytes + 350e6  # 16 M grid nodes, 3 arrays of them
    longer = _with(sc, map_compass_iterations=10 * sc.algorithm.map_compass_iterations)
    assert plan_estimate(longer).seconds > 5 * base.seconds


def test_a_plan_beyond_the_memory_or_the_time_limit_is_refused_unless_forced():
    sc = load_scenario(SCENARIOS[0])
    huge = _with(sc, population=100_000, waypoints=1000)
    with pytest.raises(
        ScenarioError,
        match=r"^x\.toml: algorithm: .* needs about [0-9.]+ GB of memory; allowed "
        r"4\.0 GB .*--force$",
    ):
        check_plan_resources(huge, "x.toml", memory_bytes=8e9)
    assert check_plan_resources(huge, "x.toml", force=True, memory_bytes=8e9).memory_bytes > 8e9
    slow = _with(sc, population=3000, map_compass_iterations=50_000)
    with pytest.raises(ScenarioError, match=rf"take about [0-9.]+ h; allowed {MAX_PLAN_S / 3600:g} h"):
        check_plan_resources(slow, "x.toml", memory_bytes=1e12)
