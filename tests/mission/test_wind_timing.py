"""Mission timing in the forecast wind: ground speed from the wind triangle on every straight piece,
turns as ground-fixed arcs flown at the TAS (time = the integral of r dchi / ground speed), and the
common TAS that arrives at T in the wind. Still air stays bit for bit what it was."""

import math

import numpy as np
import pytest

from mission.route_timing import leg_wind_mps, route_for_tas, solve_route_speed
from mission.timing import fly_by_path, solve_common_airspeed, turn_radius_m
from planner.wind import WindForecast, WindLayer

BASE = 4000.0
# east 6 km, then a 90 deg left turn north 6 km, level
L_TURN = np.array([[0.0, 0.0, 500.0], [6000.0, 0.0, 500.0], [6000.0, 6000.0, 500.0]])
ZIGZAG = np.array([[0.0, 0.0, 300.0], [4000.0, 1000.0, 350.0], [8000.0, 0.0, 420.0], [12000.0, 1500.0, 400.0],
                   [16000.0, 0.0, 500.0]])


def gs(v, track_deg, wind):
    """Plain wind triangle for the checks: along-track ground speed on a track (deg from north)."""
    u = (math.sin(math.radians(track_deg)), math.cos(math.radians(track_deg)))
    along = wind[0] * u[0] + wind[1] * u[1]
    cross = wind[0] * u[1] - wind[1] * u[0]
    return math.sqrt(v * v - cross * cross) + along


def test_zero_wind_is_bit_identical_to_still_air():
    for wp in (L_TURN, ZIGZAG):
        v = np.linspace(45.0, 55.0, len(wp) - 1)
        a = fly_by_path(wp, v, 30.0, 20.0, 255.0)
        b = fly_by_path(wp, v, 30.0, 20.0, 255.0, leg_wind_mps=np.zeros((len(wp) - 1, 2)))
        assert a.eta_s.tobytes() == b.eta_s.tobytes()
    assert leg_wind_mps(ZIGZAG, BASE, WindForecast()) is None
    assert leg_wind_mps(ZIGZAG, BASE, None) is None


def test_straight_leg_in_a_headwind_and_a_crosswind():
    wp = np.array([[0.0, 0.0, 500.0], [10000.0, 0.0, 500.0]])
    head = fly_by_path(wp, np.array([50.0]), 30.0, 20.0, leg_wind_mps=np.array([[-3.0, 0.0]]))
    assert head.arrival_s == pytest.approx(9980.0 / 47.0)
    assert head.ground_speed_mps[0] == pytest.approx(47.0)
    cross = fly_by_path(wp, np.array([50.0]), 30.0, 20.0, leg_wind_mps=np.array([[0.0, 12.0]]))
    assert cross.arrival_s == pytest.approx(9980.0 / math.sqrt(50**2 - 12**2))
    assert np.isinf(fly_by_path(wp, np.array([50.0]), 30.0, 20.0, leg_wind_mps=np.array([[0.0, 55.0]])).arrival_s)


def test_turn_time_is_the_integral_of_r_dchi_over_the_ground_speed():
    v, wind = 50.0, (6.0, -4.0)
    w = np.array([wind, wind])
    still = fly_by_path(L_TURN, np.array([v, v]), 30.0, 0.0)
    windy = fly_by_path(L_TURN, np.array([v, v]), 30.0, 0.0, leg_wind_mps=w)
    r = float(turn_radius_m(v, 30.0))
    assert still.turn_radius_m[1] == pytest.approx(r)  # geometry unchanged by the wind
    assert windy.turn_radius_m[1] == still.turn_radius_m[1]
    # independent check: straight parts at their ground speeds, the arc by a fine midpoint sum over
    # the track direction from 90 deg (east) to 0 deg (north)
    d = r * math.tan(math.pi / 4)
    n = 20000
    arc = sum(r * (math.pi / 2) / n / gs(v, 90.0 - 90.0 * (k + 0.5) / n, wind) for k in range(n))
    expected = (6000.0 - d) / gs(v, 90.0, wind) + arc + (6000.0 - d) / gs(v, 0.0, wind)
    assert windy.arrival_s == pytest.approx(expected, rel=1e-6)
    assert windy.eta_s[1] == pytest.approx((6000.0 - d) / gs(v, 90.0, wind), rel=1e-12)


