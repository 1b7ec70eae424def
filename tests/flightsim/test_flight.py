"""Short JSBSim flights of hand-built missions (no planner): timing, terrain, wind, separation, tlog, errors."""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from flightsim.checks import check_flight
from flightsim.errors import FlightError
from flightsim.fly import fly_plan_dir
from flightsim.route import RouteError, route_from_mission
from flightsim.simulate import UavSetup, simulate
from flightsim.tlog import tlog_bytes
from flightsim.wind import WindField
from planner.world.scenario import Peak, WindZone
from tests.flightsim.helpers import PAPER, flat_scenario, make_mission

REPO = Path(__file__).resolve().parents[2]
RADIUS_M = 30.0


def fly(
    scenario, legs: dict[str, tuple[list, list]], max_time_s: float = 400.0, seed: int = 1, aircraft: str = "cmpio_uav"
):
    prof = scenario.profiles[0]
    setups = []
    for i, (name, (pts, speeds)) in enumerate(legs.items()):
        route = route_from_mission(make_mission(scenario.origin, pts, speeds, RADIUS_M), scenario.origin, 50.0)
        setups.append(UavSetup(name, i + 1, aircraft, prof, route, seed + i))
    traces = simulate(setups, scenario, WindField.from_scenario(scenario), max_time_s)
    return traces, check_flight(traces, scenario, None)


def test_straight_mission_arrives_at_the_predicted_time():
    s = flat_scenario()
    length_m, speed = 8000.0, 50.0
    traces, res = fly(s, {"A": ([(0, 0, 300), (length_m, 0, 300)], [speed])})
    predicted_s = (length_m - RADIUS_M) / speed
    assert res.passed, res.failures
    assert abs(traces[0].arrival_time_s - predicted_s) < 1.0
    assert np.nanmax(np.abs(traces[0].xtrack_m)) < 5.0
    assert np.nanmax(np.abs(traces[0].alt_err_m)) < 5.0


def test_do_change_speed_applies_on_its_leg():
    s = flat_scenario()
    traces, res = fly(s, {"A": ([(0, 0, 300), (3000, 0, 300), (3000, 6000, 300)], [45.0, 58.0])})
    tr = traces[0]
    assert res.passed, res.failures
    first = (tr.t_s > 20) & (tr.t_s < 55)
    late = tr.t_s > tr.arrival_time_s - 30
    assert abs(np.median(tr.tas_mps[first]) - 45.0) < 0.5
    assert abs(np.median(tr.tas_mps[late]) - 58.0) < 0.5


def test_mission_into_a_hill_is_a_terrain_contact_failure():
    s = flat_scenario()
    s = dataclasses.replace(
        s,
        terrain=dataclasses.replace(
            s.terrain, peaks=(Peak(x_m=4000.0, y_m=0.0, height_m=800.0, x_scale_m=800.0, y_scale_m=800.0),)
        ),
    )
    traces, res = fly(s, {"A": ([(0, 0, 300), (8000, 0, 300)], [50.0])})
    assert not res.passed
    assert not traces[0].reached_target
    assert any("terrain contact" in f for f in res.failures)


def test_crosswind_sphere_makes_the_aircraft_crab_and_hold_the_track():
    calm = flat_scenario()
    zone = WindZone(
        x_m=5000.0,
        y_m=0.0,
        z_m=300.0,
        radius_m=2500.0,
        wind_east_mps=0.0,
        wind_north_mps=10.0,
        wind_up_mps=0.0,
        turbulence_severity=0,
        taper_m=300.0,
    )
    windy = dataclasses.replace(calm, wind_zones=(zone,))
    legs = {"A": ([(0, 0, 300), (10000, 0, 300)], [50.0])}
    (t_calm,), _ = fly(calm, legs)
    (t_wind,), res = fly(windy, legs)
    core = np.linalg.norm(t_wind.xyz_m[:, :2] - [5000.0, 0.0], axis=1) < 1500.0
    # Heading east (90 deg); the air moves north, so the nose turns south by asin(W / V) to hold the track.
    crab_deg = np.degrees(t_wind.att_rad[core, 2]) % 360.0 - 90.0
    expected = math.degrees(math.asin(10.0 / 50.0))
    assert abs(np.median(crab_deg) - expected) < 2.0
    assert np.median(np.abs(np.degrees(t_calm.att_rad[:, 2]) % 360.0 - 90.0)) < 0.5
    assert np.nanmax(np.abs(t_wind.xtrack_m)) < 25.0  # the track is held; without the crab: 10 m/s x 70 s
    assert np.all(np.abs(t_wind.wind_mps[core, 1] - 10.0) < 1e-9)
    # The incursion is reported (the default threshold allows no time inside a wind zone).
    assert res.uavs[0].time_in_wind_zones_s[0] > 90.0
    assert any("inside wind zone 0 (route " in f for f in res.failures)


def test_head_on_uavs_are_a_separation_failure():
    s = flat_scenario()
    _, res = fly(
        s,
        {"A": ([(0, 0, 300), (8000, 0, 300)], [50.0]), "B": ([(8000, 60, 300), (0, 60, 300)], [50.0])},
        max_time_s=250.0,
    )
    pair = res.pairs[0]
    assert pair.min_early_m < 100.0
    assert any("A (route) and B (route) came within" in f for f in res.failures), res.failures


