"""The route as the mission file makes ArduPlane fly it: EAS speed items per leg, the TAS they give,
whole-metre acceptance radii, and the fly-by timing of all that.

- The planner and `mission.timing` think in true airspeed (TAS); DO_CHANGE_SPEED commands equivalent
  airspeed (EAS), which TECS turns into TAS = EAS · eas2tas(altitude). For a wanted TAS V the item of
  leg k is EAS_k = V / eas2tas(h_k), h_k the leg's mean altitude AMSL, rounded to 0.01 m/s (ArduPlane
  keeps whole cm/s). The aircraft then flies TAS_k = EAS_k · eas2tas(h_k) on leg k. Mean-altitude
  approximation: on a climbing leg the TAS actually grows along the leg (about 0.35 % per 100 m at
  4-5 km); using the leg's mean altitude makes the leg's time right to first order (the speed varies
  almost linearly with the altitude, the altitude linearly with the distance).
- Acceptance radii are written as whole metres: floor(fly-by distance) clamped to [20, 255] m. The
  floor keeps the switch at or after the fly-by point, where `mission.timing` models a (here < 1 m)
  late turn; the timing uses the written radii. Below 20 m (gentle turns) the file says 20 m and the
  aircraft switches a little early; the timing keeps the fly-by arc, which L1 flies the same way.
- Wind: every leg is flown in the forecast wind at its mean altitude (`leg_wind_mps`); mission.timing
  turns that into ground speeds (wind triangle) and arc times. A calm forecast is still air. The
  forecast is in true directions (degrees true); the local frame's axes are true east and north only
  at the origin, so each leg's wind is turned into local components at the leg's midpoint
  (`planner.world.geodesy.true_to_local_en`: the meridian convergence, Δlon · sin(lat)). Measured on
  crosswind_75km (74 km east at 34° N, 12 m/s from the south): 0.45° at the far end, where the
  crosswind then has 0.09 m/s of headwind; 1.55 s over the route, flown alike by JSBSim and ArduPlane
  SITL (both apply the wind in true directions at the aircraft).
- `solve_route_speed` solves for one common TAS V (`solve_common_airspeed`) and then moves V within a
  few tenths of a m/s so that the arrival predicted from the *rounded* EAS items and the written
  radii is as close to T as the 0.01 m/s steps allow. The route's geometry and the legs' altitudes,
  eas2tas ratios and winds are worked out once for all candidate speeds, and each set of rounded items
  is timed once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.items import ARDUPLANE_MAX_RADIUS_M
from mission.polyline_geometry import PolylineGeometry, polyline_geometry
from mission.timing import FlownPath, SpeedSolution, fly_by_path, fly_by_switch_m, solve_common_airspeed
from mission.vertical_profile import ClimbLimits
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import true_to_local_en
from planner.world.scenario import Origin
from planner.world.wind import WindForecast

EAS_DECIMALS = 2  # ArduPlane stores the commanded airspeed in whole cm/s
# Acceptance radius floor: below ~20 m GPS noise and navigation latency (0.4 s at 50 m/s) dominate.
# ArduPlane also completes a waypoint when it crosses the line through it perpendicular to the track,
# so a small radius never makes the aircraft miss a waypoint.
MIN_ACCEPTANCE_RADIUS_M = 20.0
# The target is reached (the planned arrival) when the aircraft enters this circle around it.
TARGET_ACCEPTANCE_RADIUS_M = MIN_ACCEPTANCE_RADIUS_M
_REFINE_SPAN_MPS = 0.5  # the rounded-EAS arrival is searched this far around the continuous solution
_REFINE_STEPS = 40


@dataclass(frozen=True)
class RouteTiming:
    """One UAV's route as written: per-leg EAS items and flown TAS, radii, and the fly-by timing."""

    waypoints_m: np.ndarray  # (n_wp, 3) local, route start S first, target last
    eas_mps: np.ndarray  # (n_leg,) DO_CHANGE_SPEED values, 2 decimals
    tas_mps: np.ndarray  # (n_leg,) TAS flown: eas · eas2tas(leg mean altitude)
    acceptance_m: np.ndarray  # (n_wp,) param2 written: start 20 (the S waypoint), interior, target 20
    path: FlownPath  # timing at tas_mps with the written radii; eta 0 at S


