"""Infeasibility reasons in the user's units: which UAV, where, how much in degrees or metres, the limit
and the key that sets it (they were penalty numbers in radians: `climb_rad = 0.056`, `terrain_m = 1.1e+03`
where the real shortfall was 937 m)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from planner.plan import build_problems
from planner.violation_report import describe_violations
from planner.world.scenario import load_scenario

PAPER = "scenarios/plateau_3uav_paper.toml"


@pytest.fixture(scope="module")
def problem():
    return build_problems(load_scenario(PAPER))[0][0]


def test_a_feasible_path_has_no_reasons(problem):
    wp = np.array([[1000.0, 1000.0, 600.0], [3000.0, 1200.0, 600.0], [6000.0, 1500.0, 600.0]])
    assert problem.evaluate(wp).feasible
    assert describe_violations(problem, wp, "UAV1") == []


def test_through_a_peak_says_how_many_metres_too_low_where(problem):
    # straight through the 1500 m peak at (11500, 9000) at 600 m
    wp = np.array([[8000.0, 9000.0, 600.0], [11500.0, 9000.0, 600.0], [15000.0, 9000.0, 600.0]])
    reasons = describe_violations(problem, wp, "UAV2")
    terrain = [r for r in reasons if "lower than it must" in r]
    assert len(terrain) == 1 and terrain[0].startswith("UAV2: leg ")
    floor = float(problem.floor_m(np.array([11500.0]), np.array([9000.0]))[0])
    shortfall = int(terrain[0].split("flies ")[1].split(" m")[0])
    assert abs(shortfall - (floor - 600.0)) <= 2  # the deepest point is over the summit
    assert "min_clearance_m" in terrain[0]
    assert any("the ceiling" in r and "must go round it" in r for r in reasons)  # summit floor > 1200 m


def test_climb_dive_turn_ceiling_zone_and_length_are_in_degrees_and_metres():
    prob = build_problems(load_scenario(PAPER))[0][0]  # its own: the profile is changed below
    prob.profile = dataclasses.replace(
        prob.profile, max_climb_deg=5.0, max_dive_deg=4.0, max_turn_deg=30.0, max_length_m=5000.0
    )
    wp = np.array(
        [
            [1000.0, 1000.0, 300.0],
            [2000.0, 1000.0, 400.0],
            [2000.0, 2000.0, 300.0],
            [6000.0, 14000.0, 800.0],
            [6500.0, 14500.0, 1300.0],
        ]
    )
    reasons = describe_violations(prob, wp, "UAV1")
    text = "\n".join(reasons)
    assert "leg 4 climbs at 35.3 deg (the worst of 2 legs over the limit); allowed 5 deg" in text
    assert "leg 2 descends at 5.7 deg; allowed 4 deg" in text
    assert "turns 90 deg at waypoint 1; allowed 30 deg" in text  # the only turn over 30 deg
    assert "waypoint 4 is at 1300 m above the base altitude; the ceiling is 1200 m" in text
    assert "from the centre of wind zone 1" in text and "radius_m + margins.wind_zone_m" in text
    assert "km long; allowed 5 km" in text
    assert all(r.startswith("UAV1: ") and "\n" not in r for r in reasons)


def test_a_target_above_what_the_ceiling_allows_is_called_unreachable(problem):
    summit = [11500.0, 9000.0]
    wp = np.array([[8000.0, 9000.0, 1100.0], [10000.0, 9000.0, 1150.0], [*summit, 1190.0]])
    reasons = describe_violations(problem, wp, "UAV3")
    assert any("target is unreachable under the ceiling" in r and "raise ceiling_m" in r for r in reasons)


def test_the_plans_reasons_are_these_sentences(tmp_path):
    """A CM-PIO plan cut short (population 6, 3 iterations) on narrow_passage is infeasible; every path reason
    in plan.json is a sentence of this module, none a penalty number."""
    from planner.plan import plan_scenario

    text = Path("scenarios/narrow_passage.toml").read_text()
    for key, value in (
        ("population", 6),
        ("map_compass_iterations", 2),
        ("landmark_iterations", 1),
        ("leader_candidates", 3),
    ):
        text = re.sub(rf"{key} = \d+", f"{key} = {value}", text)
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    r = plan_scenario(load_scenario(path), "cm-pio", seed=1)
    path_reasons = [x for x in r.reasons if "close" not in x and "arrival windows" not in x]
    assert not r.feasible and path_reasons
    for x in path_reasons:
        assert x.split(":")[0] in {u.name for u in load_scenario(path).uavs}
        assert "allowed" in x or "must keep" in x or "lower than it must" in x or "unreachable" in x
        assert "_rad =" not in x and "terrain_m =" not in x
