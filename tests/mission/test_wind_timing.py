"""Mission timing in the forecast wind: ground speed from the wind triangle on every straight piece,
turns as ground-fixed arcs flown at the TAS (time = the integral of r dchi / ground speed), and the
common TAS that arrives at T in the wind. Still air stays bit for bit what it was."""

import math

import numpy as np
import pytest

from mission.route_timing import leg_wind_mps, route_for_tas, solve_route_speed
from mission.timing import fly_by_path, solve_common_airspeed, turn_radius_m
from planner.world.geodesy import true_to_local_en
from planner.world.scenario import Origin
from planner.world.wind import WindForecast, WindLayer

ORIGIN = Origin(34.0, 92.0, 4000.0)
BASE = ORIGIN.base_altitude_msl_m
# east 6 km, then a 90 deg left turn north 6 km, level
L_TURN = np.array([[0.0, 0.0, 500.0], [6000.0, 0.0, 500.0], [6000.0, 6000.0, 500.0]])
ZIGZAG = np.array(
    [[0.0, 0.0, 300.0], [4000.0, 1000.0, 350.0], [8000.0, 0.0, 420.0], [12000.0, 1500.0, 400.0], [16000.0, 0.0, 500.0]]
)


def gs(v, track_deg, wind):
    """Plain wind triangle for the checks: along-track ground speed on a track (deg from north)."""
    u = (math.sin(math.radians(track_deg)), math.cos(math.radians(track_deg)))
    along = wind[0] * u[0] + wind[1] * u[1]
    cross = wind[0] * u[1] - wind[1] * u[0]
    return math.sqrt(v * v - cross * cross) + along


def climbing_gs(v, grade, track_deg, wind):
    """Ground speed on a ground path of the given grade: the horizontal airspeed x with
    x² + (gs(x)·grade)² = v², found by bisection (independent of the code's fixed point)."""
    lo, hi = 0.5 * v, v
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid * mid + (gs(mid, track_deg, wind) * grade) ** 2 > v * v:
            hi = mid
        else:
            lo = mid
    return gs(0.5 * (lo + hi), track_deg, wind)


def test_a_climb_in_wind_is_flown_at_the_ground_speeds_climb_rate():
    """A 6 deg ground-path climb at 52 m/s TAS: the vertical speed is the ground speed's (g·tan 6°), so in
    a tailwind less of the airspeed is left for the horizontal and the leg takes longer than with the
    still-air split V / sqrt(1 + grade²); in a headwind shorter. JSBSim, altiplano_tailwind (5.9° climb down
    an 8 m/s wind): 59.39 m/s flown, 59.46 planned with the still-air split, 59.375 with this one."""
    from planner.world.wind_triangle import climbing_ground_speed_mps

    v, grade = 52.0, math.tan(math.radians(6.0))
    track = np.array([0.0, 1.0])
    for wind in ([0.0, 8.0], [0.0, -8.0], [3.0, 7.0], [-5.0, 2.0]):
        got = float(climbing_ground_speed_mps(v, grade, track, np.array(wind)))
        assert got == pytest.approx(climbing_gs(v, grade, 0.0, wind), abs=1e-6)
        split = gs(v / math.sqrt(1 + grade * grade), 0.0, wind)
        along = wind[1]
        assert (got < split) if along > 0 else (got > split)
    assert float(climbing_ground_speed_mps(v, grade, track, np.zeros(2))) == pytest.approx(
        v / math.sqrt(1 + grade * grade), rel=1e-12
    )
    # A straight climbing leg of the mission timing takes its horizontal length (up to the target's 20 m
    # acceptance radius) over that ground speed.
    wp = np.array([[0.0, 0.0, 300.0], [0.0, 4000.0, 300.0 + 4000.0 * grade]])
    path = fly_by_path(wp, np.array([v]), 30.0, 20.0, np.array([20.0, 20.0]), np.array([[0.0, 8.0]]))
    assert path.eta_s[-1] == pytest.approx(3980.0 / climbing_gs(v, grade, 0.0, [0.0, 8.0]), rel=1e-9)


def test_zero_wind_is_bit_identical_to_still_air():
    for wp in (L_TURN, ZIGZAG):
        v = np.linspace(45.0, 55.0, len(wp) - 1)
        a = fly_by_path(wp, v, 30.0, 20.0, 255.0)
        b = fly_by_path(wp, v, 30.0, 20.0, 255.0, leg_wind_mps=np.zeros((len(wp) - 1, 2)))
        assert a.eta_s.tobytes() == b.eta_s.tobytes()
    assert leg_wind_mps(ZIGZAG, ORIGIN, WindForecast()) is None
    assert leg_wind_mps(ZIGZAG, ORIGIN, None) is None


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
    sol, route = solve_route_speed(ZIGZAG, 300.0, 40.0, 60.0, 30.0, ORIGIN, 0.0, fc)
    assert sol.feasible
    assert abs(route.path.arrival_s - 300.0) < 0.05
    mean_alt = BASE + 0.5 * (ZIGZAG[:-1, 2] + ZIGZAG[1:, 2])
    middle = 0.5 * (ZIGZAG[:-1] + ZIGZAG[1:])
    assert np.allclose(route.path.wind_mps, true_to_local_en(ORIGIN, middle, fc.vector_mps(mean_alt)))
    again = route_for_tas(ZIGZAG, sol.speed_mps, 40.0, 60.0, 30.0, ORIGIN, 0.0, fc)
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
    from planner.world.scenario import load_scenario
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
            # the forecast at the leg's altitude, in local components: turned by the meridian convergence,
            # under 0.5 deg within the scenarios' 80 km
            expected = s.wind.vector_mps(leg["mean_alt_amsl_m"])
            got = np.array(leg["wind_mps"])
            assert np.hypot(*got) == pytest.approx(np.hypot(*expected), abs=1e-3)
            turned = math.atan2(expected[0] * got[1] - expected[1] * got[0], expected @ got)
            assert abs(math.degrees(turned)) < 0.5
            assert 0 < leg["ground_speed_mps"] != leg["speed_tas_mps"]


