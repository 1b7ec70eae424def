"""Eq 32-38: separation in time, arrival windows, the common arrival time, cooperative runs."""

import json

import numpy as np
import pytest

from planner import cooperation as co
from planner.plan import build_problems, judge, plan_scenario
from planner.world.scenario import scenario_from_dict
from tests.planner.conftest import flat_dict, small_budget


def line(a, b, n=11):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a + np.linspace(0, 1, n)[:, None] * (b - a)


def test_crossing_paths_at_the_same_time_are_rejected():
    a = line([0, 5000, 300], [10000, 5000, 300])
    b = line([5000, 0, 300], [5000, 10000, 300])
    early, _late = co.min_separation(a, 200.0, b, 200.0, 160.0)
    assert float(early) == pytest.approx(0.0, abs=1e-6)  # both at the centre at t = 100 s


def test_crossing_paths_offset_in_time_are_accepted():
    a = line([0, 5000, 300], [10000, 5000, 300])  # at the crossing at 50 % of its flight
    b = line([5000, 2000, 300], [5000, 10000, 300])  # at the crossing at 3/8 of its flight
    early, late = co.min_separation(a, 200.0, b, 200.0, 160.0)
    # relative motion: a at (50 t, 5000), b at (5000, 2000 + 40 t): closest approach worked by hand
    t = np.linspace(0, 200, 200_001)
    d = np.hypot(50 * t - 5000, 2000 + 40 * t - 5000)
    assert float(min(early, late)) == pytest.approx(d.min(), rel=1e-6)
    assert float(min(early, late)) > 500


def test_separation_check_catches_a_pass_between_waypoints():
    # Head-on on single long legs: they meet mid-leg, far from any waypoint.
    a = np.array([[0, 0, 300], [10000, 0, 300.0]])
    b = np.array([[10000, 30, 300], [0, 30, 300.0]])
    early, _late = co.min_separation(a, 100.0, b, 100.0, 80.0)
    assert float(early) == pytest.approx(30.0)
    # a coarse sampler that only looks at the waypoints would see 10 km
    assert min(np.linalg.norm(a - b, axis=1)) > 9000


def test_late_phase_is_separate_from_early_phase():
    a = line([0, 0, 300], [10000, 0, 300])
    b = line([0, 2000, 300], [10000, 50, 300])  # converges only at the very end
    early, late = co.min_separation(a, 100.0, b, 100.0, 80.0)
    assert float(late) == pytest.approx(50.0)
    assert float(early) > 300


def test_hold_at_target_after_arrival():
    a = np.array([[0, 0, 300], [1000, 0, 300.0]])  # arrives at t = 10 s and holds at (1000, 0)
    b = np.array([[3000, 0, 300], [1000, 100, 300.0]])  # arrives at t = 40 s
    early, _late = co.min_separation(a, 10.0, b, 40.0, 1e9)
    # b passes the held a at the perpendicular distance from (1000, 0) to its line: |cross| / |d|
    assert float(early) == pytest.approx(200000.0 / np.hypot(2000.0, 100.0))


def test_arrival_windows_and_common_time():
    lengths = np.array([30000.0, 24000.0])
    w = co.arrival_window(lengths, np.array([40.0, 40.0]), np.array([60.0, 60.0]))
    np.testing.assert_allclose(w, [[500, 750], [400, 600]])
    arr = co.common_arrival_time(w, lengths / 50.0)
    assert arr.feasible
    assert arr.time_s == pytest.approx(540.0)  # mean of the cruise times 600 and 480, inside [500, 600]


def test_windows_that_do_not_overlap_name_the_uav_at_fault():
    raw = small_budget(flat_dict())
    raw["uavs"][1]["start_m"] = [6000.0, 5000.0, 300.0]  # 3 km path vs 9 km: windows [50, 75] s vs [150, 225] s
    s = scenario_from_dict(raw)
    problems, _ = build_problems(s)
    wps = [line(u.start_m, u.target_m) for u in s.uavs]
    r = judge(s, "cm-pio", 0, True, wps, problems)
    assert not r.feasible
    msg = " ".join(r.reasons)
    assert "do not overlap" in msg and "A cannot arrive before" in msg and "B must arrive by" in msg


