"""The rate-limited altitude profile: legs steeper than the aircraft's climb or sink rate, the catch-up
after them, ArduPlane's rebuilt slope above a climbing leg, and what that does to the timing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.timing import fly_by_path
from mission.vertical_profile import ClimbLimits, flown_profile, rate_limited_legs

V = 50.0
LIMITS = ClimbLimits(10.0, 5.0)
UP = math.tan(math.asin(10.0 / V))  # steepest flown climb grade at 50 m/s
DOWN = math.tan(math.asin(5.0 / V))


def _route(*zs: float, leg_m: float = 2000.0) -> np.ndarray:
    return np.array([[k * leg_m, 0.0, z] for k, z in enumerate(zs)])


def test_gentle_legs_are_flown_as_planned() -> None:
    p = _route(0.0, 100.0, 50.0, 50.0)  # 2.9 deg up, 1.4 deg down: inside both limits
    prof = flown_profile(p, V, LIMITS)
    assert np.allclose(prof.flown_z_m, p[:, 2])
    assert np.allclose(prof.slope, np.sqrt(1.0 + (np.diff(p[:, 2]) / 2000.0) ** 2))
    assert rate_limited_legs(p, V, LIMITS) == []


def test_a_too_steep_climb_is_flown_at_the_limit_and_caught_up_on_the_next_leg() -> None:
    p = _route(0.0, 800.0, 800.0)  # 21.8 deg up, then level
    prof = flown_profile(p, V, LIMITS)
    low = 2000.0 * UP
    assert prof.flown_z_m[1] == pytest.approx(low)  # 800 m wanted, 408 m flown
    assert prof.slope[0] == pytest.approx(math.sqrt(1.0 + UP**2))
    # Level leg: climbs at the limit until it meets 800 m, then level.
    s = (800.0 - low) / UP
    assert prof.flown_z_m[2] == pytest.approx(800.0)
    assert prof.slope[1] == pytest.approx((s * math.sqrt(1.0 + UP**2) + (2000.0 - s)) / 2000.0)
    (line,) = rate_limited_legs(p, V, LIMITS)
    assert "leg 0" in line and "21.8 deg" in line and "392 m below waypoint 1" in line


def test_a_too_steep_dive_is_flown_at_the_sink_limit() -> None:
    p = _route(800.0, 400.0, 0.0)  # 11.3 deg down twice: the aircraft falls further behind
    prof = flown_profile(p, V, LIMITS)
    assert prof.flown_z_m[1] == pytest.approx(800.0 - 2000.0 * DOWN)
    assert prof.flown_z_m[2] == pytest.approx(800.0 - 4000.0 * DOWN)
    assert np.allclose(prof.slope, math.sqrt(1.0 + DOWN**2))


def test_above_a_climbing_leg_the_slope_is_rebuilt_to_the_next_waypoint() -> None:
    # After a limited dive the aircraft is 199 m above waypoint 1; the next leg climbs 300 m. ArduPlane
    # does not descend to the old slope: it climbs straight from where it is to waypoint 2.
    p = _route(800.0, 400.0, 700.0)
    prof = flown_profile(p, V, LIMITS)
    z1 = 800.0 - 2000.0 * DOWN
    assert prof.flown_z_m[1] == pytest.approx(z1)
    assert prof.flown_z_m[2] == pytest.approx(700.0)
    assert prof.slope[1] == pytest.approx(math.sqrt(1.0 + ((700.0 - z1) / 2000.0) ** 2))


def test_timing_follows_the_flown_profile() -> None:
    p = _route(0.0, 800.0, 800.0, 800.0)
    planned = fly_by_path(p, np.array([V]), 30.0, 20.0)
    limited = fly_by_path(p, np.array([V]), 30.0, 20.0, climb_limits=LIMITS)
    loose = fly_by_path(p, np.array([V]), 30.0, 20.0, climb_limits=ClimbLimits(1e3, 1e3))
    prof = flown_profile(p, V, LIMITS)
    # Straight legs at 50 m/s TAS: time = horizontal length x flown slope / V.
    expected = (float((prof.slope * 2000.0).sum()) - 20.0) / V
    assert limited.arrival_s == pytest.approx(expected, rel=1e-9)
    assert limited.arrival_s < planned.arrival_s - 1.0  # the shallower climb is faster over the ground
    assert loose.arrival_s == pytest.approx(planned.arrival_s, rel=1e-12)
    assert limited.polyline_length_m == planned.polyline_length_m


@settings(max_examples=200, deadline=None)
@given(
    zs=st.lists(st.floats(0.0, 1500.0), min_size=2, max_size=8),
    climb=st.floats(0.5, 30.0),
    sink=st.floats(0.5, 30.0),
    v=st.floats(20.0, 80.0),
)
def test_the_flown_profile_never_exceeds_the_limits(zs: list[float], climb: float, sink: float, v: float) -> None:
    p = _route(*zs, leg_m=1000.0)
    prof = flown_profile(p, v, ClimbLimits(climb, sink))
    dz = np.diff(prof.flown_z_m)
    up = math.tan(math.asin(min(climb / v, 1.0))) if climb < v else math.inf
    down = math.tan(math.asin(min(sink / v, 1.0))) if sink < v else math.inf
    assert np.all(dz <= 1000.0 * up + 1e-6)
    assert np.all(-dz <= 1000.0 * down + 1e-6)
    assert np.all(prof.slope >= 1.0 - 1e-12)
    # Between the lowest and highest planned altitude: the follower never overshoots the plan.
    assert prof.flown_z_m.min() >= min(zs) - 1e-6 and prof.flown_z_m.max() <= max(zs) + 1e-6
