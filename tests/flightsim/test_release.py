"""The timed start's phase lock (flightsim.release) on a kinematic aircraft circling its hold."""

import math

import numpy as np
import pytest

from flightsim.release import HoldGeometry, ReleaseController, bearing_rad

R = 650.0
V = 54.5


def _hold(direction: int) -> HoldGeometry:
    # gate due south of the centre: a clockwise aircraft there heads west, counter-clockwise east
    return HoldGeometry((1000.0, 2000.0), R, direction, (1000.0, 2000.0 - R))


def _fly(ctrl: ReleaseController, phase0_rad: float, t_end_s: float, lag_s: float = 5.0, dt: float = 0.1):
    """A point on the circle whose speed follows the command with a first-order lag (like TECS)."""
    hold = ctrl.hold
    ang = phase0_rad  # bearing from the centre
    v, v_cmd = V, V
    t = 0.0
    while t < t_end_s:
        x = hold.centre_xy_m[0] + R * math.sin(ang)
        y = hold.centre_xy_m[1] + R * math.cos(ang)
        cmd = ctrl.update(t, x, y, v)
        if cmd.speed_tas_mps is not None:
            v_cmd = cmd.speed_tas_mps
        if cmd.release:
            return t, x, y
        v += (v_cmd - v) * dt / lag_s
        ang += hold.direction * v * dt / R
        t += dt
    return None


@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("phase_deg", [0.0, 37.0, 90.0, 181.0, 270.0, 359.0])
def test_release_at_the_gate_on_time_from_any_phase(direction, phase_deg):
    hold = _hold(direction)
    lap_s = 2 * math.pi * R / V
    gate_time = 3.5 * lap_s
    ctrl = ReleaseController(hold, gate_time, V, 40.0, 60.0)
    out = _fly(ctrl, math.radians(phase_deg), gate_time + 2 * lap_s)
    assert out is not None, "never released"
    t, x, y = out
    # released within one update interval of the gate, and the gate was reached on time
    assert math.dist((x, y), hold.gate_xy_m) <= 1.0 * 60.0 + 1e-6
    assert abs(ctrl.release_error_s) < 0.5
    assert abs(t - gate_time) < 1.5


def test_not_enough_time_releases_late_at_the_first_gate_passage():
    hold = _hold(1)
    ctrl = ReleaseController(hold, 5.0, V, 40.0, 60.0)  # 5 s: cannot reach a gate half a lap away
    out = _fly(ctrl, math.radians(0.0), 300.0)
    assert out is not None
    assert ctrl.release_error_s > 20.0  # honest: it says how late the gate was reached


def test_off_the_circle_no_phase_control():
    hold = _hold(1)
    ctrl = ReleaseController(hold, 300.0, V, 40.0, 60.0)
    cmd = ctrl.update(0.0, 1000.0 + 3 * R, 2000.0, V)
    assert cmd.speed_tas_mps is None and not cmd.release
    assert ctrl.laps_left is None


def test_bearing_is_clockwise_from_north():
    c = (0.0, 0.0)
    assert bearing_rad(c, 0.0, 1.0) == pytest.approx(0.0)
    assert bearing_rad(c, 1.0, 0.0) == pytest.approx(math.pi / 2)
    assert bearing_rad(c, -1.0, 0.0) == pytest.approx(3 * math.pi / 2)
    assert np.isfinite(bearing_rad(c, 0.0, -1.0))


def test_position_noise_at_the_gate_counts_one_pass():
    hold = _hold(1)
    ctrl = ReleaseController(hold, 400.0, V, 40.0, 60.0)
    gate_b = bearing_rad(hold.centre_xy_m, *hold.gate_xy_m)
    cx, cy = hold.centre_xy_m
    ctrl.update(0.0, cx + R * math.sin(gate_b - 1.0), cy + R * math.cos(gate_b - 1.0), V)
    laps = ctrl.laps_left
    # jitter back and forth across the gate bearing
    for k, d in enumerate([-0.02, 0.02, -0.01, 0.03, -0.02, 0.04]):
        b = gate_b + d
        ctrl.update(1.0 + k, cx + R * math.sin(b), cy + R * math.cos(b), V)
    assert ctrl.laps_left == laps - 1


def test_schedule_keeper_counts_a_waypoint_reached_where_the_schedule_does():
    from flightsim.schedule_keeper import ScheduleKeeper

    p = np.array([[0.0, 0.0], [1000.0, 0.0]])
    eta = np.array([0.0, 19.6])  # 980 m at 50 m/s: the target is reached 20 m before it
    k = ScheduleKeeper(p, eta, np.array([40.0]), 19.6, (30.0, 50.0), reached_before_m=np.array([0.0, 20.0]))
    assert k.schedule_time_s(1, 980.0, 0.0) == pytest.approx(19.6)
    assert k.schedule_time_s(1, 490.0, 0.0) == pytest.approx(9.8)
    plain = ScheduleKeeper(p, eta, np.array([40.0]), 19.6, (30.0, 50.0))
    assert plain.schedule_time_s(1, 980.0, 0.0) == pytest.approx(19.6 * 0.98)
