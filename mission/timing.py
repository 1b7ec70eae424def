"""Timing model: the path a fixed wing actually flies through a waypoint polyline, and the airspeeds
that bring it to the target at the planned time.

Model (also in MODEL.md):

- t = 0 is the release: the UAV is released airborne at the start point, heading along the first
  leg, already at the first leg's airspeed. Speeds are airspeeds; the planner avoids the wind zones,
  so still air is assumed (ground speed = airspeed).
- At every interior waypoint k the aircraft flies a fly-by turn: a circular arc (in the horizontal
  plane) of radius r = V²/(g·tan(max_bank)) tangent to both legs. It starts turning at the switch
  distance d = r·tan(Δχ/2) before the waypoint (Δχ: horizontal heading change) and leaves the arc
  d after it. The arc is r·Δχ long instead of 2d, so the flown path is shorter than the polyline.
  If two switch distances do not fit on the leg between them, both are scaled down (the turn then
  needs more bank than max_bank; the schedule reports the bank required).
- Climb is included: every piece of a leg is flown along the leg's grade, so a horizontal length h
  on a leg with grade γ = Δz/h_leg counts as h·sqrt(1 + γ²); each half of an arc takes the grade of
  its own leg.
- A speed for leg k (waypoint k -> k+1) applies from the moment waypoint k is reached (the start of
  its arc; that is where ArduPlane runs a DO_CHANGE_SPEED placed just before waypoint k+1), so the arc
  at k is flown at leg k's speed and with leg k's turn radius.
- A waypoint is *reached* at the start of its arc; the target is reached (arrival) when the aircraft
  enters its acceptance circle, `target_radius_m` before it along the last leg.

Arrays: `waypoints_m` is (n_wp, 3) local [x, y, z], start first and target last; per-leg arrays are
(n_wp - 1,); per-waypoint arrays are (n_wp,) with 0 at the start and the target where a turn has no
meaning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G_MPS2 = 9.80665
MIN_HORIZONTAL_LEG_M = 1.0  # shorter legs have no defined heading


def turn_radius_m(speed_mps: np.ndarray | float, max_bank_deg: float) -> np.ndarray:
    """Radius of a coordinated level turn at the given airspeed and bank: V²/(g·tan(bank))."""
    return np.asarray(speed_mps, dtype=float) ** 2 / (G_MPS2 * math.tan(math.radians(max_bank_deg)))


@dataclass(frozen=True)
class FlownPath:
    """The fly-by path through a polyline at given per-leg airspeeds; see the module docstring."""

    speeds_mps: np.ndarray  # (n_leg,)
    turn_deg: np.ndarray  # (n_wp,) horizontal heading change at each waypoint
    turn_radius_m: np.ndarray  # (n_wp,) radius actually flown (smaller than r_turn if the turn is tight)
    switch_m: np.ndarray  # (n_wp,) distance before the waypoint where the turn starts; target: its radius
    bank_required_deg: np.ndarray  # (n_wp,) bank needed for the flown radius at the leg speed
    leg_flown_m: np.ndarray  # (n_leg,) 3D length flown from reaching wp k to reaching wp k+1
    eta_s: np.ndarray  # (n_wp,) time each waypoint is reached (start: 0; target: arrival)
    polyline_length_m: float  # 3D length of the polyline

    @property
    def flown_length_m(self) -> float:
        """3D length flown from the release to the arrival at the target's acceptance circle."""
        return float(self.leg_flown_m.sum())

    @property
    def arrival_s(self) -> float:
        return float(self.eta_s[-1])


