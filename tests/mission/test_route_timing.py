"""EAS speed items per leg, the TAS they fly, whole-metre radii, and the arrival they predict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.route_timing import (
    eas_for_tas_mps,
    leg_mean_alt_amsl_m,
    leg_wind_mps,
    route_for_tas,
    route_timing,
    solve_route_speed,
)
from mission.timing import fly_by_path, solve_common_airspeed
from mission.vertical_profile import ClimbLimits
from planner.world.atmosphere import eas2tas
from planner.world.scenario import Origin
from planner.world.wind import WindForecast, WindLayer

ORIGIN = Origin(34.0, 92.0, 4000.0)
BASE = ORIGIN.base_altitude_msl_m
# Level, then a climb of 600 m, then level again.
CLIMB = np.array([[0.0, 0.0, 300.0], [5000.0, 0.0, 300.0], [11000.0, 2000.0, 900.0], [18000.0, 2500.0, 900.0]])


def test_a_climbing_leg_gets_a_lower_eas_than_the_level_leg_before_it() -> None:
    r = route_for_tas(CLIMB, 50.0, 40.0, 60.0, 30.0, ORIGIN, 0.0)
    assert r.eas_mps[1] < r.eas_mps[0] and r.eas_mps[2] < r.eas_mps[1]
    assert np.all(np.round(r.eas_mps, 2) == r.eas_mps)
    alt = leg_mean_alt_amsl_m(CLIMB, BASE)
    assert alt.tolist() == [4300.0, 4600.0, 4900.0]
    # Each leg flies EAS * eas2tas(mean altitude): within a rounding step of the wanted TAS.
    assert r.tas_mps == pytest.approx(r.eas_mps * eas2tas(alt))
    assert np.all(np.abs(r.tas_mps - 50.0) <= 0.005 * eas2tas(alt) + 1e-9)


def test_temperature_offset_lowers_the_eas_for_the_same_tas() -> None:
    alt = np.array([4500.0])
    assert eas_for_tas_mps(50.0, alt, 20.0, 40.0, 60.0)[0] < eas_for_tas_mps(50.0, alt, 0.0, 40.0, 60.0)[0]


def test_rounding_never_leaves_the_tas_range() -> None:
    alt = np.array([4300.0, 4350.0, 4370.0, 4900.0])
    for v in (40.0, 60.0):
        tas = eas_for_tas_mps(v, alt, 0.0, 40.0, 60.0) * eas2tas(alt)
        assert np.all(tas >= 40.0 - 1e-9) and np.all(tas <= 60.0 + 1e-9)


@pytest.mark.parametrize("arrival_s", [330.0, 380.0, 430.0])
def test_the_rounded_eas_items_reproduce_the_arrival_time(arrival_s) -> None:
    sol, r = solve_route_speed(CLIMB, arrival_s, 40.0, 60.0, 30.0, ORIGIN, 0.0)
    assert sol.feasible
    assert abs(r.path.arrival_s - arrival_s) < 0.05
    # Recomputed from the items as written (the vehicle's view): same prediction.
    again = route_timing(CLIMB, r.eas_mps, 30.0, ORIGIN, 0.0)
    assert again.path.arrival_s == pytest.approx(r.path.arrival_s, abs=1e-9)
    tas = r.eas_mps * eas2tas(leg_mean_alt_amsl_m(CLIMB, BASE))
    direct = fly_by_path(CLIMB, tas, 30.0, 20.0, r.acceptance_m)
    assert direct.arrival_s == pytest.approx(r.path.arrival_s, abs=1e-9)


def test_infeasible_arrival_is_reported_with_the_clamped_route() -> None:
    sol, r = solve_route_speed(CLIMB, 100.0, 40.0, 60.0, 30.0, ORIGIN, 0.0)
    assert not sol.feasible and "max_mps" in sol.reason
    assert np.all(r.tas_mps <= 60.0 + 1e-9)


def _route_oracle(wp, v, lo, hi, fc, limits):
    """The route of one common TAS as solve_route_speed built it for every candidate before it shared
    the legs' ratios and winds and kept one timing per set of items: written out from the primitives."""
    ratio = eas2tas(BASE + 0.5 * (wp[:-1, 2] + wp[1:, 2]))
    eas = np.round(v / ratio, 2)
    eas = np.where(eas * ratio > hi, eas - 0.01, eas)
    eas = np.round(np.where(eas * ratio < lo, eas + 0.01, eas), 2)
    tas = eas * ratio
    ideal = fly_by_path(wp, tas, 30.0, 20.0, 255.0)
    written = np.array([min(max(math.floor(d), 20.0), 255.0) for d in ideal.fly_by_switch_m])
    written[0] = written[-1] = 20.0
    path = fly_by_path(wp, tas, 30.0, 20.0, written, leg_wind_mps(wp, ORIGIN, fc), limits)
    return eas, written, path