def test_a_turn_through_the_tailwind_is_faster_than_one_through_the_headwind():
    # from north, turn right (through east) or left (through west) to south-ish, wind towards +east
    right = np.array([[0.0, 0.0, 500.0], [0.0, 5000.0, 500.0], [1000.0, 0.0, 500.0]])
    left = right * np.array([-1.0, 1.0, 1.0])
    w = np.array([[10.0, 0.0], [10.0, 0.0]])
    t_right = fly_by_path(right, np.array([50.0, 50.0]), 30.0, 0.0, leg_wind_mps=w)
    t_left = fly_by_path(left, np.array([50.0, 50.0]), 30.0, 0.0, leg_wind_mps=w)
    arc_right = t_right.eta_s[2] - t_right.eta_s[1]
    arc_left = t_left.eta_s[2] - t_left.eta_s[1]
    assert arc_right < arc_left


def test_common_tas_arrives_at_T_in_the_wind_and_needs_more_airspeed_against_it():
    T = 330.0
    still = solve_common_airspeed(ZIGZAG, T, 40.0, 60.0, 30.0, 20.0, 255.0)
    wind = np.tile([-5.0, 1.0], (len(ZIGZAG) - 1, 1))  # mostly a headwind for the eastbound route
    head = solve_common_airspeed(ZIGZAG, T, 40.0, 60.0, 30.0, 20.0, 255.0, leg_wind_mps=wind)
    assert head.feasible and head.speed_mps > still.speed_mps + 3.0
    got = fly_by_path(ZIGZAG, np.array([head.speed_mps]), 30.0, 20.0, 255.0, leg_wind_mps=wind).arrival_s
    assert got == pytest.approx(T, abs=1e-3)


def test_route_speed_in_a_layered_forecast_and_the_rounded_items():
    fc = WindForecast(layers=(WindLayer(4000.0, 250.0, 4.0), WindLayer(5000.0, 260.0, 16.0)))
    sol, route = solve_route_speed(ZIGZAG, 300.0, 40.0, 60.0, 30.0, BASE, 0.0, fc)
    assert sol.feasible
    assert abs(route.path.arrival_s - 300.0) < 0.05
    mean_alt = BASE + 0.5 * (ZIGZAG[:-1, 2] + ZIGZAG[1:, 2])
    assert np.allclose(route.path.wind_mps, fc.vector_mps(mean_alt))
    again = route_for_tas(ZIGZAG, sol.speed_mps, 40.0, 60.0, 30.0, BASE, 0.0, fc)
    assert again.path.arrival_s == route.path.arrival_s


def test_too_strong_a_headwind_is_reported_with_the_seconds_missing():
    wind = np.tile([-15.0, 0.0], (len(ZIGZAG) - 1, 1))
    sol = solve_common_airspeed(ZIGZAG, 300.0, 40.0, 60.0, 30.0, 20.0, 255.0, leg_wind_mps=wind)
    assert not sol.feasible and sol.speed_mps == 60.0
    assert "needs more than max_mps" in sol.reason and " s late)" in sol.reason
    gale = np.tile([0.0, 70.0], (len(ZIGZAG) - 1, 1))
    sol = solve_common_airspeed(ZIGZAG, 300.0, 40.0, 60.0, 30.0, 20.0, 255.0, leg_wind_mps=gale)
    assert not sol.feasible and "does not let it hold its track" in sol.reason


@pytest.mark.parametrize("stem", ["headwind_69n", "crosswind_75km", "layered_plateau"])
def test_export_in_the_forecast_wind_writes_the_wind_and_arrives_at_T(tmp_path, stem):
    from mission.export import export_missions
    from mission.reader import read_schedule
    from planner.scenario import load_scenario
    from tests.mission.plans import REPO, dogleg_paths, write_plan_dir

    toml = REPO / "scenarios" / f"{stem}.toml"
    s = load_scenario(toml)
    folder = write_plan_dir(tmp_path / "run", toml, dogleg_paths(s), scenario=s)
    export_missions(folder)
    for u in s.uavs:
        sch = read_schedule(folder / f"{u.name}.schedule.json")
        assert sch["wind"] == s.wind.as_dict()
        assert abs(sch["arrival_error_s"]) < 0.05
        for leg in sch["legs"]:
            expected = s.wind.vector_mps(leg["mean_alt_amsl_m"])
            assert leg["wind_mps"] == pytest.approx(expected.tolist(), abs=1e-3)
            assert 0 < leg["ground_speed_mps"] != leg["speed_tas_mps"]
