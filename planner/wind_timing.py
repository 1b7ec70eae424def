"""Planned flight times in the forecast wind (eq 34-35 in moving air).

A UAV flies its polyline at one TAS V; each straight leg takes its horizontal length over the
along-track ground speed of the wind triangle (planner.world.wind_triangle) in the forecast wind at the leg's
mean altitude (MSL = local z + origin.base_altitude_msl_m). Turns are not modelled here (the mission
step flies them as fly-by arcs, which is why the planner keeps its speed range inside the profile's,
cooperation.SPEED_MARGIN_FRACTION). A leg whose crosswind reaches V cannot be flown: its time is +inf.

In a calm forecast every function returns exactly what the still-air model computed (3D length / V,
the same floating-point expression), so still-air plans keep their bytes.

Shapes: waypoints (..., n_wp, 3); speeds (...) one TAS per path, or broadcastable; times (...).
"""

from __future__ import annotations

import numpy as np

from planner.world.wind import WindForecast
from planner.world.wind_triangle import leg_times_s


def leg_winds_mps(waypoints_m: np.ndarray, forecast: WindForecast, base_altitude_msl_m: float) -> np.ndarray:
    """Forecast wind (..., n_leg, 2) at each leg's mean altitude."""
    wp = np.asarray(waypoints_m, dtype=float)
    mean_alt = base_altitude_msl_m + 0.5 * (wp[..., :-1, 2] + wp[..., 1:, 2])
    return forecast.vector_mps(mean_alt)


def path_time_s(
    waypoints_m: np.ndarray,
    tas_mps: np.ndarray,
    forecast: WindForecast,
    base_altitude_msl_m: float,
    leg_wind_mps: np.ndarray | None = None,
) -> np.ndarray:
    """Time (...) to fly each polyline at its TAS (...) in the forecast wind (+inf if a leg cannot be
    flown). `leg_wind_mps` (..., n_leg, 2) may be passed when already evaluated."""
    wp = np.asarray(waypoints_m, dtype=float)
    v = np.asarray(tas_mps, dtype=float)
    if forecast.is_calm:
        return np.linalg.norm(np.diff(wp, axis=-2), axis=-1).sum(-1) / v
    winds = leg_winds_mps(wp, forecast, base_altitude_msl_m) if leg_wind_mps is None else leg_wind_mps
    lead = np.broadcast_shapes(wp.shape[:-2], v.shape)
    return leg_times_s(
        np.broadcast_to(wp, (*lead, *wp.shape[-2:])),
        np.broadcast_to(v, lead),
        np.broadcast_to(winds, (*lead, *winds.shape[-2:])),
    ).sum(-1)


def arrival_window_s(
    waypoints_m: np.ndarray,
    vmin_mps: np.ndarray,
    vmax_mps: np.ndarray,
    forecast: WindForecast,
    base_altitude_msl_m: float,
) -> np.ndarray:
    """Eq 34 in the wind: [time at Vmax, time at Vmin] per path, (..., 2)."""
    wp = np.asarray(waypoints_m, dtype=float)
    winds = None if forecast.is_calm else leg_winds_mps(wp, forecast, base_altitude_msl_m)
    fast = path_time_s(wp, vmax_mps, forecast, base_altitude_msl_m, winds)
    slow = path_time_s(wp, vmin_mps, forecast, base_altitude_msl_m, winds)
    return np.stack([fast, slow], axis=-1)


def tas_for_time_mps(
    waypoints_m: np.ndarray,
    time_s: float | np.ndarray,
    vmin_mps: np.ndarray,
    vmax_mps: np.ndarray,
    forecast: WindForecast,
    base_altitude_msl_m: float,
    iterations: int = 80,
) -> np.ndarray:
    """The TAS (...) that flies each polyline in `time_s`, clipped into [vmin, vmax]. Calm: length / T,
    as the still-air model. In wind: bisection (the time falls strictly with the TAS: every leg's
    ground speed rises with it)."""
    wp = np.asarray(waypoints_m, dtype=float)
    T = np.asarray(time_s, dtype=float)
    if forecast.is_calm:
        return np.linalg.norm(np.diff(wp, axis=-2), axis=-1).sum(-1) / T
    winds = leg_winds_mps(wp, forecast, base_altitude_msl_m)
    lo = np.broadcast_to(np.asarray(vmin_mps, dtype=float), wp.shape[:-2]).copy()
    hi = np.broadcast_to(np.asarray(vmax_mps, dtype=float), wp.shape[:-2]).copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        late = path_time_s(wp, mid, forecast, base_altitude_msl_m, winds) > T
        lo = np.where(late, mid, lo)
        hi = np.where(late, hi, mid)
    return 0.5 * (lo + hi)