@pytest.mark.parametrize("seed", range(24))
def test_solve_route_speed_equals_the_route_by_route_search(seed) -> None:
    """The refinement around the common TAS, with the routes of all its candidate speeds built afresh,
    gives the same speed, items, radii and timing; in still air, a steady wind and a layered one, with
    and without climb limits, for arrival times inside and outside the feasible range."""
    rng = np.random.default_rng(seed)
    n_leg = int(rng.integers(1, 8))
    heading = rng.uniform(-math.pi, math.pi)
    pts = [np.array([0.0, 0.0, rng.uniform(200.0, 1200.0)])]
    for k in range(n_leg):
        if k:
            heading += math.radians(rng.uniform(-60.0, 60.0))
        length = rng.uniform(800.0, 8000.0)
        z = np.clip(pts[-1][2] + rng.uniform(-500, 500), 100.0, 1500.0)
        pts.append(np.array([pts[-1][0] + length * math.sin(heading), pts[-1][1] + length * math.cos(heading), z]))
    wp = np.array(pts)
    fc = [
        None,
        WindForecast(rng.uniform(0.0, 360.0), rng.uniform(0.0, 15.0)),
        WindForecast(layers=(WindLayer(4000.0, 250.0, 4.0), WindLayer(5500.0, rng.uniform(0.0, 360.0), 16.0))),
    ][seed % 3]
    limits = None if seed % 2 else ClimbLimits(rng.uniform(3.0, 10.0), rng.uniform(3.0, 10.0))
    lo, hi = 40.0, 60.0
    slowest = route_for_tas(wp, lo, lo, hi, 30.0, ORIGIN, 0.0, fc, limits).path.arrival_s
    fastest = route_for_tas(wp, hi, lo, hi, 30.0, ORIGIN, 0.0, fc, limits).path.arrival_s
    for target in [fastest - 3.0, slowest + 3.0, *(fastest + rng.uniform(0.0, 1.0, 4) * (slowest - fastest))]:
        sol, r = solve_route_speed(wp, target, lo, hi, 30.0, ORIGIN, 0.0, fc, limits)
        common = solve_common_airspeed(wp, target, lo, hi, 30.0, 20.0, 255.0, 6, leg_wind_mps(wp, ORIGIN, fc), limits)
        speed = common.speed_mps
        candidates = [(speed, _route_oracle(wp, speed, lo, hi, fc, limits))]
        if common.feasible:
            a, b = max(lo, speed - 0.5), min(hi, speed + 0.5)
            for _ in range(40):
                mid = round(0.5 * (a + b), 6)
                if mid in (a, b):
                    break
                candidates.append((mid, _route_oracle(wp, mid, lo, hi, fc, limits)))
                if candidates[-1][1][2].arrival_s > target:
                    a = mid
                else:
                    b = mid
        v, (eas, written, path) = min(candidates, key=lambda c: (abs(c[1][2].arrival_s - target), abs(c[0] - speed)))
        assert (sol.speed_mps, sol.feasible) == (v, common.feasible)
        assert r.eas_mps.tobytes() == eas.tobytes() and r.acceptance_m.tobytes() == written.tobytes()
        assert r.path.eta_s.tobytes() == path.eta_s.tobytes()
        assert r.path.leg_flown_m.tobytes() == path.leg_flown_m.tobytes()
