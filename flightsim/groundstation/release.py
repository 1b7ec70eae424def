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
- Wind (`HoldGeometry.wind_mps`, the forecast at the hold in local components, from the schedule): the
  autopilot holds a TAS but the circle is fixed over the ground, so the ground speed along it swings
  with the track, sqrt(V² - w_cross²) + w_along, and a lap takes longer than 2·pi·r / V. The speeds
  are then solved from that time, t = ∫ r dchi / g(chi) along the arc still to fly (midpoint rule,
  ARC_STEP_RAD), for both the final SETTLE_S at the nominal TAS and the speed before it. Taking the
  TAS for the ground speed, the lock released 2.0-3.5 s late in a 12 m/s wind (JSBSim, crosswind_75km;
  an offline kinematic hold: +2.3 s). In still air the closed forms below, bit for bit as before.

Pure logic, no I/O: both flight engines (ArduPlane SITL and JSBSim) feed it positions and act on
its commands, so the two engines start the route the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TWO_PI = 2.0 * math.pi
FREEZE_S = 8.0  # no new speed command this close to the gate: the last seconds fly the settled speed
SETTLE_S = 90.0  # the last part of the hold is planned at the nominal speed (mission.hold.FINAL_S)
CAPTURE_TOLERANCE = 0.3  # on the circle when |distance to centre - radius| < this x radius
ARC_STEP_RAD = 0.05  # midpoint-rule step for the time along the circle in wind (3 degrees)
_NEWTON_STEPS = 6  # t(V) is smooth and convex: 6 steps from the still-air answer reach 1e-9 m/s


@dataclass(frozen=True)
class HoldGeometry:
    """One UAV's hold in the local frame (x east, y north). `direction` +1 clockwise, -1 counter."""

    centre_xy_m: tuple[float, float]
    radius_m: float
    direction: int
    gate_xy_m: tuple[float, float]
    wind_mps: tuple[float, float] = (0.0, 0.0)  # forecast at the hold, local (x, y) components


ESTABLISHED_BAND = 0.2  # established on the hold: within this x radius of the circle ...
ESTABLISHED_COURSE_DEG = 30.0  # ... flying along it (course within this of the circle's tangent) ...
ESTABLISHED_S = 20.0  # ... for this long without a break (a quarter lap or more at hold speeds)


