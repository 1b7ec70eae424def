"""Pure rules of the ground station: the separation monitor's prediction, the vehicles' GPS clock, and
the mission items as ArduPlane stores them (what a read-back is compared with)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightsim.groundstation.clock import VehicleClock, skews_s
from flightsim.groundstation.monitor import Fix, ahead, nearest, pair_states
from flightsim.groundstation.preflight import ardupilot_stored
from mission.items import MissionItem


def test_head_on_pair_is_predicted_to_pass_at_its_lateral_offset():
    # A flies east from (0, 0), B west from (3000, 200), both 50 m/s: they pass 200 m apart in 30 s
    fixes = {
        "A": Fix(100.0, (0.0, 0.0, 500.0), (50.0, 0.0, 0.0)),
        "B": Fix(100.0, (3000.0, 200.0, 500.0), (-50.0, 0.0, 0.0)),
    }
    now, (p,) = pair_states(fixes, horizon_s=60.0)
    assert now == 100.0 and p.distance_m == pytest.approx(math.hypot(3000, 200))
    assert p.closest_m == pytest.approx(200.0) and p.in_s == pytest.approx(30.0)
    assert nearest([p], "B") == ("A", pytest.approx(p.distance_m))


def test_fixes_of_different_instants_are_brought_to_the_common_one():
    # B's last fix is 2 s newer: the pair is compared at A's instant, B moved back along its velocity
    fixes = {"A": Fix(10.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), "B": Fix(12.0, (100.0, 0.0, 0.0), (10.0, 0.0, 0.0))}
    _, (p,) = pair_states(fixes, horizon_s=0.0)
    assert p.distance_m == pytest.approx(80.0)


def test_a_circling_vehicle_is_predicted_on_its_circle():
    # 50 m/s on a 700 m circle clockwise, now due west of the centre heading north
    r, v = 700.0, 50.0
    fix = Fix(0.0, (-r, 0.0, 0.0), (0.0, v, 0.0), turn_radps=v / r)
    pts = ahead(fix, np.arange(0.0, 120.0, 5.0))
    assert np.allclose(np.hypot(pts[:, 0], pts[:, 1]), r, atol=1e-6)
    quarter = ahead(fix, np.array([0.5 * math.pi * r / v]))[0]
    assert quarter[:2] == pytest.approx([0.0, r], abs=1e-6)  # a quarter lap later: due north


def test_every_message_goes_on_the_vehicles_gps_utc():
    c = VehicleClock()
    assert c.utc(5_000) is None  # no SYSTEM_TIME yet
    c.system_time(0, 4_000)  # no GPS time yet: reported as 0
    assert not c.valid
    c.system_time(1_767_225_700_000_000, 100_000, wall_s=10.0)
    assert c.utc(101_500) == pytest.approx(1_767_225_701.5)
    c.system_time(1_767_225_710_000_000, 110_000, wall_s=12.0)  # 10 s of its clock in 2 s of wall: SITL at 5x
    assert c.rate() == pytest.approx(5.0)
    other = VehicleClock()
    other.system_time(1_767_225_707_000_000, 1_000, wall_s=12.0)
    s = skews_s({"A": c, "B": other}, wall_s=12.0)
    assert s["A"] - s["B"] == pytest.approx(3.0)


def test_items_as_ardupilot_stores_them():
    wp = MissionItem(6, 0, 3, 16, 0.0, 36.54, 0.0, 0.0, 34.01765140, 92.02186032, 493.480311, 1)
    assert ardupilot_stored(wp) == (3, 16, 0.0, 36.0, 0.0, 0.0, 340176514, 920218603, 49348)
    hold = MissionItem(3, 0, 3, 17, 0.0, 0.0, -448.6, 0.0, 33.99511769, 91.98308102, 360.402111, 1)
    assert ardupilot_stored(hold)[2:6] == (0.0, 0.0, -448.0, 0.0)
    speed = MissionItem(2, 0, 2, 178, 0.0, 42.68, -1.0, 0.0, 0.0, 0.0, 0.0, 1)
    stored = ardupilot_stored(speed)
    assert stored[0] == 0 and stored[6:] == (0, 0, 0)  # no location: frame and position read back as 0
    assert stored[3] == pytest.approx(42.68, abs=1e-5) and stored[4] == -1.0


def test_a_vehicle_on_its_route_is_predicted_along_its_plan():
    # A and B head for the same point, but their plans turn them apart 500 m before it: straight lines
    # predict a collision, the plans predict the 1000 m they keep
    eta = np.array([0.0, 40.0, 80.0])
    a_plan = (eta, np.array([[-2500.0, 0.0], [-500.0, 0.0], [-500.0, 2000.0]]))
    b_plan = (eta, np.array([[2500.0, 0.0], [500.0, 0.0], [500.0, 2000.0]]))
    a = Fix(0.0, (-2500.0, 0.0, 0.0), (50.0, 0.0, 0.0))
    b = Fix(0.0, (2500.0, 0.0, 0.0), (-50.0, 0.0, 0.0))
    _, (straight,) = pair_states({"A": a, "B": b}, horizon_s=60.0)
    assert straight.closest_m == pytest.approx(0.0, abs=1e-6)
    from dataclasses import replace

    planned = {"A": replace(a, plan=a_plan, tau_s=0.0), "B": replace(b, plan=b_plan, tau_s=0.0)}
    _, (p,) = pair_states(planned, horizon_s=60.0)
    assert p.closest_m == pytest.approx(1000.0)
    # 5 m north of its plan: the offset is carried along
    off = {"A": replace(a, xyz_m=(-2500.0, 5.0, 0.0), plan=a_plan, tau_s=0.0), "B": planned["B"]}
    assert pair_states(off, horizon_s=60.0)[1][0].closest_m == pytest.approx(math.hypot(1000.0, 5.0))
