"""The ground station's wind server for SITL: a vehicle's place -> its SIM_WIND_* (layered forecast,
inside and outside a zone, the --sitl-wind truth), when a change is sent, and the SITL hooks that send
wind and answer terrain from the moment the links are open."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from flightsim.ardupilot.wind_server import (
    MIN_INTERVAL_S,
    REFRESH_S,
    WindServer,
    dryden_sigma_mps,
    flight_field,
    flight_truth,
    sitl_wind,
    wind_at,
)
from planner.world.scenario import load_scenario
from planner.world.wind import wind_vector_mps

ROOT = Path(__file__).resolve().parents[2]
BASE_M = 4000.0


def scenario(name: str):
    return load_scenario(ROOT / "scenarios" / f"{name}.toml")


def test_layered_forecast_is_interpolated_in_altitude_between_the_layers():
    s = scenario("layered_plateau")
    field = flight_field(s, None, 4500.0)
    # 4300 m MSL, half way between 4000 m (3 m/s from 240) and 4600 m (9 m/s from 255); no zone there
    vec, turb = wind_at(field, BASE_M, (1000.0, 1000.0, 300.0))
    want = 0.5 * (wind_vector_mps(240.0, 3.0) + wind_vector_mps(255.0, 9.0))
    assert np.allclose(vec[:2], want, atol=1e-9) and vec[2] == 0.0
    assert turb == 0.0  # no background turbulence in the nominal flight
    p = sitl_wind(vec, turb).params()
    assert p["SIM_WIND_SPD"] == pytest.approx(float(np.hypot(*want)), abs=0.01)
    assert p["SIM_WIND_DIR"] == pytest.approx(math.degrees(math.atan2(-want[0], -want[1])) % 360, abs=0.1)
    # above the top layer the top layer's wind, below the lowest the lowest's
    top, _ = wind_at(field, BASE_M, (1000.0, 1000.0, 1500.0))
    assert np.allclose(top[:2], wind_vector_mps(270.0, 15.0))
    low, _ = wind_at(field, BASE_M, (1000.0, 1000.0, -100.0))
    assert np.allclose(low[:2], wind_vector_mps(240.0, 3.0))


def test_a_zone_adds_its_wind_and_turbulence_only_inside_it():
    s = scenario("converging_5uav")  # calm forecast; zone at (11100, 10000, 600), R 450, 12 m/s north
    field = flight_field(s, None, 4600.0)
    z = s.wind_zones[0]
    centre, _ = wind_at(field, BASE_M, (z.x_m, z.y_m, z.z_m))
    assert np.allclose(centre, [0.0, 12.0, 0.0])
    p = sitl_wind(*wind_at(field, BASE_M, (z.x_m, z.y_m, z.z_m))).params()
    assert p["SIM_WIND_SPD"] == 12.0 and p["SIM_WIND_DIR"] == 180.0  # blows towards north: from the south
    assert p["SIM_WIND_TURB"] == pytest.approx(dryden_sigma_mps(3, 4600.0), abs=0.01) and p["SIM_WIND_TURB"] > 1.0
    outside = wind_at(field, BASE_M, (z.x_m + z.radius_m + 1.0, z.y_m, z.z_m))
    assert np.allclose(outside[0], 0.0) and outside[1] == 0.0
    # in the taper: a part of the zone's wind, its full turbulence
    mid_taper, turb = wind_at(field, BASE_M, (z.x_m + z.radius_m - z.taper_m / 2, z.y_m, z.z_m))
    assert mid_taper[1] == pytest.approx(6.0) and turb == pytest.approx(p["SIM_WIND_TURB"], abs=0.01)


def test_dryden_sigma_follows_the_milspec_table():
    assert dryden_sigma_mps(0, 4500.0) == 0.0
    assert dryden_sigma_mps(3, 15000 * 0.3048) == pytest.approx(4.6 * 0.3048)
    assert dryden_sigma_mps(2, 15000 * 0.3048) == 0.0  # severity 2 is nothing at 15 000 ft
    assert dryden_sigma_mps(4, 4600.0) > dryden_sigma_mps(3, 4600.0) > 0.0


def test_the_direction_is_sent_unwrapped_and_kept_in_a_calm():
    from_10 = wind_vector_mps(10.0, 5.0)
    w = sitl_wind(np.array([*from_10, 0.0]), 0.0, near_deg=350.0)
    assert w.from_deg == pytest.approx(370.0)  # not 10: SITL's low-pass would sweep through 180
    calm = sitl_wind(np.zeros(3), 0.0, near_deg=123.0)
    assert calm.from_deg == 123.0 and calm.speed_mps == 0.0
    up = sitl_wind(np.array([3.0, 0.0, 3.0]), 0.0)
    assert up.dir_z_deg == pytest.approx(45.0) and up.speed_mps == pytest.approx(math.sqrt(18.0))


def test_a_change_is_sent_when_it_is_big_enough_or_after_the_refresh():
    s = scenario("layered_plateau")
    server = WindServer(flight_field(s, None, 4500.0), BASE_M)
    first = server.update("UAV1", 100.0, (1000.0, 1000.0, 300.0))
    assert set(first) == {"SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_DIR_Z", "SIM_WIND_TURB"}
    assert server.update("UAV1", 101.0, (1000.0, 1000.0, 300.0)) == {}  # same place: nothing
    # a climb of 100 m changes the wind by ~1 m/s: sent, but not sooner than the minimum interval
    assert server.update("UAV1", 100.0 + MIN_INTERVAL_S / 2, (1000.0, 1000.0, 400.0)) == {}
    sent = server.update("UAV1", 100.0 + MIN_INTERVAL_S, (1000.0, 1000.0, 400.0))
    assert "SIM_WIND_SPD" in sent and "SIM_WIND_TURB" not in sent  # only what changed
    # 5 m higher: ~0.05 m/s, below the step: held back until the refresh, then sent
    t = 100.0 + MIN_INTERVAL_S
    assert server.update("UAV1", t + 1.0, (1000.0, 1000.0, 405.0)) == {}
    late = server.update("UAV1", t + REFRESH_S + 0.01, (1000.0, 1000.0, 405.0))
    assert late and late["SIM_WIND_SPD"] != sent["SIM_WIND_SPD"]
    # every vehicle is its own: a second one gets its whole wind at once
    assert len(server.update("UAV2", 100.0, (1000.0, 1000.0, 300.0))) == 4
    assert server.initial((1000.0, 1000.0, 300.0))["SIM_WIND_T"] == 1


def test_the_sitl_wind_truth_shifts_the_forecast():
    steady = scenario("headwind_69n")
    fc = flight_truth(steady, (7.0, 100.0), 1000.0)
    assert not fc.layers and fc.speed_mps == 7.0 and fc.from_deg == 100.0
    layered = scenario("layered_plateau")
    fc = flight_truth(layered, (4.0, 200.0), 4500.0)
    assert np.allclose(fc.vector_mps(4500.0), wind_vector_mps(200.0, 4.0))
    # the shape is kept: the difference between two layers is the forecast's
    orig = layered.wind
    assert np.allclose(fc.vector_mps(5200.0) - fc.vector_mps(4000.0), orig.vector_mps(5200.0) - orig.vector_mps(4000.0))
    assert flight_truth(layered, None, 4500.0) is layered.wind


class _Link:
    def __init__(self):
        self.params: list[tuple[str, float]] = []
        self.sent: list = []
        self.observers: list = []
        from pymavlink.dialects.v20 import common

        self.m = SimpleNamespace(mav=common.MAVLink(None))

    def send_param(self, name, value):
        self.params.append((name, float(value)))

    def _send(self, msg):
        self.sent.append(msg)


def test_the_hooks_send_each_vehicle_its_wind_where_it_flies():
    from flightsim.ardupilot.worker import SitlHooks
    from flightsim.groundstation.monitor import Fix

    s = scenario("converging_5uav")
    z = s.wind_zones[0]
    server = WindServer(flight_field(s, None, 4600.0), BASE_M)
    hooks = SitlHooks({"speedup": 8, "release_speedup": 1}, {}, None, server, s.origin)
    v = SimpleNamespace(name="C5", link=_Link(), controller=None, t0=None, failure=None, utc_s=10.0, events=[])
    v.fix = Fix(10.0, (z.x_m + 2000.0, z.y_m, z.z_m), (0.0, 50.0, 0.0), 0.0)
    hooks.position(v)
    assert dict(v.link.params)["SIM_WIND_SPD"] == 0.0  # outside: the calm forecast
    v.utc_s = 11.0
    v.fix = Fix(11.0, (z.x_m, z.y_m, z.z_m), (0.0, 50.0, 0.0), 0.0)
    hooks.position(v)
    got = dict(v.link.params[4:])
    assert got["SIM_WIND_SPD"] == 12.0 and got["SIM_WIND_DIR"] == 180.0 and got["SIM_WIND_TURB"] > 1.0


def test_terrain_is_answered_as_soon_as_the_links_are_open():
    """Before the operation loop runs (pre-flight): a vehicle asks again only 2 s of its time after
    its last request, so an unanswered one delays its terrain database."""
    from flightsim.ardupilot.terrain_server import TerrainTable
    from flightsim.ardupilot.worker import SitlHooks

    s = scenario("converging_5uav")
    table = TerrainTable(-5000.0, -5000.0, 100.0, np.full((300, 300), 4100.0))
    hooks = SitlHooks({"speedup": 8}, {}, table, None, s.origin)
    link = _Link()
    hooks.links_opened({"C1": link})
    req = SimpleNamespace(
        get_type=lambda: "TERRAIN_REQUEST", lat=340000000, lon=920000000, grid_spacing=100, mask=0b101
    )
    for ob in link.observers:
        ob(req, 0.0)
    assert [m.gridbit for m in link.sent] == [0, 2]
    assert all(list(m.data) == [4100] * 16 for m in link.sent)
    assert hooks.grids_sent == {"C1": 2}
