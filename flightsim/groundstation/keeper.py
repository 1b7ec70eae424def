"""Keeping the schedule in flight: the ground station trims each UAV's airspeed so it reaches the
target at the planned time.

The mission file alone flies the planned airspeeds (EAS items per leg). Whatever the model did not
know - a tailwind stronger than forecast, a miscalibrated pitot, how the autopilot's energy control
handles a climb - shows up as a growing lead or lag on the schedule. Real autopilots have no
time-of-arrival command, so the ground station that released the UAVs (flightsim.groundstation.release) can also
close that loop:

- progress: the schedule time tau at the aircraft's position = the planned time at the point of the
  current leg (the one it is flying to) it has reached along the track;
- lateness e = t - tau; remaining planned time R = T - tau;
- progress efficiency rho: the schedule time gained per second (d tau / dt, measured over >= 2 s within
  a leg) divided by the commanded airspeed over the leg's planned one, low-passed over `rho_tau_s`
  (starts at 1). A wind the schedule did not know makes rho != 1 (a 2.5 m/s headwind at 50 m/s: 0.95);
  without it the keeper could only answer lateness already accrued and would trail the schedule by a
  lateness proportional to the wind (3.4 s at the arrival in that headwind);
- airspeed = the leg's planned EAS x R / (R - e) / rho, limited to +-`max_scale` (15 %: a forecast 2 m/s and
  20 deg off in crosswind_75km's 12 m/s wind is a 4.9 m/s error, 10 % of the ground speed, which the earlier
  8 % could not answer: on-board SITL flight 15 s early with the keeper at its limit all route) and to the vehicle's
  airspeed range, sent as DO_CHANGE_SPEED when it changes by 0.05 m/s, and again at once after the
  mission's own speed item reset it at a waypoint.
It stops `stop_before_s` before T (the last seconds fly the settled speed). Pure logic; both engines use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KeeperCommand:
    eas_mps: float | None  # None: no new command


class ScheduleKeeper:
    """`waypoints_xy_m` (n, 2): the route start S, the planned waypoints and the target (local frame);
    `eta_s` (n,): the schedule's time at each; `leg_eas_mps` (n - 1,): the EAS item of each leg;
    `arrival_s`: T; `eas_range_mps`: the vehicle's (AIRSPEED_MIN, AIRSPEED_MAX)."""

    def __init__(
        self,
        waypoints_xy_m: np.ndarray,
        eta_s: np.ndarray,
        leg_eas_mps: np.ndarray,
        arrival_s: float,
        eas_range_mps: tuple[float, float],
        max_scale: float = 0.15,
        stop_before_s: float = 15.0,
        resend_s: float = 10.0,
        rho_tau_s: float = 20.0,
        rho_window_s: float = 2.0,
        reached_before_m: np.ndarray | None = None,
    ) -> None:
        self.p = np.asarray(waypoints_xy_m, dtype=float)
        # The schedule's eta of a waypoint is when it is *reached*: its switch distance before it (the
        # target: its acceptance radius). Timing the leg to the waypoint itself made the keeper see
        # every UAV late by that much and arrive 0.4-0.6 s early.
        self.before = np.zeros(len(self.p)) if reached_before_m is None else np.asarray(reached_before_m, dtype=float)
        self.eta = np.asarray(eta_s, dtype=float)
        self.eas = np.asarray(leg_eas_mps, dtype=float)
        self.T = float(arrival_s)
        self.lo, self.hi = eas_range_mps
        self.max_scale = max_scale
        self.stop_before_s = stop_before_s
        self.resend_s = resend_s
        self._last: float | None = None
        self._last_leg: int | None = None
        self._last_t = -math.inf
        self.lateness_s: float | None = None
        self.rho_tau_s = rho_tau_s
        self.rho_window_s = rho_window_s
        self.rho = 1.0
        self._ref: tuple[int, float, float, float] | None = None  # leg, t, tau, commanded ratio since

    def schedule_time_s(self, leg: int, x: float, y: float) -> float:
        """tau: the planned time at the point of leg `leg` (waypoint leg-1 -> leg) reached along it."""
        a, b = self.p[leg - 1], self.p[leg]
        d = b - a
        length = float(np.hypot(*d))
        usable = max(length - float(self.before[leg]), 1e-6)
        along = ((x - a[0]) * d[0] + (y - a[1]) * d[1]) / max(length, 1e-9)
        f = float(np.clip(along / usable, 0.0, 1.0))
        return float(self.eta[leg - 1] + f * (self.eta[leg] - self.eta[leg - 1]))

    def update(self, t_s: float, x: float, y: float, leg: int) -> KeeperCommand:
        """`leg`: index (1 .. n-1) of the waypoint the aircraft is flying to."""
        if not 1 <= leg < len(self.p):
            return KeeperCommand(None)
        tau = self.schedule_time_s(leg, x, y)
        self._measure(t_s, tau, leg)
        self.lateness_s = t_s - tau
        remaining = self.T - tau
        if remaining <= self.stop_before_s:
            return KeeperCommand(None)
        scale = remaining / max(remaining - self.lateness_s, 1e-3) / self.rho
        scale = min(max(scale, 1.0 - self.max_scale), 1.0 + self.max_scale)
        eas = round(min(max(float(self.eas[leg - 1]) * scale, self.lo), self.hi), 2)
        new_leg = leg != self._last_leg
        if new_leg or self._last is None or abs(eas - self._last) >= 0.05 or t_s - self._last_t >= self.resend_s:
            self._last, self._last_leg, self._last_t = eas, leg, t_s
            return KeeperCommand(eas)
        return KeeperCommand(None)

    def _measure(self, t_s: float, tau: float, leg: int) -> None:
        """Update rho from the schedule progress since the reference point (same leg only: tau is
        piecewise along the legs and jumps at a waypoint switch)."""
        ratio = 1.0 if self._last is None or self._last_leg != leg else self._last / float(self.eas[leg - 1])
        if self._ref is None or self._ref[0] != leg:
            self._ref = (leg, t_s, tau, ratio)
            return
        _, t0, tau0, ratio0 = self._ref
        dt = t_s - t0
        if dt < self.rho_window_s:
            return
        sample = (tau - tau0) / dt / ratio0
        if 0.5 < sample < 1.5:  # a switch-over artefact (a cut corner, a turn onto the leg) is no wind
            a = min(1.0, dt / self.rho_tau_s)
            self.rho += a * (sample - self.rho)
        self._ref = (leg, t_s, tau, ratio)