def leg_mean_alt_amsl_m(waypoints_m: np.ndarray, base_altitude_msl_m: float) -> np.ndarray:
    p = np.asarray(waypoints_m, dtype=float)
    return base_altitude_msl_m + 0.5 * (p[:-1, 2] + p[1:, 2])


def leg_wind_mps(waypoints_m: np.ndarray, origin: Origin, forecast: WindForecast | None) -> np.ndarray | None:
    """The forecast wind (n_leg, 2) at each leg's mean altitude, in local (x, y) components at the leg's
    midpoint (the forecast's true east/north turned by the meridian convergence there); None in a calm
    (or no) forecast."""
    if forecast is None or forecast.is_calm:
        return None
    p = np.asarray(waypoints_m, dtype=float)
    true_en = forecast.vector_mps(leg_mean_alt_amsl_m(p, origin.base_altitude_msl_m))
    return true_to_local_en(origin, 0.5 * (p[:-1] + p[1:]), true_en)


def eas_for_tas_mps(
    tas_mps: float, alt_amsl_m: np.ndarray, temperature_offset_k: float, min_tas_mps: float, max_tas_mps: float
) -> np.ndarray:
    """EAS items (0.01 m/s) for a TAS at the given altitudes; a rounding that would take the flown TAS
    outside [min, max] is moved one step inwards (only possible at a limit)."""
    return _eas_items_mps(tas_mps, eas2tas(alt_amsl_m, temperature_offset_k), min_tas_mps, max_tas_mps)


def _eas_items_mps(tas_mps: float, ratio: np.ndarray, min_tas_mps: float, max_tas_mps: float) -> np.ndarray:
    """`eas_for_tas_mps` from the legs' eas2tas ratios (n_leg,)."""
    eas = np.round(tas_mps / ratio, EAS_DECIMALS)
    step = 10.0**-EAS_DECIMALS
    eas = np.where(eas * ratio > max_tas_mps, eas - step, eas)
    eas = np.where(eas * ratio < min_tas_mps, eas + step, eas)
    return np.round(eas, EAS_DECIMALS)


def acceptance_radius_m(fly_by_m: float) -> float:
    """Whole metres, at or below the fly-by distance, clamped to [20 m, 255 m] (ArduPlane's byte)."""
    return float(min(max(math.floor(fly_by_m), MIN_ACCEPTANCE_RADIUS_M), ARDUPLANE_MAX_RADIUS_M))


def route_timing(
    waypoints_m: np.ndarray,
    eas_mps: np.ndarray,
    max_bank_deg: float,
    origin: Origin,
    temperature_offset_k: float,
    forecast: WindForecast | None = None,
    climb_limits: ClimbLimits | None = None,
) -> RouteTiming:
    """The timing of a route flown with the given EAS items (see the module docstring)."""
    p = np.asarray(waypoints_m, dtype=float)
    eas = np.asarray(eas_mps, dtype=float)
    ratio, wind = _leg_conditions(p, origin, temperature_offset_k, forecast)
    return _route_timing(polyline_geometry(p), eas, ratio, max_bank_deg, wind, climb_limits)


