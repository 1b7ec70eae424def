"""Constraints (eq 1-5, terrain, wind zones) and cost (eq 10-16) on hand-made paths."""

import math

import numpy as np
import pytest

from planner.plan import build_problems
from planner.problem import PathProblem, segment_point_distance
from planner.world.scenario import scenario_from_dict
from tests.planner.conftest import flat_dict


def straight(a, b, n=11):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a + np.linspace(0, 1, n)[:, None] * (b - a)


def test_straight_path_over_flat_ground_is_feasible_with_length_equal_to_distance(flat):
    p = PathProblem(flat, 0)
    wp = straight(flat.uavs[0].start_m, flat.uavs[0].target_m)
    ev = p.evaluate(wp)
    assert bool(ev.feasible)
    assert float(ev.length_m) == pytest.approx(9000.0)
    assert float(ev.objective) == float(ev.fitness)
    assert all(float(v) == 0 for v in ev.violations.values())


def test_eq10_11_12_16_by_hand(flat):
    p = PathProblem(flat, 0)
    wp = np.array([[0, 1000, 300], [3000, 1000, 600], [6000, 1000, 600], [9000, 1000, 300.0]])
    ev = p.evaluate(wp)
    leg = math.hypot(3000, 300)
    assert float(ev.distance_m) == pytest.approx(2 * leg + 3000)  # eq 10
    z = np.array([300, 600, 600, 300.0])
    assert float(ev.altitude_m) == pytest.approx(math.sqrt(((z - z.mean()) ** 2).sum() / 3))  # eq 11, n = 3 legs
    # no threats in the flat world: avgR is huge, f_safe = K / avgR is tiny
    assert float(ev.threat) < 1e-3
    c = flat.cost
    assert float(ev.fitness) == pytest.approx(
        c.k1 * float(ev.distance_m) + c.k2 * float(ev.altitude_m) + c.k3 * float(ev.threat)
    )  # eq 16


def test_eq12_13_threat_cost_uses_mean_leg_distance_to_nearest_threat():
    raw = flat_dict()
    raw["terrain"]["peaks"] = [
        {"x_m": 4500.0, "y_m": 3000.0, "height_m": 100.0, "x_scale_m": 300.0, "y_scale_m": 300.0}
    ]
    s = scenario_from_dict(raw)
    p = PathProblem(s, 0)
    wp = np.array([[0, 1000, 300], [4500, 1000, 300], [9000, 1000, 300.0]])
    ev = p.evaluate(wp)
    # both legs end at (4500, 1000): 2000 m from the peak's centre
    assert float(ev.threat) == pytest.approx(s.cost.threat_k_m2 / 2000.0)
    inside = np.array([[0, 1000, 300], [4500, 3000, 300], [9000, 1000, 300.0]])
    ev2 = p.evaluate(inside)  # crosses the peak at 300 m < 100 m + 50 m clearance? no: 300 > 150, clear
    assert bool(ev2.feasible)
    low = inside.copy()
    low[1, 2] = 120.0
    ev3 = p.evaluate(low)
    assert not bool(ev3.feasible)
    assert float(ev3.threat) == s.cost.threat_epsilon  # path through a threat area: epsilon
    assert float(ev3.objective) > s.cost.threat_epsilon


@pytest.mark.parametrize(
    ("name", "mutate", "violation"),
    [
        ("above the ceiling", lambda w: w.__setitem__((5, 2), 1100.0), "ceiling_m"),
        ("too steep", lambda w: w.__setitem__((5, 2), 900.0), "climb_rad"),
        ("sharp turn", lambda w: w.__setitem__((5, 1), 4000.0), "turn_rad"),
        ("short leg", lambda w: w.__setitem__((5, 0), w[4, 0] + 50.0), "min_leg_m"),
        ("outside the space", lambda w: w.__setitem__((5, 1), -500.0), "bounds_m"),
    ],
)
def test_each_constraint_is_detected(flat, name, mutate, violation):
    p = PathProblem(flat, 0)
    wp = straight(flat.uavs[0].start_m, flat.uavs[0].target_m)
    mutate(wp)
    ev = p.evaluate(wp)
    assert not bool(ev.feasible), name
    assert float(ev.violations[violation]) > 0, name


def test_max_length_eq1():
    raw = flat_dict()
    raw["profiles"]["p"]["max_length_m"] = 9100.0
    s = scenario_from_dict(raw)
    p = PathProblem(s, 0)
    wp = straight(s.uavs[0].start_m, s.uavs[0].target_m)
    wp[5, 1] += 700  # 2 x hypot(900, 700) - 1800 = ~480 m longer
    ev = p.evaluate(wp)
    assert float(ev.violations["length_m"]) == pytest.approx(float(ev.length_m) - 9100.0)


