"""The shortest-path yardstick (Theta* + string pulling + relaxation)."""

import copy
from itertools import pairwise

import numpy as np

from benchmarks.baselines.shortest import shortest_path
from planner.plan import build_problems
from planner.world.scenario import scenario_from_dict
from planner.world.terrain import terrain_height_m
from tests.planner.conftest import flat_dict

HARD = ("terrain_m", "wind_zone_m", "ceiling_m", "climb_rad", "bounds_m", "turn_rad", "length_m")


def world(peaks=(), zones=(), **profile):
    raw = copy.deepcopy(flat_dict())
    raw["terrain"]["peaks"] = list(peaks)
    raw["wind_zones"] = list(zones)
    raw["profiles"]["p"].update(profile)
    return scenario_from_dict(raw, "test.toml")


def plan(scenario, uav=0, **kw):
    problems, encodings = build_problems(scenario)
    e = encodings[uav]
    return problems[uav], e, shortest_path(problems[uav], e.start_m, e.target_m, cell_m=250.0, **kw)


def assert_hard_constraints(problem, terrain, wp):
    v = problem.evaluate(wp).violations
    for k in HARD:
        assert float(v[k]) == 0.0, (k, float(v[k]))
    # Direct clearance check against the exact terrain (eq 8), every ~5 m along every leg.
    s = np.linspace(0.0, 1.0, 2001)
    for a, b in pairwise(wp):
        p = a + s[:, None] * (b - a)
        ground = terrain_height_m(terrain, p[:, 0], p[:, 1])
        assert (p[:, 2] - ground >= problem.profile.min_clearance_m - 1e-6).all()


def test_flat_ground_no_zones_gives_the_straight_line():
    _, e, r = plan(world())
    assert r.status == "exact"
    np.testing.assert_allclose(r.length_m, np.linalg.norm(e.target_m - e.start_m), rtol=1e-9)
    assert len(r.waypoints_m) == 2
    np.testing.assert_allclose(r.waypoints_m[[0, -1]], [e.start_m, e.target_m])


def test_flat_ground_climbing_target_is_straight_when_the_climb_allows_it():
    raw = copy.deepcopy(flat_dict())
    raw["uavs"][0]["target_m"] = [9000.0, 1000.0, 900.0]  # 600 m over 9 km: 3.8 deg < 10 deg
    _, e, r = plan(scenario_from_dict(raw, "t.toml"))
    np.testing.assert_allclose(r.length_m, np.linalg.norm(e.target_m - e.start_m), rtol=1e-9)


def test_a_ridge_below_the_ceiling_is_flown_over():
    # An endless north-south ridge 550 m high at x = 4.5 km: no way around, over it with 50 m clearance.
    ridge = {"x_m": 4500.0, "y_m": 5000.0, "height_m": 550.0, "x_scale_m": 600.0, "y_scale_m": 1e6}
    s = world(peaks=[ridge])
    problem, e, r = plan(s)
    assert r.status == "exact"
    direct = np.linalg.norm(e.target_m - e.start_m)
    assert r.length_m > direct
    assert r.waypoints_m[:, 2].max() >= 550.0 + 50.0
    assert_hard_constraints(problem, s.terrain, r.waypoints_m)


def test_a_wall_above_the_ceiling_is_flown_around():
    # A 2 km-high wall across the straight line (the ceiling is 1 km), about 3 km long north-south.
    wall = {"x_m": 4500.0, "y_m": 1000.0, "height_m": 2000.0, "x_scale_m": 1000.0, "y_scale_m": 1500.0}
    s = world(peaks=[wall])
    problem, e, r = plan(s)
    assert r.status == "exact"
    direct = np.linalg.norm(e.target_m - e.start_m)
    assert r.length_m > direct + 100.0
    # The detour passes beside the wall, where the wall is below the ceiling - clearance.
    assert np.abs(r.waypoints_m[:, 1] - 1000.0).max() > 1000.0
    assert_hard_constraints(problem, s.terrain, r.waypoints_m)


def test_wind_sphere_on_the_line_is_avoided():
    zone = {"x_m": 4500.0, "y_m": 1000.0, "z_m": 300.0, "radius_m": 500.0}
    s = world(zones=[zone])
    problem, e, r = plan(s)
    assert r.length_m > np.linalg.norm(e.target_m - e.start_m)
    assert_hard_constraints(problem, s.terrain, r.waypoints_m)


def test_turn_limit_between_legs_and_deterministic():
    wall = {"x_m": 4500.0, "y_m": 1000.0, "height_m": 2000.0, "x_scale_m": 1000.0, "y_scale_m": 1500.0}
    s = world(peaks=[wall], max_turn_deg=30.0)
    problem, _, r1 = plan(s)
    _, _, r2 = plan(s)
    assert r1.turn_ok
    np.testing.assert_array_equal(r1.waypoints_m, r2.waypoints_m)
    assert_hard_constraints(problem, s.terrain, r1.waypoints_m)
