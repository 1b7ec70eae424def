"""The ArduPlane rules the JSBSim autopilot flies by: waypoint completion, the EAS -> TAS demand and its
rate limit, L1 signs, and what they do in flight."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightsim.l1 import L1Controller
from flightsim.speed_demand import SpeedDemand
from flightsim.switching import default_acceptance_m, waypoint_complete
from planner.world.atmosphere import eas2tas
from tests.flightsim.helpers import flat_scenario
from tests.flightsim.test_flight import fly


def test_waypoint_completes_inside_its_acceptance_radius_or_past_its_finish_line():
    prev, wp = (0.0, 0.0), (1000.0, 0.0)
    # 40 m short of the waypoint on the track: inside a 50 m radius, outside a 30 m one.
    assert waypoint_complete(prev, wp, 960.0, 0.0, 50.0) == "reached"
    assert waypoint_complete(prev, wp, 960.0, 0.0, 30.0) is None
    # 200 m aside: never within the radius, but past the perpendicular line through the waypoint.
    assert waypoint_complete(prev, wp, 999.0, 200.0, 30.0) is None
    assert waypoint_complete(prev, wp, 1000.5, 200.0, 30.0) == "passed"
    # param2 = 0: min(WP_RADIUS · eas2tas², L1) scaled by the turn (ArduPlane turn_distance).
    assert default_acceptance_m(90.0, 1.25, 500.0, 90.0) == pytest.approx(90.0 * 1.25**2)
    assert default_acceptance_m(90.0, 1.25, 100.0, 120.0) == pytest.approx(100.0)
    assert default_acceptance_m(90.0, 1.0, 500.0, 30.0) == pytest.approx(30.0)


def test_eas_command_becomes_tas_at_the_current_altitude_and_ramps_like_tecs():
    sd = SpeedDemand(clmb_max_mps=15.0, sink_min_mps=10.0, dt_s=0.05)
    for alt in (4300.0, 5300.0):
        assert sd.target_tas_mps(43.0, alt) == pytest.approx(43.0 * float(eas2tas(alt)))
    assert sd.target_tas_mps(43.0, 5300.0) > sd.target_tas_mps(43.0, 4300.0) + 2.0
    sd.update(40.0, 4500.0, 50.0)  # starts on the demand
    tas = sd.update(48.0, 4500.0, 50.0)  # a step up of 10 m/s TAS: limited to 0.5 · 15 g / TAS
    assert sd.rate_mps2 == pytest.approx(0.5 * 15.0 * 9.80665 / 50.0)
    assert tas < 50.3
    sd2 = SpeedDemand(15.0, 10.0, 0.05)
    sd2.update(48.0, 4500.0, 60.0)
    sd2.update(40.0, 4500.0, 60.0)
    assert sd2.rate_mps2 == pytest.approx(-0.9 * 10.0 * 9.80665 / 60.0)


def test_l1_turns_towards_the_track_and_around_the_loiter_in_its_direction():
    l1 = L1Controller(17.0, 0.75, 0.0, 0.05)
    # Flying north, 50 m west of a northbound track: turn right (positive).
    assert l1.waypoint((0.0, 0.0), (0.0, 5000.0), -50.0, 1000.0, 0.0, 50.0, 0.0) > 0
    assert l1.waypoint((0.0, 0.0), (0.0, 5000.0), 50.0, 1000.0, 0.0, 50.0, 0.0) < 0
    # On a 600 m circle, north of its centre, heading east: clockwise is a right turn of about V²/R.
    acc = l1.loiter((0.0, 0.0), 600.0, 1, 0.0, 600.0, 50.0, 0.0, math.pi / 2)
    assert acc == pytest.approx(50.0**2 / 600.0, rel=1e-6)
    assert l1.loiter((0.0, 0.0), 600.0, -1, 0.0, 600.0, -50.0, 0.0, -math.pi / 2) == pytest.approx(-acc)


def test_flown_tas_is_the_eas_item_times_eas2tas_at_two_altitudes():
    s = flat_scenario()
    base = s.origin.base_altitude_msl_m
    eas = 44.0  # the same DO_CHANGE_SPEED at both altitudes
    medians = []
    for z in (300.0, 1300.0):
        k = float(eas2tas(base + z))
        (tr,), _ = fly(s, {"A": ([(0, 0, z), (5000, 0, z)], [eas * k])}, max_time_s=120.0)
        late = (tr.t_s > 30) & (tr.t_s < 80)
        medians.append(float(np.median(tr.tas_mps[late])))
        assert medians[-1] == pytest.approx(eas * k, abs=0.3)
    assert medians[1] - medians[0] > 2.0  # 1 km higher: about 6 % more TAS for the same EAS


def test_a_waypoint_passed_wide_completes_at_its_finish_line_in_flight():
    s = flat_scenario()
    # A 1 m acceptance radius: L1 holds the track to a metre or so, so the waypoint completes where the
    # aircraft crosses the line through it perpendicular to the leg (x = 3000), not inside the radius.
    from flightsim.route import route_from_mission
    from flightsim.simulate import UavSetup, simulate
    from flightsim.wind import WindField
    from tests.flightsim.helpers import make_mission

    pts = [
        (0, 0, 300),
        (3000, 0, 300),
        (3000 - 3000 * math.cos(math.radians(80)), 3000 * math.sin(math.radians(80)), 300),
    ]
    m = make_mission(s.origin, pts, [55.0, 55.0], radius_m=1.0)
    route = route_from_mission(m, s.origin, 45.0)
    (tr,) = simulate(
        [UavSetup("A", 1, "cmpio_uav", s.profiles[0], route, 1)],
        s,
        WindField.from_scenario(s),
        200.0,
        loiter_check_s=0.0,
    )
    t_done = tr.reached_s[route.waypoints[0].seq]
    k = int(np.searchsorted(tr.t_s, t_done))
    assert tr.xyz_m[k, 0] == pytest.approx(3000.0, abs=3.0)  # on the finish line x = 3000
    assert tr.xyz_m[k - 1, 0] < 3000.0
    assert tr.reached_target