def test_eq38_time_coefficient():
    f = co.time_coefficient(
        np.array([100.0, 100.0, 100.0]), np.array([110.0, 95.0]), 300.0, np.array([True, True, False])
    )
    np.testing.assert_allclose(f, [30.0, 30.0, 0.0])  # largest gap 10 s -> N / 10; no overlap -> 0
    f0 = co.time_coefficient(np.array([100.0]), np.array([100.0]), 300.0, np.array([True]))
    assert float(f0[0]) == 300.0  # equal times: floored at 1 s, no division by zero


def test_cooperative_plan_on_the_paper_scenario_is_feasible_and_deterministic(paper):
    a = plan_scenario(paper, "cm-pio", seed=3, cooperative=True)
    b = plan_scenario(paper, "cm-pio", seed=3, cooperative=True)
    assert json.dumps(a.to_dict()) == json.dumps(b.to_dict())
    assert a.feasible, a.reasons
    T = a.arrival_time_s
    for u in a.uavs:
        assert u.window_s[0] <= T <= u.window_s[1]
        assert u.speed_mps == pytest.approx(u.length_m / T)
        assert len(u.coordination_per_iteration) == 150
    for pair in a.to_dict()["separation"]:
        assert pair["min_early_m"] >= 500 + 50 and pair["min_late_m"] >= 100 + 50  # D, d + margins


def test_impossible_targets_are_reported_infeasible():
    raw = small_budget(flat_dict())
    raw["uavs"][1]["target_m"] = [9000.0, 1050.0, 300.0]  # 50 m from A's target, d = 100 m
    s = scenario_from_dict(raw)
    r = plan_scenario(s, "cm-pio", seed=0, cooperative=True)
    assert not r.feasible
    assert any("d = 100 m + margins.separation_m = 50 m" in x for x in r.reasons)


def test_batched_common_time_separation_equals_the_general_one():
    rng = np.random.default_rng(2)
    cand = rng.uniform(0, 5000, (3, 7, 6, 3))
    ref = rng.uniform(0, 5000, (3, 6, 3))
    e1, l1 = co.min_separation_common(cand, ref, 0.8)
    e2, l2 = co.min_separation(cand[:, :, None], 1.0, ref[None, None], 1.0, 0.8)
    np.testing.assert_allclose(e1, e2, rtol=1e-12)
    np.testing.assert_allclose(l1, l2, rtol=1e-12)


def test_run_out_separation_is_the_exact_minimum_over_time_and_skew():
    rng = np.random.default_rng(7)
    for _ in range(50):
        pa, pb = rng.uniform(-300, 300, 3), rng.uniform(-300, 300, 3)
        va, vb = np.append(rng.uniform(-60, 60, 2), 0.0), np.append(rng.uniform(-60, 60, 2), 0.0)
        got = float(co.run_out_separation_m(pa, va, pb, vb, 6.0, 2.0))
        t = np.linspace(0.0, 6.0, 6001)[:, None]
        brute = min(
            float(np.linalg.norm(pa + va * t - (pb + vb * (t + s)), axis=1).min()) for s in np.arange(-2.0, 2.01, 0.5)
        )
        assert got == pytest.approx(brute, abs=0.05)


