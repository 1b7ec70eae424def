"""The timed start: hold each UAV on its circle, lock its phase with airspeed, release it at the gate.

Why a ground-station release (and not a delay item in the mission): ArduPlane skips NAV_DELAY while
armed, LOITER_TIME starts its timer when the circle is captured, and a loiter exits only when the
heading lines up with the next waypoint, so every on-board way out of a hold leaves at an unknown
point of the circle, up to one lap (60-90 s) late. A UAV that circles a known hold can instead be
*steered in time*: its airspeed sets when it next passes a chosen point of the circle. This
controller, run by the ground station for every UAV, does that:

- The hold is a circle (centre, radius, direction) with a **gate** G on it where the aircraft heads
  exactly along the first leg; the route start S lies `run_in_m` straight ahead.
- Every UAV must pass its gate at `gate_time_s` (= route start time − run-in time), the same
  route start for all UAVs.
- While circling, the controller picks the number of remaining laps whose required ground speed
  is closest to the nominal first-leg speed, and commands that speed (as EAS, what the autopilot
  takes) within the allowed band. Remaining error is absorbed evenly over the remaining time, so
  the command converges to the nominal speed as the gate approaches.
- When the aircraft reaches the gate (anticipated by one update interval) close to its time, the
  controller says **release**: the ground station jumps the mission to the release item
  (MISSION_SET_CURRENT), and the aircraft flies straight G -> S -> first leg.

Pure logic, no I/O: both flight engines (ArduPlane SITL and JSBSim) feed it positions and act on
its commands, so the two engines start the route the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TWO_PI = 2.0 * math.pi
FREEZE_S = 8.0  # no new speed command this close to the gate: the last seconds fly the settled speed
SETTLE_S = 90.0  # the last part of the hold is planned at the nominal speed (mission.hold.FINAL_S)
CAPTURE_TOLERANCE = 0.3  # on the circle when |distance to centre - radius| < this x radius


@dataclass(frozen=True)
class HoldGeometry:
    """One UAV's hold in the local frame (x east, y north). `direction` +1 clockwise, -1 counter."""

    centre_xy_m: tuple[float, float]
    radius_m: float
    direction: int
    gate_xy_m: tuple[float, float]


@dataclass(frozen=True)
class ReleaseCommand:
    """What the ground station should do now: a new airspeed (TAS, m/s; None = leave it) and/or
    release the UAV."""

    speed_tas_mps: float | None
    release: bool


def bearing_rad(centre: tuple[float, float], x: float, y: float) -> float:
    """Bearing of (x, y) seen from `centre`, clockwise from north, in [0, 2 pi)."""
    return math.atan2(x - centre[0], y - centre[1]) % TWO_PI


