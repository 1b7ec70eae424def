"""The resource estimate before planning: what it counts, the limits, --force."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from planner.optimizer import DEFAULT_PLANNER
from planner.resources import MAX_PLAN_S, check_plan_resources, max_waypoints, plan_estimate
from planner.world.scenario import ScenarioError, load_scenario

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.toml"))


def _with(sc, **alg):
    return dataclasses.replace(sc, algorithm=dataclasses.replace(sc.algorithm, **alg))


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_every_bundled_scenario_plans_on_a_small_machine(toml):
    est = check_plan_resources(load_scenario(toml), str(toml), memory_bytes=4 * 2**30, algorithm=DEFAULT_PLANNER)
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
    huge = _with(sc, population=100_000, waypoints=60)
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


# The two fuzzed scenarios of issue 30 that ran more than 12 minutes in silence.
TINY_PAPER = SCENARIOS[[p.stem for p in SCENARIOS].index("plateau_3uav_paper")]


def test_more_waypoints_than_the_legs_allow_are_refused_whatever_force():
    sc = _with(load_scenario(TINY_PAPER), waypoints=1000, population=8)
    for force in (False, True):
        with pytest.raises(
            ScenarioError,
            match=r"^x\.toml: algorithm\.waypoints: 1000 waypoints make 999 legs of at least "
            r"profiles\.paper\.min_leg_m = 200 m, .*no path can be feasible; allowed \[3, 251\]$",
        ):
            check_plan_resources(sc, "x.toml", force=force)
    assert max_waypoints(50_000.0, 200.0) == 251 and max_waypoints(1000.0, 0.0) == math.inf


def test_the_cma_stage_counts_its_covariances():
    sc = load_scenario(TINY_PAPER)
    prof = dataclasses.replace(sc.uavs[0].profile, min_leg_m=0.0)
    wide = dataclasses.replace(sc, uavs=tuple(dataclasses.replace(u, profile=prof) for u in sc.uavs))
    wide = _with(wide, waypoints=1000, population=8, map_compass_iterations=10, landmark_iterations=5)
    flock, cma = plan_estimate(wide, "cm-pio"), plan_estimate(wide, "route+cma")
    assert cma.memory_bytes - flock.memory_bytes > 0.5e9  # three 1996 x 1996 covariances and their kin
    assert flock.seconds < 60 < MAX_PLAN_S < cma.seconds
    check_plan_resources(wide, "x.toml", memory_bytes=1e12, algorithm="cm-pio")
    with pytest.raises(ScenarioError, match=r"take about [0-9.]+ h; allowed 2 h; lower .*algorithm\.waypoints"):
        check_plan_resources(wide, "x.toml", memory_bytes=1e12, algorithm="route+cma")
    assert plan_estimate(load_scenario(TINY_PAPER), "route+cma").seconds < 60


def test_a_top_speed_whose_hold_is_wider_than_the_space_is_refused(tmp_path):
    text = TINY_PAPER.read_text()
    fast = tmp_path / "fast.toml"
    fast.write_text(text.replace("cruise_mps = 50.0", "cruise_mps = 395.0").replace("min_mps = 40.0", "min_mps = 390.0")
                    .replace("max_mps = 60.0", "max_mps = 400.0"))  # fmt: skip
    with pytest.raises(
        ScenarioError, match=r"profiles\.paper\.cruise_mps: 395\.0 is out of range; allowed \[1, 340\]$"
    ):
        load_scenario(fast)
    fast.write_text(text.replace("max_mps = 60.0", "max_mps = 300.0"))
    with pytest.raises(
        ScenarioError,
        match=r"profiles\.paper\.max_mps: 300 m/s at max_bank_deg = 30 turns on a hold circle 17\.5 km in radius "
        r".*wider than the 20 x 20 km flight space; allowed \[min_mps, 226\] m/s here",
    ):
        check_plan_resources(load_scenario(fast), "x.toml", force=True)