def test_tlog_reads_back_with_pymavlink(tmp_path):
    from pymavlink import mavutil

    s = flat_scenario()
    (tr,), _ = fly(s, {"A": ([(0, 0, 300), (3000, 0, 300)], [50.0])})
    path = tmp_path / "A.tlog"
    path.write_bytes(tlog_bytes(tr, home_alt_amsl_m=4000.0, n_mission_items=5))
    log = mavutil.mavlink_connection(str(path))
    seen: dict[str, list] = {}
    while (msg := log.recv_match()) is not None:
        seen.setdefault(msg.get_type(), []).append(msg)
    for kind in ("HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "MISSION_CURRENT", "GPS_RAW_INT"):
        assert kind in seen, kind
    hb = seen["HEARTBEAT"][0]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (1, 3, 10)
    assert all(m.get_srcSystem() == 1 for m in seen["GLOBAL_POSITION_INT"])
    pos = seen["GLOBAL_POSITION_INT"]
    t_ms = np.array([m.time_boot_ms for m in pos])
    k = np.searchsorted(tr.t_s, t_ms / 1000.0 - 1e-9)
    assert np.allclose([m.lat / 1e7 for m in pos], tr.lla[k, 0], atol=2e-7)
    assert np.allclose([m.lon / 1e7 for m in pos], tr.lla[k, 1], atol=2e-7)
    assert np.allclose([m.alt / 1000.0 for m in pos], tr.lla[k, 2], atol=0.01)
    assert 3.0 < len(pos) / tr.t_s[-1] < 5.0  # about 4 Hz


def test_same_seed_same_flight_with_turbulence():
    zone = WindZone(
        x_m=1500.0,
        y_m=0.0,
        z_m=300.0,
        radius_m=1000.0,
        wind_east_mps=3.0,
        wind_north_mps=5.0,
        wind_up_mps=0.0,
        turbulence_severity=4,
        taper_m=200.0,
    )
    s = dataclasses.replace(flat_scenario(), wind_zones=(zone,))
    legs = {"A": ([(0, 0, 300), (3000, 0, 300)], [50.0])}
    (a,), _ = fly(s, legs, seed=7)
    (b,), _ = fly(s, legs, seed=7)
    (c,), _ = fly(s, legs, seed=8)
    assert np.array_equal(a.xyz_m, b.xyz_m)
    assert not np.array_equal(a.xyz_m, c.xyz_m)


def test_unsupported_command_is_an_unflyable_mission():
    s = flat_scenario()
    m = make_mission(s.origin, [(0, 0, 300), (3000, 0, 300)], [50.0])
    bad = dataclasses.replace(m.items[3], command=21)  # NAV_LAND
    m = dataclasses.replace(m, items=(*m.items[:3], bad, *m.items[4:]))
    with pytest.raises(RouteError, match="command 21"):
        route_from_mission(m, s.origin, 50.0)


# ---------------------------------------------------------------- fly_plan_dir setup errors


def _plan_dir(tmp_path: Path) -> Path:
    d = tmp_path / "plan"
    d.mkdir()
    shutil.copyfile(REPO / PAPER, d / "scenario.toml")
    return d


def test_malformed_mission_file_is_a_one_line_flight_error(tmp_path):
    d = _plan_dir(tmp_path)
    (d / "UAV1.waypoints").write_text("QGC WPL 110\n0\t1\t0\t16\tnot-a-number\n")
    with pytest.raises(FlightError) as err:
        fly_plan_dir(d, progress=False)
    assert "UAV1.waypoints" in str(err.value) and "\n" not in str(err.value)


def test_missing_mission_file_unknown_aircraft_and_bad_wind_scale(tmp_path):
    d = _plan_dir(tmp_path)
    with pytest.raises(FlightError, match="no mission file for UAV1"):
        fly_plan_dir(d, progress=False)
    with pytest.raises(FlightError, match="no such JSBSim model"):
        fly_plan_dir(d, aircraft="no_such_plane", progress=False)
    for ws in (-1.0, math.nan, 100.0):
        with pytest.raises(FlightError, match="wind_scale"):
            fly_plan_dir(d, wind_scale=ws, progress=False)
    with pytest.raises(FlightError, match="no such plan folder"):
        fly_plan_dir(tmp_path / "nowhere", progress=False)


@pytest.mark.parametrize("lat_lon", [(34.0, 132.0), (-34.0, -88.0)])  # 3,700 km east; the antipode
def test_a_mission_for_another_place_is_refused_before_flying(tmp_path, lat_lon):
    from flightsim.errors import FlightError
    from flightsim.flight_inputs import read_uav_mission
    from planner.world.scenario import load_scenario

    root = Path(__file__).resolve().parents[2]
    scenario = load_scenario(root / "scenarios" / "plateau_3uav_paper.toml")
    lat, lon = lat_lon
    lines = [
        "QGC WPL 110",
        f"0\t1\t0\t16\t0\t0\t0\t0\t{scenario.origin.lat_deg:.8f}\t{scenario.origin.lon_deg:.8f}\t4000\t1",
        f"1\t0\t3\t16\t0\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t500\t1",
    ]
    (tmp_path / "UAV1.waypoints").write_text("\n".join(lines) + "\n")
    assert read_uav_mission(tmp_path, "UAV1").items[1].lat_deg == lat  # without the scenario: no check
    with pytest.raises(FlightError, match=r"UAV1\.waypoints: item 1: .* km outside the flight space of scenario\.toml"):
        read_uav_mission(tmp_path, "UAV1", scenario)