class ReleaseController:
    """Phase lock on the hold circle and release at the gate at `gate_time_s` (see the module docstring).

    `nominal_tas_mps` is the first leg's airspeed, flown at release; `min_tas_mps`/`max_tas_mps` bound
    the speed used to shift the phase. The number of laps still to fly is chosen once, on the first
    update on the circle (the one whose average speed is closest to nominal), and then counted down
    at every gate passage, so the speed command never jumps between lap choices."""

    def __init__(self, hold: HoldGeometry, gate_time_s: float, nominal_tas_mps: float, min_tas_mps: float,
                 max_tas_mps: float, command_every_s: float = 1.0) -> None:
        self.hold = hold
        self.gate_time_s = gate_time_s
        self.nominal = nominal_tas_mps
        self.lo = min_tas_mps
        self.hi = max_tas_mps
        self.every = command_every_s
        self.gate_bearing = bearing_rad(hold.centre_xy_m, *hold.gate_xy_m)
        self.released_at_s: float | None = None
        self.release_error_s: float | None = None  # predicted gate time at release - gate_time_s
        self.laps_left: int | None = None
        self._last_cmd_t = -math.inf
        self._last_speed: float | None = None
        self._last_rem: float | None = None
        self._pass_armed = True
        self._radius_est = hold.radius_m

    def remaining_arc_rad(self, x: float, y: float) -> float:
        """Angle still to fly along the circle, in the direction of flight, to reach the gate."""
        b = bearing_rad(self.hold.centre_xy_m, x, y)
        return ((self.gate_bearing - b) * self.hold.direction) % TWO_PI

    def update(self, t_s: float, x: float, y: float, groundspeed_mps: float) -> ReleaseCommand:
        if self.released_at_s is not None:
            return ReleaseCommand(None, False)
        cx, cy = self.hold.centre_xy_m
        rho = math.hypot(x - cx, y - cy)
        if abs(rho - self.hold.radius_m) > CAPTURE_TOLERANCE * self.hold.radius_m:
            self._last_rem = None
            return ReleaseCommand(None, False)  # off the circle (entering it): no phase control
        rem = self.remaining_arc_rad(x, y)
        left_s = self.gate_time_s - t_s
        gs = max(groundspeed_mps, 1.0)
        # Arc lengths on the circle actually flown: the distance to the centre, filtered (it swings on
        # entry and with the autopilot's roll oscillation; ArduPlane: 657 m intended, 655-661 m flown).
        self._radius_est += 0.02 * (rho - self._radius_est)
        rho = self._radius_est
        if self.laps_left is None:
            self.laps_left = self._choose_laps(rem, rho, left_s)
        elif (self._last_rem is not None and self._last_rem < 0.5 * math.pi and rem > 1.5 * math.pi
              and self._pass_armed):
            self.laps_left -= 1  # passed the gate
            self._pass_armed = False  # position noise near the gate must not count a second pass
        if rem < math.pi:
            self._pass_armed = True
        elif left_s > FREEZE_S and not self.lo <= self._required(rem, rho, left_s, self.laps_left) <= self.hi:
            self.laps_left = self._choose_laps(rem, rho, left_s)  # the choice no longer fits: choose again
        self._last_rem = rem
        to_gate_m = rem * rho
        if self.laps_left <= 0 and to_gate_m <= gs * self.every:
            self.released_at_s = t_s
            self.release_error_s = t_s + to_gate_m / gs - self.gate_time_s
            return ReleaseCommand(None, True)
        if self.laps_left < 0:  # missed the gate without a release (should not happen): next pass
            self.laps_left = 0
        if left_s <= FREEZE_S:
            return ReleaseCommand(None, False)
        return self._speed(t_s, min(max(self._required(rem, rho, left_s, self.laps_left), self.lo), self.hi))

    def _required(self, rem: float, rho: float, left_s: float, laps: int) -> float:
        """Speed to fly now. The last SETTLE_S before the gate are planned at the nominal speed, so the
        aircraft is released at the speed of the run-in and the first leg (a faster or slower release
        costs seconds while the autopilot's speed and energy loops settle: measured 2-4 s)."""
        arc_m = (rem + TWO_PI * laps) * rho
        if left_s > SETTLE_S + FREEZE_S:
            return (arc_m - self.nominal * SETTLE_S) / (left_s - SETTLE_S)
        return arc_m / left_s

    def _choose_laps(self, rem: float, rho: float, left_s: float) -> int:
        """The lap count whose required speed has the most room to both ends of the band (so the lock can
        still correct either way), or, when none fits, the one closest to nominal."""
        if left_s <= 0:
            return 0
        best_k, best_score = 0, -math.inf
        for k in range(0, 2 + int(left_s * self.hi / (TWO_PI * rho))):
            v = self._required(rem, rho, left_s, k)
            margin = min(v - self.lo, self.hi - v)
            score = margin if margin >= 0 else -1e6 - abs(v - self.nominal)
            if score > best_score:
                best_k, best_score = k, score
        return best_k

    def _speed(self, t_s: float, v: float) -> ReleaseCommand:
        if t_s - self._last_cmd_t < self.every:
            return ReleaseCommand(None, False)
        self._last_cmd_t = t_s
        if self._last_speed is not None and abs(v - self._last_speed) < 0.02:
            return ReleaseCommand(None, False)
        self._last_speed = v
        return ReleaseCommand(v, False)