def test_last_legs_that_cross_just_past_the_targets_are_penalised():
    # The paper's geometry: targets 200 m apart, one UAV heading 21 deg, the other 68 deg; their straight
    # lines meet 103 m past A's target and 256 m past B's (worked by hand), inside d with a skew.
    ta, tb = np.array([20000.0, 19800.0, 1000.0]), np.array([19800.0, 19800.0, 1000.0])
    ua = np.array([np.sin(np.radians(21.0)), np.cos(np.radians(21.0)), 0.0])
    ub = np.array([np.sin(np.radians(68.0)), np.cos(np.radians(68.0)), 0.0])
    close = float(co.run_out_separation_m(ta, 52.0 * ua, tb, 50.0 * ub, 6.0, 2.0))
    assert close < 100.0
    assert float(co.run_out_separation_m(ta, 52.0 * ua, tb, 50.0 * ub, 0.0, 0.0)) == pytest.approx(200.0)
    # Heading apart (A to the east, B to the north) they keep their 200 m and more.
    away = co.run_out_separation_m(ta, 52.0 * np.array([1.0, 0, 0]), tb, 50.0 * np.array([0, 1.0, 0]), 6.0, 2.0)
    assert float(away) >= 180.0


def test_run_out_velocity_is_the_last_legs_direction_at_the_mean_ground_speed():
    wp = np.array([[0.0, 0.0, 300.0], [3000.0, 0.0, 400.0], [3000.0, 4000.0, 500.0]])
    v = co.run_out_velocity_mps(wp, 100.0)  # length 3000.0017 + 4000.0012 m over 100 s
    length = np.linalg.norm(np.diff(wp, axis=0), axis=1).sum()
    assert v == pytest.approx([0.0, length / 100.0, 0.0])


def test_the_plan_reports_run_outs_that_cross_past_the_targets():
    raw = small_budget(flat_dict())
    raw["uavs"][1]["target_m"] = [9000.0, 1200.0, 300.0]  # 200 m north of A's target
    s = scenario_from_dict(raw)
    problems, _ = build_problems(s)
    a = line(s.uavs[0].start_m, s.uavs[0].target_m)
    bend = [8000.0, 3000.0, 300.0]  # B's last leg heads south-south-east across A's line, 111 m past A's target
    b = np.vstack([line(s.uavs[1].start_m, bend, 6), line(bend, s.uavs[1].target_m, 6)[1:]])
    r = judge(s, "cm-pio", 0, True, [a, b], problems)
    pair = r.to_dict()["separation"][0]
    assert pair["min_late_m"] >= 150.0  # the planned paths themselves keep d + margin up to the arrival
    assert pair["min_run_out_m"] < 100.0
    assert any(
        "flying straight on for margins.run_out_s = 6 s past their targets, arriving up to "
        "margins.arrival_skew_s = 2 s apart; d = 100 m" in x
        for x in r.reasons
    ), r.reasons
    assert not r.feasible
    raw["margins"] = {"run_out_s": 0.0, "arrival_skew_s": 0.0}  # the check switched off: the targets' 200 m
    s = scenario_from_dict(raw)
    r = judge(s, "cm-pio", 0, True, [a, b], build_problems(s)[0])
    assert r.to_dict()["separation"][0]["min_run_out_m"] == pytest.approx(200.0)
    assert not any("run_out_s" in x for x in r.reasons)


def test_run_out_pruning_skips_only_pairs_that_stay_apart():
    """The pruned run-out separation equals the exact one wherever that is below the threshold, and
    skips (inf) only pairs whose exact separation is at least the threshold; targets spread over 6 km
    so that both kinds occur."""
    rng = np.random.default_rng(11)
    n = 4000
    ta, tb = rng.uniform(0, 6000, (n, 3)), rng.uniform(0, 6000, (n, 3))
    va, vb = rng.normal(0, 40, (n, 3)), rng.normal(0, 40, (n, 3))
    exact = co.run_out_separation_m(ta, va, tb, vb, 10.0, 2.0)
    pruned = co.run_out_separation_m(ta, va, tb, vb, 10.0, 2.0, within_m=1500.0)
    below = exact < 1500.0
    assert np.array_equal(pruned[below], exact[below])
    skipped = np.isinf(pruned)
    assert skipped.sum() > n // 4 and below.sum() > n // 20  # both cases exercised
    assert np.all(exact[skipped] >= 1500.0)
    assert np.array_equal(pruned[~skipped], exact[~skipped])