def along_hold_circle(g: HoldGeometry, x_m: float, y_m: float, vx_east_mps: float, vy_north_mps: float) -> bool:
    """Whether an aircraft at (x, y) with ground velocity (vx, vy) flies along its hold circle, in the
    hold's direction: near the circle (ESTABLISHED_BAND) and on course (ESTABLISHED_COURSE_DEG).
    Being near the circle is not enough: a takeoff that climbs straight through the circle crosses
    that band twice (ArduPlane SITL, plateau_3uav: the climb-out crossed UAV1's circle at the end of
    the takeoff and overshot it by 1.8 km before the loiter captured it)."""
    dx, dy = x_m - g.centre_xy_m[0], y_m - g.centre_xy_m[1]
    r = math.hypot(dx, dy)
    speed = math.hypot(vx_east_mps, vy_north_mps)
    if r <= 0.0 or speed < 1.0 or abs(r - g.radius_m) >= ESTABLISHED_BAND * g.radius_m:
        return False
    tx, ty = (dy, -dx) if g.direction > 0 else (-dy, dx)  # clockwise seen from above: north point -> east
    return (vx_east_mps * tx + vy_north_mps * ty) / (speed * r) >= math.cos(math.radians(ESTABLISHED_COURSE_DEG))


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

    def __init__(
        self,
        hold: HoldGeometry,
        gate_time_s: float,
        nominal_tas_mps: float,
        min_tas_mps: float,
        max_tas_mps: float,
        command_every_s: float = 1.0,
    ) -> None:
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
        self._wind = np.asarray(hold.wind_mps, dtype=float)
        self._windy = bool(np.any(self._wind != 0.0))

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
        elif self._last_rem is not None and self._last_rem < 0.5 * math.pi and rem > 1.5 * math.pi and self._pass_armed:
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

    def _required(self, rem: float, rho: float, left_s: float, laps: int, settle: bool = True) -> float:
        """Speed to fly now. The last SETTLE_S before the gate are planned at the nominal speed, so the
        aircraft is released at the speed of the run-in and the first leg (a faster or slower release
        costs seconds while the autopilot's speed and energy loops settle: measured 2-4 s). `settle`
        False: the one speed that flies the arc in all the time left (what `_choose_laps` asks when no
        lap count fits with the settle)."""
        if self._windy:
            return self._required_in_wind(rem, rho, left_s, laps, settle)
        arc_m = (rem + TWO_PI * laps) * rho
        if settle and left_s > SETTLE_S + FREEZE_S:
            return (arc_m - self.nominal * SETTLE_S) / (left_s - SETTLE_S)
        return arc_m / left_s

    # ---------------------------------------------------------------- in wind

    def _arc(self, rem: float, laps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The arc still to fly in midpoint nodes, gate last: each node's share of the arc (rad), and
        the wind's along-track and cross-track components there (n,)."""
        total = rem + TWO_PI * laps
        n = max(1, math.ceil(total / ARC_STEP_RAD))
        before = total * (1.0 - (np.arange(n) + 0.5) / n)  # angle still to fly to the gate
        bearing = self.gate_bearing - self.hold.direction * before  # where the aircraft is on the circle
        track = bearing + self.hold.direction * 0.5 * math.pi  # clockwise: 90 deg right of the bearing
        ux, uy = np.sin(track), np.cos(track)
        wx, wy = self._wind
        return np.full(n, total / n), wx * ux + wy * uy, wx * uy - wy * ux

    def _solve_tas(self, share: np.ndarray, along: np.ndarray, cross: np.ndarray, rho: float, time_s: float) -> float:
        """The TAS that flies the nodes' arc in `time_s`: Newton's method on t(V) = sum(share·rho / g(V)),
        g = sqrt(V² - cross²) + along (the time falls with V), from the still-air answer; clamped to
        [|w| + 1, 3 · nominal] (outside the band anyway: the caller clips to it)."""
        lo = float(np.hypot(*self._wind)) + 1.0
        hi = 3.0 * self.nominal
        if time_s <= 0:
            return hi
        arc = rho * float(np.sum(share))
        v = min(max(arc / time_s, lo), hi)
        for _ in range(_NEWTON_STEPS):
            root = np.sqrt(np.maximum(v * v - cross * cross, 1e-9))
            g = np.maximum(root + along, 1e-9)
            t = float(np.sum(share * rho / g))
            dt_dv = -float(np.sum(share * rho * (v / root) / (g * g)))
            if dt_dv >= 0:
                break
            v = min(max(v - (t - time_s) / dt_dv, lo), hi)
        return v

    def _required_in_wind(self, rem: float, rho: float, left_s: float, laps: int, settle: bool = True) -> float:
        """`_required` with the ground speed of the wind triangle: the last SETTLE_S are flown at the
        nominal TAS over the arc that takes that long, the rest at the TAS that fits the time left."""
        share, along, cross = self._arc(rem, laps)
        if settle and left_s > SETTLE_S + FREEZE_S:
            head2 = self.nominal**2 - cross * cross
            g = np.sqrt(np.maximum(head2, 1e-9)) + along
            dt = share * rho / np.maximum(g, 1e-9)
            to_gate = np.cumsum(dt[::-1])[::-1]  # from each node to the gate at the nominal TAS
            first = to_gate > SETTLE_S  # the nodes flown before the final SETTLE_S
            if not first.any():  # less than SETTLE_S of arc left: as the still-air form, a speed <= 0
                return self.nominal * (float(to_gate[0]) - SETTLE_S) / (left_s - SETTLE_S)
            return self._solve_tas(share[first], along[first], cross[first], rho, left_s - SETTLE_S)
        return self._solve_tas(share, along, cross, rho, left_s)

    def _choose_laps(self, rem: float, rho: float, left_s: float) -> int:
        """The lap count whose required speed has the most room to both ends of the band (so the lock can
        still correct either way); when none fits, one that fits if the final SETTLE_S at nominal is
        shortened (flown at the band's edge longer, released off the nominal speed), the one with the
        most room; when none fits even so, the one closest to nominal.

        Why the middle rule: with less than about SETTLE_S + one lap at the band's width left, a phase can
        miss the band for k laps (too slow) and for k + 1 (too fast) with the settle, and "closest to
        nominal" favours k + 1: the required speed misses by more below nominal than above it. k + 1 is
        then out of reach: the 96-UAV grid's G0201 (295 s to its gate, k = 3 needs 45.8 m/s on average in a
        44.9-60.0 m/s band) took k = 4 (60.7 m/s on average), flew 60 m/s from the start and was released
        4.4 s late; G0301 11.2 s."""
        if left_s <= 0:
            return 0
        best_k, best_score = 0, -math.inf
        for k in range(0, 2 + int(left_s * self.hi / (TWO_PI * rho))):
            v = self._required(rem, rho, left_s, k)
            margin = min(v - self.lo, self.hi - v)
            if margin >= 0:
                score = margin
            else:
                # still in reach when the settle is shortened: above every miss, below every fit
                w = self._required(rem, rho, left_s, k, settle=False)
                reach = min(w - self.lo, self.hi - w)
                score = -1e3 + reach if reach >= 0 else -1e6 - abs(v - self.nominal)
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
