"""The timed start's phase lock (flightsim.groundstation.release) on a kinematic aircraft circling its hold."""

import math

import numpy as np
import pytest

from flightsim.groundstation.release import HoldGeometry, ReleaseController, bearing_rad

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


@pytest.mark.parametrize("direction", [1, -1])
def test_a_phase_that_fits_only_with_a_shorter_settle_takes_the_lap_count_in_reach(direction):
    # The 96-UAV grid's G0201 and G0301 in small: 280 s to the gate in a 44-59 m/s band, 548 m of arc
    # to the gate. 3 laps need 41.6 m/s before the 90 s settle (below the band), 4 laps 63.1 m/s (above);
    # 3 laps are in reach at 45.7 m/s on average (a shorter settle), 4 laps are not (60.3 m/s). Closest
    # to nominal took 4 laps, flew the band's top from the start and was released about 6 s late.
    hold = _hold(direction)
    gate_time = 280.0
    rem_rad = 548.0 / R
    ctrl = ReleaseController(hold, gate_time, V, 44.0, 59.0)
    out = _fly(ctrl, math.pi - direction * rem_rad, gate_time + 2 * 2 * math.pi * R / V)
    assert out is not None, "never released"
    t, _, _ = out
    assert abs(ctrl.release_error_s) < 0.5
    assert abs(t - gate_time) < 1.5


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
    from flightsim.groundstation.keeper import ScheduleKeeper

    p = np.array([[0.0, 0.0], [1000.0, 0.0]])
    eta = np.array([0.0, 19.6])  # 980 m at 50 m/s: the target is reached 20 m before it
    k = ScheduleKeeper(p, eta, np.array([40.0]), 19.6, (30.0, 50.0), reached_before_m=np.array([0.0, 20.0]))
    assert k.schedule_time_s(1, 980.0, 0.0) == pytest.approx(19.6)
    assert k.schedule_time_s(1, 490.0, 0.0) == pytest.approx(9.8)
    plain = ScheduleKeeper(p, eta, np.array([40.0]), 19.6, (30.0, 50.0))
    assert plain.schedule_time_s(1, 980.0, 0.0) == pytest.approx(19.6 * 0.98)


def _fly_in_wind(
    ctrl: ReleaseController,
    wind: tuple[float, float],
    phase0_rad: float,
    t_end_s: float,
    lag_s: float = 5.0,
    dt: float = 0.1,
):
    """The circle flown over the ground in a steady wind: the TAS follows the command with a lag, the
    ground speed along the circle is the wind triangle's on the circle's track."""
    hold = ctrl.hold
    ang, v, v_cmd, t = phase0_rad, V, V, 0.0
    while t < t_end_s:
        x = hold.centre_xy_m[0] + R * math.sin(ang)
        y = hold.centre_xy_m[1] + R * math.cos(ang)
        track = ang + hold.direction * 0.5 * math.pi
        along = wind[0] * math.sin(track) + wind[1] * math.cos(track)
        cross = wind[0] * math.cos(track) - wind[1] * math.sin(track)
        gs = math.sqrt(v * v - cross * cross) + along
        cmd = ctrl.update(t, x, y, gs)
        if cmd.speed_tas_mps is not None:
            v_cmd = cmd.speed_tas_mps
        if cmd.release:
            return t + ctrl.remaining_arc_rad(x, y) * R / gs  # when it reaches the gate
        v += (v_cmd - v) * dt / lag_s
        ang += hold.direction * gs * dt / R
        t += dt
    return None


@pytest.mark.parametrize("wind", [(0.0, 12.0), (12.0, 0.0), (-8.0, -8.0)])
@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("phase_deg", [0.0, 130.0, 250.0])
def test_in_wind_the_lock_times_the_gate_with_the_ground_speed(wind, direction, phase_deg):
    """A 12 m/s wind: a lap at TAS V takes longer than 2 pi r / V. Told the wind, the lock reaches the gate
    on time, whatever the wind's direction against the gate."""
    lap_s = 2 * math.pi * R / V
    gate_time = 3.5 * lap_s
    told = HoldGeometry((1000.0, 2000.0), R, direction, (1000.0, 2000.0 - R), wind)
    at_gate = _fly_in_wind(
        ReleaseController(told, gate_time, V, 40.0, 60.0), wind, math.radians(phase_deg), gate_time + 2 * lap_s
    )
    assert at_gate is not None and abs(at_gate - gate_time) < 0.1


@pytest.mark.parametrize("direction", [1, -1])
def test_taking_the_tas_for_the_ground_speed_is_late_in_a_crosswind_at_the_gate(direction):
    """crosswind_75km's case: a 12 m/s wind across the gate's heading (from the gate towards the centre).
    Without the wind the lock's speeds are short of the lap time and it reaches the gate late (this
    kinematic hold: 3.8 s; JSBSim on crosswind_75km: 2.0-3.5 s)."""
    lap_s = 2 * math.pi * R / V
    gate_time = 3.5 * lap_s
    blind = _fly_in_wind(
        ReleaseController(_hold(direction), gate_time, V, 40.0, 60.0), (0.0, 12.0), 0.0, gate_time + 2 * lap_s
    )
    assert blind is not None and blind - gate_time > 3.0


def test_a_calm_hold_wind_is_the_still_air_lock_bit_for_bit():
    a = ReleaseController(_hold(1), 500.0, V, 40.0, 60.0)
    b = ReleaseController(HoldGeometry((1000.0, 2000.0), R, 1, (1000.0, 2000.0 - R), (0.0, 0.0)), 500.0, V, 40.0, 60.0)
    for t in np.arange(0.0, 60.0, 0.5):
        ang = 0.3 + V * t / R
        x, y = 1000.0 + R * math.sin(ang), 2000.0 + R * math.cos(ang)
        assert a.update(t, x, y, V) == b.update(t, x, y, V)


@pytest.mark.parametrize("direction", [1, -1])
def test_along_the_circle_only_when_flying_it_in_the_holds_direction(direction):
    """Established on the hold means near the circle *and* on its course: ArduPlane's takeoff in SITL
    crossed UAV1's circle straight out of the climb and was taken for captured, so the next UAV launched
    into its 1.8 km overshoot (194 m apart). A clockwise hold's north point is flown eastwards."""
    from flightsim.groundstation.release import ESTABLISHED_BAND, along_hold_circle

    g = _hold(direction)
    cx, cy = g.centre_xy_m
    east = V * direction  # the along-circle velocity at the north point
    assert along_hold_circle(g, cx, cy + R, east, 0.0)
    assert along_hold_circle(g, cx, cy + R * (1 + 0.9 * ESTABLISHED_BAND), east, 0.2 * V)  # near, 11 deg off
    assert not along_hold_circle(g, cx, cy + R, -east, 0.0)  # the wrong way round
    assert not along_hold_circle(g, cx, cy + R, 0.0, V)  # crossing the circle outwards (the climb-out)
    assert not along_hold_circle(g, cx, cy + R, 0.0, -V)  # crossing it inwards
    assert not along_hold_circle(g, cx, cy + R * (1 + 1.1 * ESTABLISHED_BAND), east, 0.0)  # too far out
    assert not along_hold_circle(g, cx, cy + R, 0.5, 0.0)  # standing still
    assert not along_hold_circle(g, cx, cy, east, 0.0)  # at the centre
