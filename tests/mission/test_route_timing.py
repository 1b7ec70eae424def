"""EAS speed items per leg, the TAS they fly, whole-metre radii, and the arrival they predict."""

from __future__ import annotations

import numpy as np
import pytest

from mission.route_timing import (
    eas_for_tas_mps,
    leg_mean_alt_amsl_m,
    route_for_tas,
    route_timing,
    solve_route_speed,
)
from mission.timing import fly_by_path
from planner.world.atmosphere import eas2tas
from planner.world.scenario import Origin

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
