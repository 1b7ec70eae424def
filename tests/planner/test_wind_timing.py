"""The wind triangle and planned times in the forecast wind (eq 34-35 in moving air)."""

import numpy as np
import pytest

from planner import wind_timing as wt
from planner.flocks import CooperativeFlocks
from planner.plan import build_problems, plan_scenario
from planner.world.scenario import scenario_from_dict
from planner.world.wind import WindForecast, WindLayer
from planner.world.wind_triangle import crab_angle_deg, ground_speed_mps, leg_times_s
from tests.planner.conftest import flat_dict

EAST = np.array([1.0, 0.0])


def test_head_tail_and_cross_wind():
    assert ground_speed_mps(50.0, EAST, [-3.0, 0.0]) == pytest.approx(47.0)  # headwind
    assert ground_speed_mps(50.0, EAST, [3.0, 0.0]) == pytest.approx(53.0)  # tailwind
    assert ground_speed_mps(50.0, EAST, [0.0, 12.0]) == pytest.approx(np.sqrt(50**2 - 12**2))
    # a wind towards +north comes from the south, the right of an eastbound track: crab to the right
    assert crab_angle_deg(50.0, EAST, [0.0, 12.0]) == pytest.approx(np.degrees(np.arcsin(12 / 50)))
    assert np.isnan(ground_speed_mps(10.0, EAST, [0.0, 12.0]))  # crosswind >= airspeed
    assert np.isnan(ground_speed_mps(10.0, EAST, [-12.0, 0.0]))  # headwind >= airspeed
    # 0.0 crosswind and 0 wind: the airspeed
    assert ground_speed_mps(50.0, EAST, [0.0, 0.0]) == 50.0


def test_wind_triangle_closes():
    rng = np.random.default_rng(3)
    v = rng.uniform(40, 60, 200)
    ang = rng.uniform(0, 2 * np.pi, 200)
    track = np.stack([np.sin(ang), np.cos(ang)], -1)
    wind = rng.uniform(-15, 15, (200, 2))
    gs = ground_speed_mps(v, track, wind)
    crab = np.radians(crab_angle_deg(v, track, wind))
    heading = ang + crab
    air = v[:, None] * np.stack([np.sin(heading), np.cos(heading)], -1)
    assert np.allclose(air + wind, gs[:, None] * track, atol=1e-9)  # air velocity + wind = ground velocity


def test_calm_times_are_the_still_air_expression():
    wp = np.array([[0.0, 0.0, 300.0], [3000.0, 400.0, 500.0], [6000.0, 0.0, 450.0]])
    L = np.linalg.norm(np.diff(wp, axis=0), axis=-1).sum()
    assert wt.path_time_s(wp, 50.0, WindForecast(), 4000.0) == L / 50.0
    # a climbing leg in wind: horizontal length over the ground speed of V's horizontal component
    one = wp[:2]
    h, dz = np.hypot(3000, 400), 200.0
    t = leg_times_s(one, np.array(50.0), np.array([[0.0, 0.0]]))
    assert t[0] == pytest.approx(np.hypot(h, dz) / 50.0)


def test_headwind_and_tailwind_out_and_back_is_slower_than_still_air():
    wp = np.array([[0.0, 0.0, 300.0], [10000.0, 0.0, 300.0], [10000.0, 5000.0, 300.0], [0.0, 5000.0, 300.0]])
    still = wt.path_time_s(wp, 50.0, WindForecast(), 4000.0)
    windy = wt.path_time_s(wp, 50.0, WindForecast(270.0, 10.0), 4000.0)
    expected = 10000 / 60 + 5000 / np.sqrt(50**2 - 10**2) + 10000 / 40
    assert windy == pytest.approx(expected) and windy > still


def test_layers_are_read_at_the_leg_mean_altitude():
    fc = WindForecast(layers=(WindLayer(4000.0, 270.0, 0.0), WindLayer(5000.0, 270.0, 20.0)))
    wp = np.array([[0.0, 0.0, 400.0], [10000.0, 0.0, 600.0]])  # mean 4500 m MSL: 10 m/s tailwind
    assert np.allclose(wt.leg_winds_mps(wp, fc, 4000.0), [[10.0, 0.0]])