def test_path_through_a_peak_below_terrain_and_through_wind_zone_are_infeasible(paper):
    problems, _ = build_problems(paper)
    p = problems[0]
    # straight over peak 2's summit (1.5 km) at 1 km
    through_peak = straight([8000, 9000, 1000], [15000, 9000, 1000])
    assert not bool(p.evaluate(through_peak).feasible)
    assert float(p.evaluate(through_peak).violations["terrain_m"]) > 400
    below = straight([0, 0, 300], [2000, 0, 10])
    assert float(p.evaluate(below).violations["terrain_m"]) > 0
    zone = paper.wind_zones[0]
    through_zone = straight([zone.x_m - 3000, zone.y_m, zone.z_m], [zone.x_m + 3000, zone.y_m, zone.z_m])
    ev = p.evaluate(through_zone)
    # summed over legs: the legs that pass through the centre contribute the full radius each
    assert float(ev.violations["wind_zone_m"]) >= zone.radius_m
    assert not bool(ev.feasible)
    margin = paper.margins.wind_zone_m
    beside = through_zone + np.array([0.0, zone.radius_m + margin + 10.0, 0.0])
    assert float(p.evaluate(beside).violations["wind_zone_m"]) == 0.0
    # outside the sphere but inside its margin: a hard violation of the missing metres (summed over legs)
    grazing = through_zone + np.array([0.0, zone.radius_m + 10.0, 0.0])
    ev = p.evaluate(grazing)
    assert not bool(ev.feasible)
    assert float(ev.violations["wind_zone_m"]) == pytest.approx(2 * (margin - 10.0))


def test_vectorized_evaluation_equals_row_by_row(paper):
    problems, encodings = build_problems(paper)
    p, e = problems[1], encodings[1]
    rng = np.random.default_rng(7)
    X = rng.uniform(e.lower, e.upper, size=(64, e.n_dim))
    wp = e.decode(X)
    batch = p.evaluate(wp)
    for i in range(len(X)):
        one = p.evaluate(wp[i])
        assert float(one.objective) == pytest.approx(float(batch.objective[i]), rel=1e-12)
        for k in batch.violations:
            assert float(one.violations[k]) == pytest.approx(float(batch.violations[k][i]), rel=1e-12, abs=1e-9)
    # and a stacked (flock, pigeon) batch gives the same numbers
    stacked = p.evaluate(wp.reshape(8, 8, *wp.shape[1:]))
    np.testing.assert_allclose(stacked.objective.reshape(-1), batch.objective)


def test_only_finite_numbers_come_out(paper):
    problems, encodings = build_problems(paper)
    rng = np.random.default_rng(1)
    e = encodings[0]
    X = rng.uniform(e.lower * 3, e.upper * 3, size=(200, e.n_dim))
    ev = problems[0].evaluate(e.decode(X))
    assert np.isfinite(ev.objective).all() and np.isfinite(ev.fitness).all()


def test_segment_point_distance():
    p0 = np.array([[0.0, 0, 0]])
    p1 = np.array([[10.0, 0, 0]])
    assert segment_point_distance(p0, p1, np.array([5.0, 3, 4]))[0] == pytest.approx(5.0)
    assert segment_point_distance(p0, p1, np.array([-3.0, 4, 0]))[0] == pytest.approx(5.0)
    assert segment_point_distance(p0, p0, np.array([3.0, 4, 0]))[0] == pytest.approx(5.0)


def test_waypoints_on_the_edge_of_the_space_are_inside(flat):
    p = PathProblem(flat, 0)
    wp = straight([0, 1000, 300], [9000, 1000, 300])
    wp[5, 1] = -2.3e-13  # what decoding a lateral offset at the box edge can give
    assert float(p.evaluate(wp).violations["bounds_m"]) == 0.0
    wp[5, 1] = -0.5
    assert float(p.evaluate(wp).violations["bounds_m"]) > 0.0


def test_vertical_leg_gives_finite_numbers_and_no_warning(flat):
    import warnings

    p = PathProblem(flat, 0)
    wp = straight([0, 1000, 300], [9000, 1000, 300])
    wp[6, :2] = wp[5, :2]  # leg 5 -> 6 is vertical
    wp[6, 2] += 100.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ev = p.evaluate(wp)
    assert np.isfinite(float(ev.objective))
    assert float(ev.violations["climb_rad"]) > 0