def test_the_wind_is_applied_in_true_directions_along_a_long_route():
    """crosswind_75km's geometry: 74 km east at 34 deg N, 12 m/s from the south. True north turns 0.45 deg
    west of local y by the far end (meridian convergence), so the crosswind has a headwind part there.
    Both flight engines apply the forecast in true directions at the aircraft (JSBSim, and ArduPlane SITL:
    measured 1.55 s more over the route than the local-axes timing predicted). Each leg's ground speed
    must be the wind triangle on its true track, computed here from the waypoints' latitude/longitude."""
    from planner.world.geodesy import local_to_geodetic

    route_m = np.column_stack([np.linspace(2000.0, 76000.0, 11), np.full(11, 7000.0), np.full(11, 800.0)])
    fc = WindForecast(180.0, 12.0)
    r = route_for_tas(route_m, 50.0, 40.0, 60.0, 30.0, ORIGIN, 0.0, fc)
    lla = local_to_geodetic(ORIGIN, route_m)
    for k in range(len(route_m) - 1):
        lat = math.radians(0.5 * (lla[k, 0] + lla[k + 1, 0]))
        # the true bearing of the leg (a local equirectangular view is exact enough over 7 km)
        dn = math.radians(lla[k + 1, 0] - lla[k, 0]) * 6_362_000.0
        de = math.radians(lla[k + 1, 1] - lla[k, 1]) * 6_388_000.0 * math.cos(lat)
        bearing = math.degrees(math.atan2(de, dn))
        assert r.path.ground_speed_mps[k] == pytest.approx(gs(r.tas_mps[k], bearing, (0.0, 12.0)), abs=2e-3)
    assert r.path.ground_speed_mps[-1] < r.path.ground_speed_mps[0] - 0.08  # 0.09 m/s of headwind at the end
    # against the wind taken along the local axes everywhere: 1.5 s later at 50 m/s
    local_axes = fly_by_path(route_m, r.tas_mps, 30.0, 20.0, r.acceptance_m, np.tile([0.0, 12.0], (10, 1)))
    assert r.path.arrival_s - local_axes.arrival_s == pytest.approx(1.55, abs=0.1)


def test_holds_end_loiters_and_run_ins_in_a_layered_wind(tmp_path):
    """layered_plateau (3 m/s at 4.0 km to 15 m/s at 5.2 km): every circle is sized for its highest ground
    speed, TAS + the wind there (calm: the TAS alone), the schedule carries the hold's wind for the phase
    lock, and the run-in's time takes the wind at the run-in's mean altitude (a raised hold descends)."""
    from mission.export import export_missions
    from mission.hold import hold_speed_band_tas_mps
    from mission.reader import read_schedule
    from mission.timing import turn_radius_m
    from planner.world.atmosphere import eas2tas
    from planner.world.scenario import load_scenario
    from tests.mission.plans import REPO, dogleg_paths, write_plan_dir

    toml = REPO / "scenarios" / "layered_plateau.toml"
    s = load_scenario(toml)
    folder = write_plan_dir(tmp_path / "run", toml, dogleg_paths(s), scenario=s)
    export_missions(folder)
    base = s.origin.base_altitude_msl_m
    for u in s.uavs:
        sch = read_schedule(folder / f"{u.name}.schedule.json")
        st, legs = sch["start"], sch["legs"]
        top = hold_speed_band_tas_mps(legs[0]["speed_tas_mps"], u.profile)[1]
        w_hold = float(np.hypot(*s.wind.vector_mps(base + u.start_m[2])))
        assert st["hold_radius_m"] == math.ceil(s.mission.hold_radius_factor * turn_radius_m(top + w_hold, 30.0))
        hold_alt = base + st["hold_centre_m"][2]
        local = true_to_local_en(s.origin, np.array(st["hold_centre_m"]), s.wind.vector_mps(hold_alt))[0]
        assert st["hold_wind_mps"] == pytest.approx(local.tolist(), abs=1e-3)
        w_end = float(np.hypot(*s.wind.vector_mps(base + u.target_m[2])))
        assert sch["loiter"]["radius_m"] >= math.ceil(1.25 * turn_radius_m(legs[-1]["speed_tas_mps"] + w_end, 30.0))
        # run-in: wind at the mean altitude of the gate and S
        g, start = np.array(st["gate_m"]), np.array(u.start_m)
        track = (start[:2] - g[:2]) / np.linalg.norm(start[:2] - g[:2])
        tas = legs[0]["speed_eas_mps"] * float(eas2tas(hold_alt))  # the release item: the first leg's EAS
        mid = 0.5 * (g + start)
        w = true_to_local_en(s.origin, mid, s.wind.vector_mps(base + mid[2]))[0]
        # ... on the run-in's grade: the climb (here descent) rate is the ground speed's (see climbing_gs)
        grade = (start[2] - g[2]) / np.linalg.norm(start[:2] - g[:2])
        flown = climbing_gs(tas, grade, math.degrees(math.atan2(*track)), w)
        assert st["run_in_s"] == pytest.approx(st["run_in_m"] / flown, abs=2e-3)