def test_tas_for_time_inverts_the_time():
    wp = np.array([[[0.0, 0.0, 300.0], [8000.0, 3000.0, 300.0], [16000.0, 0.0, 500.0]]] * 3)
    wp[1, :, 1] += 1000.0
    fc = WindForecast(200.0, 9.0)
    T = 360.0
    v = wt.tas_for_time_mps(wp, T, 41.0, 59.0, fc, 4000.0)
    assert np.allclose(wt.path_time_s(wp, v, fc, 4000.0), T, atol=1e-6)
    assert np.allclose(v, [float(wt.tas_for_time_mps(w, T, 41.0, 59.0, fc, 4000.0)) for w in wp])


def windy_flat(wind):
    raw = flat_dict()
    raw["wind"] = wind
    return scenario_from_dict(raw, "windy.toml")


def test_flock_windows_vectorized_equal_row_by_row():
    s = windy_flat({"from_deg": 250.0, "speed_mps": 12.0})
    problems, encodings = build_problems(s)
    f = CooperativeFlocks(s, problems, encodings)
    rng = np.random.default_rng(0)
    X = f.initial(rng, 7)
    wp = f.decode(X)  # (F, M, n_wp, 3)
    win, cruise = f._times(wp, f.vmin[:, None], f.vmax[:, None], f.vcruise[:, None])
    for i in range(wp.shape[0]):
        for j in range(wp.shape[1]):
            one = wt.arrival_window_s(wp[i, j], f.vmin[i], f.vmax[i], s.wind, 4000.0)
            assert np.allclose(win[i, j], one, rtol=0, atol=1e-9)
            assert cruise[i, j] == pytest.approx(float(wt.path_time_s(wp[i, j], f.vcruise[i], s.wind, 4000.0)))
    score = f.score(wp)
    assert score["shortfall"].shape == (2, 7)


def test_plan_in_wind_arrives_at_T_in_the_model():
    s = windy_flat({"from_deg": 270.0, "speed_mps": 8.0})  # UAVs fly east: tailwind
    r = plan_scenario(s, "cm-pio", seed=0)
    assert r.feasible, r.reasons
    for u in r.uavs:
        t = float(wt.path_time_s(u.waypoints_m, u.speed_mps, s.wind, 4000.0))
        assert t == pytest.approx(r.arrival_time_s, abs=1e-6)
        assert u.window_s[0] <= r.arrival_time_s <= u.window_s[1]
        assert u.speed_mps < u.length_m / r.arrival_time_s  # a tailwind lets it fly slower through the air


def test_wind_that_breaks_the_common_arrival_names_the_uav_and_the_seconds():
    raw = flat_dict()
    raw["wind"] = {"from_deg": 270.0, "speed_mps": 15.0}
    raw["algorithm"]["lateral_limit_m"] = 0.0  # straight paths: no detour can absorb the wind
    raw["uavs"][1]["start_m"], raw["uavs"][1]["target_m"] = [9000.0, 5000.0, 300.0], [0.0, 5000.0, 300.0]
    r = plan_scenario(scenario_from_dict(raw, "w.toml"), "cm-pio", seed=0)
    assert not r.feasible
    assert any("arrival windows do not overlap" in x for x in r.reasons)
    # A (tailwind) must arrive by about 9000 / (41 + 15) = 161 s; B (headwind) not before 9000 / (59 - 15) = 205 s
    T = r.arrival_time_s
    a, b = (u.window_s for u in r.uavs)
    assert a[1] == pytest.approx(9000 / 56, rel=0.01) and b[0] == pytest.approx(9000 / 44, rel=0.01)
    assert f"A: in the forecast wind it must arrive by {a[1]:.1f} s, {T - a[1]:.1f} s before T = {T:.1f} s" in r.reasons
    assert (
        f"B: in the forecast wind it cannot arrive before {b[0]:.1f} s, {b[0] - T:.1f} s after T = {T:.1f} s"
        in r.reasons
    )


def test_wind_stronger_than_the_aircraft_is_reported_per_leg():
    r = plan_scenario(windy_flat({"from_deg": 0.0, "speed_mps": 60.0}), "cm-pio", seed=0)
    assert not r.feasible
    assert any("cannot be flown in the forecast wind" in x for x in r.reasons)
    assert all(np.isfinite(u.window_s).all() for u in r.uavs)
