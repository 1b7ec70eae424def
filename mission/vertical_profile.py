"""The altitude profile a fixed wing flies when a leg climbs or dives faster than the aircraft can.

ArduPlane in AUTO slides the height demand linearly along each leg from the previous waypoint's
altitude to the next one's (altitude.cpp `set_target_altitude_proportion`); TECS chases it at no
more than TECS_CLMB_MAX / TECS_SINK_MAX and no more than the airframe manages while it holds the
airspeed. A leg steeper than that is flown at the aircraft's limit: it falls behind the planned
profile and catches up on the next leg that is gentle enough. Airspeed is held meanwhile, so a
shallower flight path means a faster horizontal speed (V·cos γ): the aircraft gets ahead of a
schedule that assumed the planned grade (ArduPlane SITL, plateau_3uav_paper: UAV2 4.2 s early).
Above a *climbing* leg's slope by more than GLIDE_SLOPE_THR the autopilot rebuilds the slope from
where it is to the next waypoint instead of descending to the old one.

Model (docs/model.md, "Timing"): a rate-limited follower of the polyline's piecewise-linear altitude, in
horizontal distance s, with the rates the profile states (`climb_rate_max_mps`, `sink_rate_max_mps`:
what the aircraft achieves at most, the smaller of its TECS limits and its airframe's). On leg k,
flown at TAS V_k, the steepest grades are tan(asin(climb/V_k)) up and tan(asin(sink/V_k)) down.
Behind the demand the aircraft climbs (or descends) at its limit until it meets the demand, then
follows the demand's grade, clipped to the limits; above a climbing leg by more than the threshold it
flies the straight slope to the next waypoint. Each leg's time factor is the mean of sqrt(1 + grade²)
over its horizontal length, which replaces the planned grade's sqrt(1 + γ²) in the fly-by timing
(mission.timing). TECS's own height lag (a few seconds), the speed it gains in a limited dive (about
1 %) and the corner cuts of the fly-by arcs are left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.world.scenario import Profile

# ArduPlane GLIDE_SLOPE_THR (default 15 m): above a climbing leg's slope by more than this, the slope is
# rebuilt from the aircraft's position to the next waypoint (altitude.cpp `set_target_altitude_proportion`).
GLIDE_SLOPE_THRESHOLD_M = 15.0


@dataclass(frozen=True)
class ClimbLimits:
    """The fastest climb and sink the aircraft flies while it holds its airspeed, m/s, both > 0 (inf: none)."""

    climb_mps: float
    sink_mps: float


@dataclass(frozen=True)
class FlownProfile:
    slope: np.ndarray  # (n_leg,) flown 3D metres per horizontal metre, per leg
    flown_z_m: np.ndarray  # (n_wp,) altitude (local z) flown abeam each waypoint
    behind_m: np.ndarray  # (n_wp,) flown minus planned altitude at each waypoint (negative: below the plan)
    grade: np.ndarray  # (n_leg,) planned grade (dz / horizontal length)
    speeds_mps: np.ndarray  # (n_leg,) TAS each leg is flown at
    max_grade_up: np.ndarray  # (n_leg,) steepest climb grade the limit allows at the leg's airspeed
    max_grade_down: np.ndarray  # (n_leg,) steepest dive grade (positive number)


def _max_grade(rate_mps: float, speed_mps: np.ndarray) -> np.ndarray:
    """tan(asin(rate / V)); +inf where the rate is at or above the airspeed."""
    ratio = np.minimum(rate_mps / np.maximum(speed_mps, 1e-9), 1.0)
    with np.errstate(divide="ignore"):
        return np.where(ratio >= 1.0, np.inf, ratio / np.sqrt(1.0 - ratio**2))


def flown_profile(waypoints_m: np.ndarray, speeds_mps: np.ndarray, limits: ClimbLimits) -> FlownProfile:
    """The rate-limited altitude profile through `waypoints_m` (n_wp, 3) at per-leg TAS `speeds_mps`."""
    p = np.asarray(waypoints_m, dtype=float)
    d = np.diff(p, axis=0)
    h = np.hypot(d[:, 0], d[:, 1])
    grade = d[:, 2] / h
    v = np.broadcast_to(np.asarray(speeds_mps, dtype=float), h.shape)
    up, down = _max_grade(limits.climb_mps, v), _max_grade(limits.sink_mps, v)
    slope = np.empty_like(h)
    z = np.empty(len(p))
    z[0] = p[0, 2]
    for k in range(len(h)):
        g, gu, gd = grade[k], up[k], down[k]
        z0 = z[k]
        err = z0 - p[k, 2]  # flown minus demand at the leg's start
        pieces: list[tuple[float, float]] = []  # (horizontal length, grade)
        s = 0.0
        if (err < 0.0 and not math.isfinite(gu)) or (err > 0.0 and not math.isfinite(gd)):
            z0, err = p[k, 2], 0.0  # no limit that way: the demand is met at once
        if err > GLIDE_SLOPE_THRESHOLD_M and g > 0.0:
            # Above a climbing leg: ArduPlane rebuilds the slope from here to the next waypoint.
            g = (p[k + 1, 2] - z0) / h[k]
            err = 0.0
        if err < 0.0 and gu > g:  # below: climb at the limit until the demand is met
            s = min(-err / (gu - g), h[k])
            pieces.append((s, gu))
        elif err > 0.0 and -gd < g:  # above: descend at the limit until the demand is met
            s = min(err / (g + gd), h[k])
            pieces.append((s, -gd))
        elif err != 0.0:  # behind a demand that moves away at least as fast as the limit allows
            s = h[k]
            pieces.append((s, gu if err < 0.0 else -gd))
        if s < h[k]:
            pieces.append((h[k] - s, min(max(g, -gd), gu)))
        slope[k] = sum(length * math.sqrt(1.0 + q * q) for length, q in pieces) / h[k]
        z[k + 1] = z0 + sum(length * q for length, q in pieces)
        if s < h[k] and abs(z[k + 1] - p[k + 1, 2]) < 1e-6:
            z[k + 1] = p[k + 1, 2]  # met and tracked: no rounding residue
    return FlownProfile(
        slope=slope, flown_z_m=z, behind_m=z - p[:, 2], grade=grade, speeds_mps=v, max_grade_up=up, max_grade_down=down
    )


def climb_limits_of(profile: Profile) -> ClimbLimits | None:
    """The profile's stated climb and sink rates (an unstated one: no limit that way); None if neither."""
    climb, sink = profile.climb_rate_max_mps, profile.sink_rate_max_mps
    if not (math.isfinite(climb) or math.isfinite(sink)):
        return None
    return ClimbLimits(climb, sink)