def _leg_conditions(
    p: np.ndarray, origin: Origin, temperature_offset_k: float, forecast: WindForecast | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The legs' eas2tas ratios at their mean altitudes (n_leg,) and forecast winds (n_leg, 2) or None:
    what the timing of a route needs besides its geometry and items, the same for every airspeed."""
    ratio = eas2tas(leg_mean_alt_amsl_m(p, origin.base_altitude_msl_m), temperature_offset_k)
    return ratio, leg_wind_mps(p, origin, forecast)


def _route_timing(
    geo: PolylineGeometry,
    eas: np.ndarray,
    ratio: np.ndarray,
    max_bank_deg: float,
    wind: np.ndarray | None,
    climb_limits: ClimbLimits | None,
) -> RouteTiming:
    """`route_timing` from what does not depend on the items: the polyline's geometry, the legs' eas2tas
    ratios (n_leg,) and winds (n_leg, 2) or None."""
    tas = eas * ratio
    # The radii are geometry (the still-air fly-by distance at the TAS); only the times feel the wind.
    ideal = fly_by_switch_m(geo, tas, max_bank_deg, TARGET_ACCEPTANCE_RADIUS_M)
    written = np.array([acceptance_radius_m(d) for d in ideal])
    written[0] = written[-1] = TARGET_ACCEPTANCE_RADIUS_M
    path = fly_by_path(geo, tas, max_bank_deg, TARGET_ACCEPTANCE_RADIUS_M, written, wind, climb_limits)
    return RouteTiming(waypoints_m=geo.waypoints_m, eas_mps=eas, tas_mps=tas, acceptance_m=written, path=path)


def route_for_tas(
    waypoints_m: np.ndarray,
    tas_mps: float,
    min_mps: float,
    max_mps: float,
    max_bank_deg: float,
    origin: Origin,
    temperature_offset_k: float,
    forecast: WindForecast | None = None,
    climb_limits: ClimbLimits | None = None,
) -> RouteTiming:
    """The route flown with the EAS items of one common TAS (in the forecast wind, if any)."""
    alt = leg_mean_alt_amsl_m(waypoints_m, origin.base_altitude_msl_m)
    eas = eas_for_tas_mps(tas_mps, alt, temperature_offset_k, min_mps, max_mps)
    return route_timing(waypoints_m, eas, max_bank_deg, origin, temperature_offset_k, forecast, climb_limits)


def solve_route_speed(
    waypoints_m: np.ndarray,
    arrival_s: float,
    min_mps: float,
    max_mps: float,
    max_bank_deg: float,
    origin: Origin,
    temperature_offset_k: float,
    forecast: WindForecast | None = None,
    climb_limits: ClimbLimits | None = None,
) -> tuple[SpeedSolution, RouteTiming]:
    """The common TAS for arrival at `arrival_s` in the forecast wind and the route its rounded EAS
    items fly."""
    p = np.asarray(waypoints_m, dtype=float)
    # What every candidate speed shares: the geometry, the legs' eas2tas ratios and winds.
    ratio, wind = _leg_conditions(p, origin, temperature_offset_k, forecast)
    geo = polyline_geometry(p)
    sol = solve_common_airspeed(
        geo,
        arrival_s,
        min_mps,
        max_mps,
        max_bank_deg,
        TARGET_ACCEPTANCE_RADIUS_M,
        ARDUPLANE_MAX_RADIUS_M,
        leg_wind_mps=wind,
        climb_limits=climb_limits,
    )
    # Nearby speeds often round to the same items (0.01 m/s EAS steps): time each set of items once.
    timed: dict[bytes, RouteTiming] = {}

    def route(v: float) -> RouteTiming:
        eas = _eas_items_mps(v, ratio, min_mps, max_mps)
        key = eas.tobytes()
        if key not in timed:
            timed[key] = _route_timing(geo, eas, ratio, max_bank_deg, wind, climb_limits)
        return timed[key]

    best = route(sol.speed_mps)
    if not sol.feasible:
        return sol, best
    # arrival(v) falls in steps as the rounded items change; bisect for the step nearest to T.
    lo, hi = max(min_mps, sol.speed_mps - _REFINE_SPAN_MPS), min(max_mps, sol.speed_mps + _REFINE_SPAN_MPS)
    candidates = [(sol.speed_mps, best)]
    for _ in range(_REFINE_STEPS):
        mid = round(0.5 * (lo + hi), 6)
        if mid in (lo, hi):
            break
        r = route(mid)
        candidates.append((mid, r))
        if r.path.arrival_s > arrival_s:
            lo = mid
        else:
            hi = mid
    v, best = min(candidates, key=lambda c: (abs(c[1].path.arrival_s - arrival_s), abs(c[0] - sol.speed_mps)))
    return SpeedSolution(v, True, ""), best
