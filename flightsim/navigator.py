"""The mission logic of the JSBSim autopilot: which item is flown, the lateral acceleration, height and
EAS it asks for, as ArduPlane's AUTO mode does with cmpio's mission layout.

Phases:
- **hold** (hold layout only): ArduPlane's L1 loiter around the hold centre (AP_L1_Control
  `update_loiter`, radius written · eas2tas²) at the hold altitude, at the hold EAS; the ground-station
  phase lock (`flightsim.groundstation.release.ReleaseController`, the same object the SITL engine runs) sends
  airspeed commands, as EAS rounded to 0.01 m/s inside the hold's speed band like the SITL worker's
  DO_CHANGE_SPEED, and finally says release. Release = MISSION_SET_CURRENT to the release item: its
  DO_CHANGE_SPEED runs at once and the aircraft flies from where it is to S (prev = its position,
  ArduPlane `set_next_WP` after a jump).
- **route**: NAV_WAYPOINTs in order. Each completes by ArduPlane's rule (flightsim/switching.py);
  the DO_CHANGE_SPEED items after it run at that instant (the EAS of the next leg), and the next leg
  is tracked from the completed waypoint to the next one with L1 `update_waypoint`. The height demand
  moves linearly with the along-track proportion from the previous waypoint's altitude to the next
  one's (ArduPlane `set_target_altitude_proportion`), with the leg's grade as climb-rate feed-forward.
- **loiter**: the end loiter (L1 loiter, direction from the sign of param3) at its altitude.

Failures (a sentence in `failure`): never released from the hold, a leg that takes far longer than
planned, the target completed without an arrival soon after (see flightsim/arrival.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from flightsim.arrival import ArrivalDetector
from flightsim.groundstation.release import HoldGeometry, ReleaseController
from flightsim.l1 import L1Controller
from flightsim.route import Route
from flightsim.switching import default_acceptance_m, turn_deg
from flightsim.vehicle_params import VehicleParams

ARDUPLANE_MAX_ACCEPTANCE_M = 255.0  # param2 is stored in one byte (AP_Mission, NAV_WAYPOINT)
ARRIVAL_GRACE_S = 30.0  # after the target completes, the arrival line must be crossed within this
HOLD_TIMEOUT_LAPS = 2.0  # no release this long after the gate time: the phase lock failed


@dataclass(frozen=True)
class HoldStart:
    """One UAV's start in the hold (from its schedule's `start` block) and where it is drawn to begin."""

    geometry: HoldGeometry
    gate_time_s: float  # route clock: t0 - run_in_s with t0 = 0
    nominal_tas_mps: float
    min_tas_mps: float
    max_tas_mps: float
    eas2tas_hold: float
    start_time_s: float  # when the simulated flight begins (negative)
    phase_rad: float  # bearing of the start point seen from the hold centre


class NavDemand(NamedTuple):  # one per control step: a tuple is cheaper to make than a frozen dataclass
    lat_acc_mps2: float
    h_dem_m: float  # local z
    hdot_ff_mps: float
    eas_mps: float
    on_route: bool  # tracking a route leg (the error statistics cover these samples)


# NavDemand(...) without its Python-level __new__ (one per aircraft and control step; no checks skipped:
# the route step passes exactly its five fields).
_new = tuple.__new__


class Navigator:
    def __init__(
        self,
        route: Route,
        params: VehicleParams,
        l1: L1Controller,
        start: HoldStart | None,
        target_radius_m: float,
        name: str,
    ) -> None:
        self.route = route
        self.p = params
        self.l1 = l1
        self.start = start
        self.name = name
        self.failure: str | None = None
        self.reached: dict[int, float] = {}  # NAV_WAYPOINT seq -> completion time (route clock)
        self.idx = 0
        self._leg: tuple[float, float] | None = None  # _leg_constants of the leg being flown
        self._geom: tuple | None = None  # _geometry of the leg being flown
        self._geom_used: tuple | None = None  # the geometry the last _proportion was computed on
        self.leg_t0_s = 0.0
        wps = route.waypoints
        if start is not None and route.hold is not None:
            self.phase = "hold"
            self.release = ReleaseController(
                start.geometry, start.gate_time_s, start.nominal_tas_mps, start.min_tas_mps, start.max_tas_mps
            )
            self.eas_mps = route.hold.eas_mps
            self.wp_seq = route.hold.seq
            self.prev_xyz = route.hold.xyz_m
        else:
            self.phase = "route"
            self.release = None
            self.eas_mps = wps[0].eas_mps
            self.wp_seq = wps[0].seq
            self.prev_xyz = route.start_xyz_m
        before = wps[-2].xyz_m if len(wps) > 1 else route.start_xyz_m
        self.arrival = ArrivalDetector(before[:2], wps[-1].xyz_m[:2], target_radius_m)
        self.released_at_s: float | None = None
        self.release_error_s: float | None = None

    # ---------------------------------------------------------------- helpers

    def _leg_time_s(self, k: int) -> float:
        wp = self.route.waypoints[k]
        return math.dist(self.prev_xyz[:2], wp.xyz_m[:2]) / max(wp.eas_mps, 1.0)  # EAS < TAS: generous

    def _leg_constants(self) -> tuple[float, float]:
        """(turn at the waypoint in degrees, leg time-out base in s) of the leg being flown: functions of
        the leg alone, computed on its first step (the flight loop asked for them every step)."""
        if self._leg is None:
            wps = self.route.waypoints
            wp = wps[self.idx]
            nxt = wps[self.idx + 1].xyz_m[:2] if self.idx + 1 < len(wps) else self.route.end_loiter.xyz_m[:2]
            self._leg = (turn_deg(self.prev_xyz[:2], wp.xyz_m[:2], nxt), self._leg_time_s(self.idx))
        return self._leg

    def _acceptance_m(self, eas2tas: float) -> float:
        wp = self.route.waypoints[self.idx]
        if wp.acceptance_m > 0:
            return min(wp.acceptance_m, ARDUPLANE_MAX_ACCEPTANCE_M)
        return default_acceptance_m(self.p.wp_radius_m, eas2tas, self.l1.l1_dist_m, self._leg_constants()[0])

    def _start_leg(self, t_s: float, prev_xyz: tuple[float, float, float]) -> None:
        wp = self.route.waypoints[self.idx]
        self.prev_xyz = prev_xyz
        self._leg = None
        self._geom = None
        self.eas_mps = wp.eas_mps  # the DO_CHANGE_SPEED items before this waypoint have just run
        self.wp_seq = wp.seq
        self.leg_t0_s = t_s

    # ---------------------------------------------------------------- the step

    def step(
        self, t_s: float, x: float, y: float, z: float, v_east: float, v_north: float, yaw_rad: float, eas2tas: float
    ) -> NavDemand:
        if self.phase == "hold":
            return self._hold(t_s, x, y, z, v_east, v_north, yaw_rad, eas2tas)
        if self.phase == "route":
            self.arrival.update(t_s, x, y)
            wps = self.route.waypoints
            wp = wps[self.idx]
            # switching.waypoint_complete written out on the leg's cached geometry (the proportion is
            # needed below for the height demand too): within the acceptance distance, or past the line.
            g = self._geom or self._geometry()  # made on the leg's first step
            frac = self._proportion(g, x, y)
            if math.hypot(g[2] - x, g[3] - y) <= self._acceptance_m(eas2tas) or frac >= 1.0:
                self.reached[wp.seq] = t_s
                if self.idx == len(wps) - 1:
                    self.phase = "loiter"
                    self.wp_seq = self.route.end_loiter.seq
                else:
                    self.idx += 1
                    self._start_leg(t_s, wp.xyz_m)
            elif t_s - self.leg_t0_s > 3.0 * self._leg_constants()[1] + 60.0:
                self.failure = f"{self.name}: waypoint seq {wp.seq} never reached (leg time-out at t = {t_s:.1f} s)"
        if self.phase == "loiter":
            # The arrival is measured along the last leg whatever completed the target (as the SITL
            # engine measures it over the whole trace): a target written with a larger radius than the
            # arrival's completes first, and the aircraft still crosses the arrival line just after.
            self.arrival.update(t_s, x, y)
            done_s = self.reached[self.route.target.seq]
            if self.arrival.arrival_s is None and t_s > done_s + ARRIVAL_GRACE_S and self.failure is None:
                self.failure = (
                    f"{self.name}: completed the target (seq {self.route.target.seq}) at "
                    f"t = {done_s:.1f} s without coming within its {self.arrival.radius:.0f} m "
                    f"acceptance radius along the last leg"
                )
            lo = self.route.end_loiter
            acc = self.l1.loiter(lo.xyz_m[:2], lo.radius_m, lo.direction, x, y, v_east, v_north, yaw_rad)
            return NavDemand(acc, lo.xyz_m[2], 0.0, self.eas_mps, False)
        g = self._geom or self._geometry()  # made on the leg's first step
        if g is not self._geom_used:  # a new leg since the proportion above (or none computed)
            frac = self._proportion(g, x, y)
        self._geom_used = None
        a_xy, b_xy, az, dz, grade = g[6], g[7], g[8], g[9], g[10]
        acc = self.l1.waypoint(a_xy, b_xy, x, y, v_east, v_north, yaw_rad)
        f = 0.0 if frac < 0.0 else frac  # min(max(frac, 0), 1) as min and max decide, without the calls
        h_dem = az + (1.0 if f > 1.0 else f) * dz
        hdot_ff = grade * math.hypot(v_east, v_north) if 0.0 <= frac <= 1.0 else 0.0
        return _new(NavDemand, (acc, h_dem, hdot_ff, self.eas_mps, True))

    def _geometry(self) -> tuple:
        """The leg's constants, made on its first step: (a_x, a_y, b_x, b_y, lx, ly, a_xy, b_xy, a_z,
        b_z - a_z, grade) with l = b - a horizontally and grade = (b_z - a_z) / max(|ab|, 1)."""
        g = self._geom
        if g is None:
            a, b = self.prev_xyz, self.route.waypoints[self.idx].xyz_m
            dz = b[2] - a[2]
            g = (a[0], a[1], b[0], b[1], b[0] - a[0], b[1] - a[1], a[:2], b[:2], a[2], dz,
                 dz / max(math.dist(a[:2], b[:2]), 1.0))  # fmt: skip
            self._geom = g
        return g

    def _proportion(self, g: tuple, x: float, y: float) -> float:
        """switching.path_proportion of the leg, the same operations on the cached differences."""
        self._geom_used = g
        lx, ly = g[4], g[5]
        d2 = lx * lx + ly * ly
        if d2 < 0.001:
            return 1.0
        return ((x - g[0]) * lx + (y - g[1]) * ly) / d2

    def _hold(
        self, t_s: float, x: float, y: float, z: float, v_east: float, v_north: float, yaw_rad: float, eas2tas: float
    ) -> NavDemand:
        hold, st = self.route.hold, self.start
        cmd = self.release.update(t_s, x, y, math.hypot(v_east, v_north))
        if cmd.speed_tas_mps is not None:
            k = st.eas2tas_hold
            lo, hi = math.ceil(st.min_tas_mps / k * 100) / 100, math.floor(st.max_tas_mps / k * 100) / 100
            self.eas_mps = min(max(round(cmd.speed_tas_mps / k, 2), lo), hi)
        if cmd.release:
            self.phase = "route"
            self.released_at_s = t_s
            self.release_error_s = self.release.release_error_s
            self.idx = 0
            self._start_leg(t_s, (x, y, z))
            return self.step(t_s, x, y, z, v_east, v_north, yaw_rad, eas2tas)
        lap_s = 2 * math.pi * st.geometry.radius_m / st.nominal_tas_mps
        if t_s > st.gate_time_s + HOLD_TIMEOUT_LAPS * lap_s:
            self.failure = f"{self.name}: never released from the hold (phase lock failed by t = {t_s:.1f} s)"
        acc = self.l1.loiter(hold.xyz_m[:2], hold.radius_m, hold.direction, x, y, v_east, v_north, yaw_rad)
        return NavDemand(acc, hold.xyz_m[2], 0.0, self.eas_mps, False)
