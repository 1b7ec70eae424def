"""The fly-by timing model against closed-form geometry, and the airspeed solver."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.timing import G_MPS2, fly_by_path, fly_by_switch_m, solve_common_airspeed, turn_radius_m
from mission.vertical_profile import ClimbLimits


def test_turn_radius() -> None:
    assert float(turn_radius_m(50.0, 30.0)) == pytest.approx(2500.0 / (G_MPS2 * math.tan(math.pi / 6)))


def test_straight_line_flown_length_is_the_line_minus_the_target_circle() -> None:
    wp = np.array([[0.0, 0.0, 0.0], [3000.0, 4000.0, 0.0]])
    f = fly_by_path(wp, np.array([50.0]), 30.0, 20.0)
    assert f.flown_length_m == pytest.approx(4980.0)
    assert f.arrival_s == pytest.approx(4980.0 / 50.0)


def test_right_angle_turn_cuts_2r_minus_quarter_circle() -> None:
    wp = np.array([[0.0, 0.0, 0.0], [0.0, 5000.0, 0.0], [5000.0, 5000.0, 0.0]])
    v = 50.0
    r = float(turn_radius_m(v, 30.0))
    f = fly_by_path(wp, np.array([v]), 30.0, 0.0)
    assert f.turn_deg[1] == pytest.approx(90.0)
    assert f.switch_m[1] == pytest.approx(r)
    assert f.flown_length_m == pytest.approx(10000.0 - 2 * r + r * math.pi / 2)
    assert f.eta_s[1] == pytest.approx((5000.0 - r) / v)


def test_capped_switch_distance_makes_a_late_turn() -> None:
    # 90 degrees at r ~ 441 m with the switch capped at 255 m: the arc starts 186 m late, ends 186 m
    # outside the outgoing track and 0 m further along; an S-turn (two arcs of r) brings it back.
    wp = np.array([[0.0, 0.0, 0.0], [0.0, 5000.0, 0.0], [5000.0, 5000.0, 0.0]])
    r = float(turn_radius_m(50.0, 30.0))
    ideal = fly_by_path(wp, np.array([50.0]), 30.0, 0.0)
    capped = fly_by_path(wp, np.array([50.0]), 30.0, 0.0, max_switch_m=255.0)
    late = r - 255.0
    phi = math.acos(1.0 - late / (2.0 * r))
    extra = late + 2 * r * phi - 2 * r * math.sin(phi)
    assert capped.switch_m[1] == pytest.approx(255.0) and capped.fly_by_switch_m[1] == pytest.approx(r)
    assert capped.late_turn_extra_m[1] == pytest.approx(extra)
    assert capped.flown_length_m == pytest.approx(ideal.flown_length_m + extra)
    assert capped.eta_s[1] == pytest.approx((5000.0 - 255.0) / 50.0)
    # Below the cap nothing changes.
    small = np.array([[0.0, 0.0, 0.0], [0.0, 5000.0, 0.0], [1000.0, 10000.0, 0.0]])
    assert fly_by_path(small, np.array([50.0]), 30.0, 20.0, max_switch_m=255.0).flown_length_m == pytest.approx(
        fly_by_path(small, np.array([50.0]), 30.0, 20.0).flown_length_m
    )


def test_climb_counts_in_the_length() -> None:
    wp = np.array([[0.0, 0.0, 0.0], [4000.0, 0.0, 3000.0]])
    f = fly_by_path(wp, np.array([50.0]), 30.0, 0.0)
    assert f.flown_length_m == pytest.approx(5000.0)


def test_tight_turns_are_scaled_to_fit_and_report_more_bank() -> None:
    # Two 90 degree turns 300 m apart: r ~ 441 m does not fit, both switch distances shrink to 150 m.
    wp = np.array([[0.0, 0.0, 0.0], [0.0, 3000.0, 0.0], [300.0, 3000.0, 0.0], [300.0, 0.0, 0.0]])
    f = fly_by_path(wp, np.array([50.0]), 30.0, 20.0)
    assert f.switch_m[1] == pytest.approx(150.0) and f.switch_m[2] == pytest.approx(150.0)
    assert f.bank_required_deg[1] > 30.0


def test_vertical_leg_is_rejected() -> None:
    with pytest.raises(ValueError, match="leg 0"):
        fly_by_path(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 100.0]]), np.array([50.0]), 30.0, 20.0)


@st.composite
def planner_like_paths(draw) -> np.ndarray:
    """Polylines a planner returns for a 40-60 m/s aircraft: legs of 800 m (plateau_3uav's min_leg_m, about
    one turn radius at 60 m/s) to 8 km, turns up to plateau_3uav's max_turn_deg of 60 deg, climbs within
    the ceiling. With sharper turns the late turns (fly-by distance capped at ArduPlane's 255 m) grow
    with speed faster than the time they save: Hypothesis found an 800 m leg and a 79 deg turn arriving
    0.012 s later at 60 m/s than at 40 m/s. The arrival time is then flat in the speed, and the
    schedule's warnings name every capped turn."""
    n_leg = draw(st.integers(2, 9))
    heading = draw(st.floats(-math.pi, math.pi))
    pts = [np.array([0.0, 0.0, draw(st.floats(0.0, 1200.0))])]
    for k in range(n_leg):
        if k:
            heading += math.radians(draw(st.floats(-60.0, 60.0)))
        length = draw(st.floats(800.0, 8000.0))
        z = draw(st.floats(0.0, 1200.0))
        pts.append(pts[-1] + np.array([length * math.sin(heading), length * math.cos(heading), z - pts[-1][2]]))
    return np.array(pts)


@settings(max_examples=100, deadline=None)
@given(planner_like_paths(), st.floats(0.0, 1.0), st.sampled_from([math.inf, 255.0]))
def test_solver_hits_the_arrival_time(wp, frac, cap) -> None:
    slow = fly_by_path(wp, np.array([40.0]), 30.0, 20.0, cap).arrival_s
    fast = fly_by_path(wp, np.array([60.0]), 30.0, 20.0, cap).arrival_s
    assert fast < slow  # arrival time decreases with speed
    target = fast + frac * (slow - fast)
    sol = solve_common_airspeed(wp, target, 40.0, 60.0, 30.0, 20.0, cap)
    assert sol.feasible and 40.0 <= sol.speed_mps <= 60.0
    got = fly_by_path(wp, np.array([sol.speed_mps]), 30.0, 20.0, cap).arrival_s
    assert abs(got - target) < 0.01


def test_solver_reports_infeasible_and_clamps() -> None:
    wp = np.array([[0.0, 0.0, 0.0], [10000.0, 0.0, 0.0]])
    too_soon = solve_common_airspeed(wp, 100.0, 40.0, 60.0, 30.0, 20.0)
    assert not too_soon.feasible and too_soon.speed_mps == 60.0 and "max_mps" in too_soon.reason
    too_late = solve_common_airspeed(wp, 1000.0, 40.0, 60.0, 30.0, 20.0)
    assert not too_late.feasible and too_late.speed_mps == 40.0 and "min_mps" in too_late.reason


def _bisection_oracle(wp, arrival_s, lo, hi, bank, radius, cap, wind, limits) -> tuple[float, bool]:
    """solve_common_airspeed as it was before mission.rounded_root: bisection on [lo, hi] to adjacent
    floats, rounded to 6 decimals."""

    def arrival(v: float) -> float:
        return fly_by_path(wp, np.array([v]), bank, radius, cap, wind, limits).arrival_s

    min_mps, max_mps = lo, hi
    slowest, fastest = arrival(lo), arrival(hi)
    if not math.isfinite(fastest) or arrival_s < fastest:
        return max_mps, False
    if arrival_s > slowest:
        return min_mps, False
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if arrival(mid) > arrival_s:
            lo = mid
        else:
            hi = mid
    return min(max(round(0.5 * (lo + hi), 6), min_mps), max_mps), True


@pytest.mark.parametrize("seed", range(36))
def test_solver_equals_a_plain_bisection(seed) -> None:
    """Random planner-like paths (turns up to 60 deg), capped or not, in still air, a wind, or one the
    aircraft cannot fly at its slowest (or any) speed, with or without climb limits; arrival times inside
    the feasible range, at its ends and outside it (too early, too late)."""
    rng = np.random.default_rng(seed)
    n_leg = int(rng.integers(1, 9))
    heading = rng.uniform(-math.pi, math.pi)
    pts = [np.array([0.0, 0.0, rng.uniform(0.0, 1200.0)])]
    for k in range(n_leg):
        if k:
            heading += math.radians(rng.uniform(-60.0, 60.0))
        length = rng.uniform(800.0, 8000.0)
        pts.append(pts[-1] + [length * math.sin(heading), length * math.cos(heading), rng.uniform(-400, 400)])
    wp = np.array(pts)
    cap = [math.inf, 255.0][seed % 2]
    if seed % 3 == 0:
        wind = None
    elif seed % 3 == 1:
        wind = rng.uniform(-15.0, 15.0, (n_leg, 2))
    else:  # 40-75 m/s: too strong to fly at the slowest speeds, at times even at the fastest
        wind = np.tile(rng.uniform(40.0, 75.0) * np.array([math.sin(heading), math.cos(heading)]), (n_leg, 1))
    limits = None if seed % 4 < 2 else ClimbLimits(rng.uniform(2.0, 10.0), rng.uniform(2.0, 10.0))
    lo, hi = rng.uniform(25.0, 45.0), rng.uniform(50.0, 70.0)
    slowest = fly_by_path(wp, np.array([lo]), 30.0, 20.0, cap, wind, limits).arrival_s
    fastest = fly_by_path(wp, np.array([hi]), 30.0, 20.0, cap, wind, limits).arrival_s
    targets = [fastest - 5.0, fastest, slowest, slowest + 5.0, 0.5 * (fastest + slowest), 1000.0]
    targets += list(fastest + rng.uniform(0.0, 1.0, 8) * (min(slowest, 10 * fastest) - fastest))
    for target in filter(math.isfinite, targets):
        sol = solve_common_airspeed(wp, target, lo, hi, 30.0, 20.0, cap, leg_wind_mps=wind, climb_limits=limits)
        assert (sol.speed_mps, sol.feasible) == _bisection_oracle(wp, target, lo, hi, 30.0, 20.0, cap, wind, limits)


@pytest.mark.parametrize("seed", range(20))
def test_fly_by_switch_alone_equals_the_whole_path(seed) -> None:
    rng = np.random.default_rng(seed)
    n_leg = int(rng.integers(1, 10))
    heading = rng.uniform(-math.pi, math.pi)
    pts = [np.array([0.0, 0.0, 500.0])]
    for k in range(n_leg):
        if k:
            heading += math.radians(rng.uniform(-150.0, 150.0))
        length = rng.uniform(30.0, 8000.0)
        pts.append(pts[-1] + [length * math.sin(heading), length * math.cos(heading), rng.uniform(-300, 300)])
    wp, v = np.array(pts), rng.uniform(30.0, 70.0, n_leg)
    whole = fly_by_path(wp, v, 30.0, 20.0, 255.0, rng.uniform(-9.0, 9.0, (n_leg, 2)), ClimbLimits(5.0, 5.0))
    assert fly_by_switch_m(wp, v, 30.0, 20.0).tobytes() == whole.fly_by_switch_m.tobytes()