def rate_limited_legs(waypoints_m: np.ndarray, speeds_mps: np.ndarray, limits: ClimbLimits) -> list[str]:
    """One line per leg steeper than the limits allow at its airspeed: planned and flown angle, and how
    far below (or above) the plan the aircraft is at the leg's end."""
    prof = flown_profile(waypoints_m, speeds_mps, limits)
    behind, v = prof.behind_m, prof.speeds_mps
    out = []
    for k, g in enumerate(prof.grade):
        up = g > prof.max_grade_up[k]
        if not up and -g <= prof.max_grade_down[k]:
            continue
        name, rate, lim = (
            ("climbs", limits.climb_mps, prof.max_grade_up[k])
            if up
            else ("dives", limits.sink_mps, prof.max_grade_down[k])
        )
        out.append(
            f"leg {k} (waypoint {k} to {k + 1}) {name} at {math.degrees(math.atan(abs(g))):.1f} deg; at "
            f"{v[k]:.1f} m/s TAS the profile's {'climb_rate_max_mps' if up else 'sink_rate_max_mps'} {rate:g} m/s "
            f"allows {math.degrees(math.atan(lim)):.1f} deg, so the aircraft is {abs(behind[k + 1]):.0f} m "
            f"{'below' if behind[k + 1] < 0 else 'above'} waypoint {k + 1} when it gets there (the timing "
            "follows the rate-limited profile; the flight checks the clearance)"
        )
    return out
