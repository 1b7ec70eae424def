"""The wind triangle: how fast an aircraft moves along a ground track through moving air.

An aircraft that holds a ground track of direction u (unit, east/north) at horizontal airspeed V in a
wind w (east, north; where the air moves towards) crabs into the wind so that its air velocity cancels
the crosswind w_cross = w · n (n: u turned 90° clockwise); what is left of V drives it along the
track, plus the tailwind w_along = w · u:

    along-track ground speed = sqrt(V² − w_cross²) + w_along,   crab angle = asin(w_cross / V).

The track cannot be held where |w_cross| >= V, nor flown forwards where the ground speed is <= 0:
there `ground_speed_mps` returns NaN (callers turn that into an infinite time and name the leg).

Climb: on a leg of horizontal length h and height change dz, a TAS V along the air path has the
horizontal component V_h = V / sqrt(1 + (dz/h)²) (the ground path's grade taken for the air path's,
exact in still air, a small-angle approximation in wind); the leg takes h / ground_speed(V_h).
In still air that is the 3D length over V, as the still-air model had it.

Shapes broadcast: airspeeds (...), track directions (..., 2), winds (..., 2) -> (...).
"""

from __future__ import annotations

import numpy as np


def ground_speed_mps(airspeed_mps: np.ndarray, track_unit: np.ndarray, wind_mps: np.ndarray) -> np.ndarray:
    """Along-track ground speed (...) at horizontal airspeed (...) on tracks (..., 2) in winds (..., 2);
    NaN where the track cannot be held (|crosswind| >= airspeed) or the ground speed is not positive."""
    u = np.asarray(track_unit, dtype=float)
    w = np.asarray(wind_mps, dtype=float)
    v = np.asarray(airspeed_mps, dtype=float)
    along = w[..., 0] * u[..., 0] + w[..., 1] * u[..., 1]
    cross = w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0]  # component towards the track's right
    head2 = v * v - cross * cross
    with np.errstate(invalid="ignore"):
        gs = np.sqrt(np.where(head2 > 0, head2, np.nan)) + along
    return np.where(gs > 0, gs, np.nan)


CLIMB_ITERATIONS = 4  # fixed-point steps of climbing_ground_speed_mps: each shrinks the error by ~grade²


def climbing_ground_speed_mps(
    airspeed_mps: np.ndarray, grade: np.ndarray, track_unit: np.ndarray, wind_mps: np.ndarray
) -> np.ndarray:
    """Along-track ground speed (...) at TAS V (...) on a ground path of grade γ = dz / (horizontal
    ground distance) (...) along tracks (..., 2) in horizontal winds (..., 2); NaN as ground_speed_mps.

    The path is fixed to the ground (L1 and TECS track the waypoints), so the vertical speed is g·γ,
    with g the horizontal ground speed, and the horizontal airspeed V_h solves V_h² + (g(V_h)·γ)² = V².
    In still air that is V_h = V / sqrt(1 + γ²); in a tailwind g > V_h, the aircraft climbs faster
    through the air than γ·V_h and has less horizontal airspeed left. Taking V / sqrt(1 + γ²) in wind
    made a 5.9° climb straight down an 8 m/s wind 0.15 % too fast (JSBSim, altiplano_tailwind: the
    planned 59.46 m/s, flown 59.39, the corrected value 59.37). Solved by fixed point from the still-air
    value (CLIMB_ITERATIONS steps; each multiplies the error by about γ²·g/V_h, 0.01 at 6°)."""
    v = np.asarray(airspeed_mps, dtype=float)
    g2 = np.asarray(grade, dtype=float) ** 2
    vh = v / np.sqrt(1.0 + g2)
    for _ in range(CLIMB_ITERATIONS):
        gs = ground_speed_mps(vh, track_unit, wind_mps)
        with np.errstate(invalid="ignore"):
            vh = np.sqrt(np.maximum(v * v - gs * gs * g2, 0.0))
    return ground_speed_mps(vh, track_unit, wind_mps)


def crab_angle_deg(airspeed_mps: np.ndarray, track_unit: np.ndarray, wind_mps: np.ndarray) -> np.ndarray:
    """Heading minus track (...), degrees, positive to the right (into a wind from the right); NaN where
    the track cannot be held."""
    u = np.asarray(track_unit, dtype=float)
    w = np.asarray(wind_mps, dtype=float)
    cross = w[..., 0] * u[..., 1] - w[..., 1] * u[..., 0]
    ratio = -cross / np.asarray(airspeed_mps, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.degrees(np.where(np.abs(ratio) < 1, np.arcsin(np.clip(ratio, -1, 1)), np.nan))


def leg_times_s(waypoints_m: np.ndarray, tas_mps: np.ndarray, leg_wind_mps: np.ndarray) -> np.ndarray:
    """Time to fly every straight leg of polylines (..., n_wp, 3) at TAS (...) [one per path] in the
    winds (..., n_leg, 2) of each leg (+inf where a leg cannot be flown) -> (..., n_leg). The planner's
    approximation: the horizontal airspeed is V / sqrt(1 + grade²), as in still air, which in wind is off
    by about grade² · w_along / V (0.16 % on a 6° climb down an 8 m/s wind); the mission's timing, which
    sets the speeds, uses `climbing_ground_speed_mps`."""
    wp = np.asarray(waypoints_m, dtype=float)
    d = np.diff(wp, axis=-2)
    h = np.hypot(d[..., 0], d[..., 1])
    h_safe = np.where(h > 0, h, 1.0)
    track = np.stack([d[..., 0] / h_safe, d[..., 1] / h_safe], axis=-1)
    v_h = np.asarray(tas_mps, dtype=float)[..., None] * h_safe / np.sqrt(h_safe**2 + d[..., 2] ** 2)
    gs = ground_speed_mps(v_h, track, leg_wind_mps)
    t = np.where(np.isnan(gs), np.inf, h / np.where(np.isnan(gs), 1.0, gs))
    # A vertical leg (no track): its 3D length at the TAS.
    return np.where(h > 0, t, np.abs(d[..., 2]) / np.asarray(tas_mps, dtype=float)[..., None])