def fly_by_path(
    waypoints_m: np.ndarray, speeds_mps: np.ndarray, max_bank_deg: float, target_radius_m: float
) -> FlownPath:
    """The flown path and its timing for per-leg airspeeds `speeds_mps` (n_leg,)."""
    p = np.asarray(waypoints_m, dtype=float)
    v = np.broadcast_to(np.asarray(speeds_mps, dtype=float), (len(p) - 1,)).copy()
    d = np.diff(p, axis=0)  # (n_leg, 3)
    h = np.hypot(d[:, 0], d[:, 1])  # horizontal leg lengths
    if np.any(h < MIN_HORIZONTAL_LEG_M):
        k = int(np.argmax(h < MIN_HORIZONTAL_LEG_M))
        raise ValueError(
            f"leg {k} (waypoint {k} to {k + 1}) is {h[k]:.3g} m long horizontally; "
            f"a fixed wing needs at least {MIN_HORIZONTAL_LEG_M:g} m"
        )
    slope = np.sqrt(1.0 + (d[:, 2] / h) ** 2)  # 3D length per horizontal metre, per leg
    heading = np.arctan2(d[:, 0], d[:, 1])
    n_wp = len(p)
    turn = np.zeros(n_wp)
    turn[1:-1] = np.abs((np.diff(heading) + math.pi) % (2 * math.pi) - math.pi)
    radius = np.zeros(n_wp)
    radius[1:-1] = turn_radius_m(v[1:], max_bank_deg)  # the arc at k is flown at leg k's speed
    ideal = radius * np.tan(turn / 2.0)
    ideal[-1] = target_radius_m
    # Fit the switch distances on each leg: scale both ends of a leg that is too short for them.
    fit = np.minimum(1.0, h / np.maximum(ideal[:-1] + ideal[1:], 1e-300))  # (n_leg,)
    scale = np.ones(n_wp)
    scale[1:-1] = np.minimum(fit[:-1], fit[1:])
    scale[-1] = fit[-1]
    switch = ideal * scale
    flown_radius = np.where(turn > 0, switch / np.tan(np.maximum(turn, 1e-300) / 2.0), 0.0)
    flown_radius[[0, -1]] = 0.0
    bank = np.zeros(n_wp)
    inner = flown_radius[1:-1]
    bank[1:-1] = np.where(
        inner > 0, np.degrees(np.arctan(v[1:] ** 2 / (G_MPS2 * np.maximum(inner, 1e-300)))), 0.0
    )
    half_arc = flown_radius * turn / 2.0
    straight = h - switch[:-1] - switch[1:]  # horizontal straight part of each leg, >= 0
    # Time leg k: the whole arc at k (first half on leg k-1's grade, second on leg k's) + straight k.
    arc_3d = np.zeros(n_wp)
    arc_3d[1:-1] = half_arc[1:-1] * (slope[:-1] + slope[1:])
    leg_flown = arc_3d[:-1] + straight * slope
    eta = np.concatenate([[0.0], np.cumsum(leg_flown / v)])
    return FlownPath(
        speeds_mps=v,
        turn_deg=np.degrees(turn),
        turn_radius_m=flown_radius,
        switch_m=switch,
        bank_required_deg=bank,
        leg_flown_m=leg_flown,
        eta_s=eta,
        polyline_length_m=float(np.sum(h * slope)),
    )


@dataclass(frozen=True)
class SpeedSolution:
    speed_mps: float  # one common airspeed for every leg
    feasible: bool  # False: no speed within [min, max] meets the arrival time; speed is clamped
    reason: str  # why not feasible ("" if feasible)


def solve_common_airspeed(
    waypoints_m: np.ndarray,
    arrival_s: float,
    min_mps: float,
    max_mps: float,
    max_bank_deg: float,
    target_radius_m: float,
    decimals: int = 6,
) -> SpeedSolution:
    """The common airspeed V that makes the fly-by path arrive at `arrival_s`.

    arrival(V) = flown_length(V) / V strictly decreases with V (a faster aircraft also turns wider and
    cuts more), so bisection on [min, max] finds the unique root. V is rounded to `decimals` (the
    precision written to the mission files) so the schedule predicts the flight of the file."""

    def arrival(speed: float) -> float:
        return fly_by_path(waypoints_m, np.array([speed]), max_bank_deg, target_radius_m).arrival_s

    slowest, fastest = arrival(min_mps), arrival(max_mps)
    if arrival_s > slowest:
        return SpeedSolution(
            min_mps,
            False,
            f"arrival at {arrival_s:.1f} s needs less than min_mps "
            f"({min_mps:g} m/s arrives at {slowest:.1f} s)",
        )
    if arrival_s < fastest:
        return SpeedSolution(
            max_mps,
            False,
            f"arrival at {arrival_s:.1f} s needs more than max_mps "
            f"({max_mps:g} m/s arrives at {fastest:.1f} s)",
        )
    lo, hi = min_mps, max_mps
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if arrival(mid) > arrival_s:
            lo = mid
        else:
            hi = mid
    speed = min(max(round(0.5 * (lo + hi), decimals), min_mps), max_mps)
    return SpeedSolution(speed, True, "")
