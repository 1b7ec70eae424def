"""Timing model: the path a fixed wing actually flies through a waypoint polyline, and the airspeeds
that bring it to the target at the planned time.

Model (also in docs/model.md, "Timing"):

- t = 0 is the route start: the UAV passes the first point, heading along the first leg, already at
  the first leg's airspeed (the mission's hold and run-in bring it there). Speeds are true airspeeds
  (mission.route_timing derives them from the EAS items written). The planner avoids the wind zones;
  the air moves with the forecast wind (`leg_wind_mps`, one steady vector per leg in local (x, y)
  components, the forecast at the leg's mean altitude turned into the local frame at the leg's middle
  by mission.route_timing; none: still air).
- Wind (planner.world.wind_triangle): the path is a fixed ground track (L1 tracks the ground path) flown at
  the leg's TAS. A straight piece of horizontal length h takes h / ground speed, the along-track
  ground speed sqrt(V_h² − w_cross²) + w_along of the horizontal airspeed V_h (the aircraft crabs into
  the crosswind), V_h from V_h² + (g·γ)² = V² on a grade γ: the climb rate is the ground speed's
  (`climbing_ground_speed_mps`; V / sqrt(1 + γ²) in still air). An arc keeps its still-air geometry
  (radius from the TAS and max_bank) and is flown at the same TAS: its time integrates the ground speed
  over the track direction, t = ∫ r dχ / g(χ) (midpoint rule, ARC_NODES nodes per half arc; each half takes its own
  leg's wind and grade). Flying a ground-fixed circle in wind needs more bank where the ground speed is
  highest (g²/(g·r) instead of V²/(g·r)); `bank_required_deg` stays the still-air value. In still air
  every time is the still-air expression, bit for bit.
- At every interior waypoint k the aircraft flies a fly-by turn: a circular arc (in the horizontal
  plane) of radius r = V²/(g·tan(max_bank)) tangent to both legs. It starts turning at the switch
  distance d = r·tan(Δχ/2) before the waypoint (Δχ: horizontal heading change) and leaves the arc
  d after it. The arc is r·Δχ long instead of 2d, so the flown path is shorter than the polyline.
  If two switch distances do not fit on the leg between them, both are scaled down (the turn then
  needs more bank than max_bank; the schedule reports the bank required).
- Climb is included: every piece of a leg is flown along the leg's grade, so a horizontal length h
  on a leg with grade γ = Δz/h_leg counts as h·sqrt(1 + γ²); each half of an arc takes the grade of
  its own leg. Where the profile states the autopilot's climb and sink rates (`climb_limits`), a leg
  steeper than they allow is flown on the rate-limited profile instead (mission.vertical_profile),
  and its mean sqrt(1 + grade²) replaces the planned one.
- A speed for leg k (waypoint k -> k+1) applies from the moment waypoint k is reached (the start of
  its arc; that is where ArduPlane runs a DO_CHANGE_SPEED placed just before waypoint k+1), so the arc
  at k is flown at leg k's speed and with leg k's turn radius.
- ArduPlane caps the acceptance radius at 255 m (`max_switch_m`). Where the fly-by distance is larger,
  the aircraft switches later: it flies the same arc shifted along the incoming leg, ends outside
  the outgoing track and rejoins it with an S-turn of two arcs of the same radius (a late turn).
- A waypoint is *reached* at the start of its arc (where the autopilot switches); the target is
  reached (arrival) when the aircraft enters its acceptance circle, `target_radius_m` before it
  along the last leg.

Arrays: `waypoints_m` is (n_wp, 3) local [x, y, z], start first and target last; per-leg arrays are
(n_wp - 1,); per-waypoint arrays are (n_wp,) with 0 at the start and the target where a turn has no
meaning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mission.polyline_geometry import ARC_NODES, PolylineGeometry, polyline_geometry
from mission.rounded_root import bisection_root
from mission.vertical_profile import ClimbLimits, flown_profile
from planner.world.wind_triangle import climbing_ground_speed_mps

G_MPS2 = 9.80665
# arrival(V) is monotone beyond this (its floating-point noise is ~1e-12 s, ~1e-13 m/s of V).
_MONOTONE_MARGIN_MPS = 1e-8


def turn_radius_m(speed_mps: np.ndarray | float, max_bank_deg: float) -> np.ndarray:
    """Radius of a coordinated level turn at the given airspeed and bank: V²/(g·tan(bank))."""
    return np.asarray(speed_mps, dtype=float) ** 2 / (G_MPS2 * math.tan(math.radians(max_bank_deg)))


@dataclass(frozen=True)
class FlownPath:
    """The fly-by path through a polyline at given per-leg airspeeds; see the module docstring."""

    speeds_mps: np.ndarray  # (n_leg,)
    turn_deg: np.ndarray  # (n_wp,) horizontal heading change at each waypoint
    turn_radius_m: np.ndarray  # (n_wp,) radius actually flown (smaller than r_turn if the turn is tight)
    fly_by_switch_m: np.ndarray  # (n_wp,) where an ideal fly-by would start turning, before the waypoint
    switch_m: np.ndarray  # (n_wp,) where the turn starts: fly-by distance capped at max_switch_m; target: radius
    late_turn_extra_m: np.ndarray  # (n_wp,) horizontal length a capped (late) turn adds to the ideal fly-by
    bank_required_deg: np.ndarray  # (n_wp,) bank needed for the flown radius at the leg speed
    leg_flown_m: np.ndarray  # (n_leg,) 3D length flown from reaching wp k to reaching wp k+1
    eta_s: np.ndarray  # (n_wp,) time each waypoint is reached (start: 0; target: arrival); inf: unflyable
    polyline_length_m: float  # 3D length of the polyline
    ground_speed_mps: np.ndarray  # (n_leg,) horizontal along-track ground speed on each leg's straight part
    wind_mps: np.ndarray  # (n_leg, 2) wind (east, north) each leg is flown in

    @property
    def flown_length_m(self) -> float:
        """3D length flown from the release to the arrival at the target's acceptance circle."""
        return float(self.leg_flown_m.sum())

    @property
    def arrival_s(self) -> float:
        return float(self.eta_s[-1])


def fly_by_path(
    waypoints_m: np.ndarray | PolylineGeometry,
    speeds_mps: np.ndarray,
    max_bank_deg: float,
    target_radius_m: float,
    max_switch_m: float | np.ndarray = math.inf,
    leg_wind_mps: np.ndarray | None = None,
    climb_limits: ClimbLimits | None = None,
) -> FlownPath:
    """The flown path and its timing for per-leg true airspeeds `speeds_mps` (n_leg,). `max_switch_m` caps
    the distance at which the autopilot switches to the next leg (ArduPlane: 255 m), one number or one per
    waypoint (n_wp,): the acceptance radii written. `leg_wind_mps` (n_leg, 2): the wind each leg is flown
    in (None: still air). `climb_limits`: the autopilot's climb and sink rates; a leg steeper than they
    allow is timed along the rate-limited profile it is flown on (mission.vertical_profile; None: every
    leg is flown along its planned grade). `waypoints_m` may also be the polyline's geometry
    (mission.polyline_geometry), for callers that time one route at many speeds."""
    geo = polyline_geometry(waypoints_m)  # a geometry passes through as it is
    v = np.broadcast_to(np.asarray(speeds_mps, dtype=float), (len(geo.waypoints_m) - 1,)).copy()
    p, h, turn = geo.waypoints_m, geo.horizontal_m, geo.turn_rad
    # The slope the legs are flown on: the planned grade, or the rate-limited profile's.
    slope = geo.geometric_slope if climb_limits is None else flown_profile(p, v, climb_limits).slope
    n_wp = len(p)
    fly_by = _fly_by_m(geo, v, max_bank_deg, target_radius_m)
    flown_radius = np.where(turn > 0, fly_by / np.tan(np.maximum(turn, 1e-300) / 2.0), 0.0)
    flown_radius[[0, -1]] = 0.0
    bank = np.zeros(n_wp)
    inner = flown_radius[1:-1]
    tan_bank = v[1:] ** 2 / (G_MPS2 * np.maximum(inner, 1e-300))
    bank[1:-1] = np.where(inner > 0, np.degrees(np.arctan(tan_bank)), 0.0)
    # The autopilot switches at the acceptance radius; capped below the fly-by distance, the turn starts
    # `late` metres later. The same arc, shifted by `late` along the incoming leg, ends late*sin(turn)
    # outside the outgoing track and late*cos(turn) further along it; an S-turn of two arcs of the same
    # radius, each through phi with 1 - cos(phi) = offset / 2r, brings the aircraft back onto the track.
    switch = np.minimum(fly_by, max_switch_m)
    switch[-1] = fly_by[-1]
    late = fly_by - switch
    offset = late * np.sin(turn)
    r_safe = np.maximum(flown_radius, 1e-300)
    phi = np.where(late > 0, np.arccos(np.clip(1.0 - offset / (2.0 * r_safe), -1.0, 1.0)), 0.0)
    s_turn = 2.0 * flown_radius * phi  # length of the S-turn
    s_along = 2.0 * flown_radius * np.sin(phi)  # along-track distance it covers
    rejoin = fly_by + late * np.cos(turn) + s_along  # where the outgoing track is rejoined, from the wp
    late_extra = late * (1.0 - np.cos(turn)) + s_turn - s_along
    half_arc = flown_radius * turn / 2.0
    # Horizontal straight part of each leg; 0 only when the legs are too short for the turns (reported).
    straight = np.maximum(h - rejoin[:-1] - switch[1:], 0.0)
    # Time leg k: the whole arc at k (first half on leg k-1's grade, second on leg k's), the S-turn of a
    # late turn at k, and the straight part of leg k.
    arc_3d = np.zeros(n_wp)
    arc_3d[1:-1] = half_arc[1:-1] * (slope[:-1] + slope[1:])
    leg_flown = arc_3d[:-1] + (s_turn[:-1] + straight) * slope
    track = geo.track  # (n_leg, 2) east, north
    wind = np.zeros((len(v), 2)) if leg_wind_mps is None else np.asarray(leg_wind_mps, dtype=float).reshape(-1, 2)
    if not wind.any():
        eta = np.concatenate([[0.0], np.cumsum(leg_flown / v)])
        ground = v / slope
    else:
        grade = np.sqrt(np.maximum(slope * slope - 1.0, 0.0))  # |dz| per horizontal metre, as flown
        ground = climbing_ground_speed_mps(v, grade, track, wind)
        straight_s = (s_turn[:-1] + straight) / ground
        arc_s = _arc_times_s(geo, flown_radius, v, grade, wind)
        leg_s = np.where(np.isnan(ground), np.inf, arc_s[:-1] + straight_s)
        eta = np.concatenate([[0.0], np.cumsum(leg_s)])
    return FlownPath(
        speeds_mps=v,
        turn_deg=np.degrees(turn),
        turn_radius_m=flown_radius,
        fly_by_switch_m=fly_by,
        switch_m=switch,
        late_turn_extra_m=late_extra,
        bank_required_deg=bank,
        leg_flown_m=leg_flown,
        eta_s=eta,
        polyline_length_m=geo.polyline_length_m,
        ground_speed_mps=np.where(np.isnan(ground), 0.0, ground),
        wind_mps=wind,
    )


def fly_by_switch_m(
    waypoints_m: np.ndarray | PolylineGeometry, speeds_mps: np.ndarray, max_bank_deg: float, target_radius_m: float
) -> np.ndarray:
    """`fly_by_path(...).fly_by_switch_m` (n_wp,) alone: where an ideal fly-by starts turning before each
    waypoint at per-leg TAS `speeds_mps` (n_leg,), fitted on short legs; the target: `target_radius_m`.
    It depends neither on the switch cap nor on the wind (the written radii are geometry)."""
    geo = polyline_geometry(waypoints_m)
    v = np.broadcast_to(np.asarray(speeds_mps, dtype=float), (len(geo.waypoints_m) - 1,)).copy()
    return _fly_by_m(geo, v, max_bank_deg, target_radius_m)


def _fly_by_m(geo: PolylineGeometry, v: np.ndarray, max_bank_deg: float, target_radius_m: float) -> np.ndarray:
    """The fly-by distances (n_wp,) at TAS v (n_leg,): r·tan(Δχ/2), both ends of a leg too short for
    them scaled down together."""
    h, turn = geo.horizontal_m, geo.turn_rad
    n_wp = len(turn)
    radius = np.zeros(n_wp)
    radius[1:-1] = turn_radius_m(v[1:], max_bank_deg)  # the arc at k is flown at leg k's speed
    ideal = radius * np.tan(turn / 2.0)
    ideal[-1] = target_radius_m
    # Fit the switch distances on each leg: scale both ends of a leg that is too short for them.
    fit = np.minimum(1.0, h / np.maximum(ideal[:-1] + ideal[1:], 1e-300))  # (n_leg,)
    scale = np.ones(n_wp)
    scale[1:-1] = np.minimum(fit[:-1], fit[1:])
    scale[-1] = fit[-1]
    return ideal * scale


def _arc_times_s(
    geo: PolylineGeometry, radius: np.ndarray, v: np.ndarray, grade: np.ndarray, wind: np.ndarray
) -> np.ndarray:
    """Time (n_wp,) of the arc at every interior waypoint k in wind: ∫ r dχ / g(χ) over each half, the
    first half (track from leg k-1's heading to the middle) on leg k-1's grade and wind, the second on
    leg k's, both at leg k's TAS; +inf where the track cannot be held. radius (n_wp,), v and grade
    (n_leg,), wind (n_leg, 2); the turns and the tracks along the arcs from the geometry."""
    turn = geo.turn_rad
    n_wp = len(radius)
    out = np.zeros(n_wp)
    if n_wp < 3:
        return out
    total = np.zeros(n_wp - 2)
    for track, leg in zip(geo.arc_tracks, (np.arange(n_wp - 2), np.arange(1, n_wp - 1)), strict=True):
        g = climbing_ground_speed_mps(v[1:, None], grade[leg][:, None], track, wind[leg][:, None, :])  # leg k's TAS
        ds = (radius[1:-1] * turn[1:-1] * 0.5 / ARC_NODES)[:, None]  # horizontal length per node
        with np.errstate(invalid="ignore"):
            piece = np.where(ds > 0, ds / g, 0.0)
        total += np.where(np.isnan(piece), np.inf, piece).sum(-1)
    out[1:-1] = total
    return out


@dataclass(frozen=True)
class SpeedSolution:
    speed_mps: float  # one common airspeed for every leg
    feasible: bool  # False: no speed within [min, max] meets the arrival time; speed is clamped
    reason: str  # why not feasible ("" if feasible)


def solve_common_airspeed(
    waypoints_m: np.ndarray | PolylineGeometry,
    arrival_s: float,
    min_mps: float,
    max_mps: float,
    max_bank_deg: float,
    target_radius_m: float,
    max_switch_m: float = math.inf,
    decimals: int = 6,
    leg_wind_mps: np.ndarray | None = None,
    climb_limits: ClimbLimits | None = None,
) -> SpeedSolution:
    """The common airspeed V that makes the fly-by path arrive at `arrival_s`.

    arrival(V) = flown_length(V) / V decreases with V: the flown length changes by metres per m/s (wider
    turns cut more; capped turns get later), the time by flown_length / V² (about 12 s per m/s for a
    30 km path at 50 m/s); bisection on [min, max] finds the root (mission.rounded_root: the same rounded
    answer from a handful of evaluations instead of ~50). V is rounded to `decimals` (the
    precision written to the mission files) so the schedule predicts the flight of the file. In wind
    (`leg_wind_mps`, n_leg x 2) the ground speed rises with V on every piece, so the arrival still falls
    with V; a path the wind does not let the aircraft fly even at `max_mps` arrives at +inf."""

    geo = polyline_geometry(waypoints_m)  # the same at every speed

    def arrival(speed: float) -> float:
        path = fly_by_path(
            geo, np.array([speed]), max_bank_deg, target_radius_m, max_switch_m, leg_wind_mps, climb_limits
        )
        return path.arrival_s

    slowest, fastest = arrival(min_mps), arrival(max_mps)
    if not math.isfinite(fastest):
        return SpeedSolution(
            max_mps,
            False,
            f"the forecast wind does not let it hold its track even at max_mps "
            f"({max_mps:g} m/s): crosswind or headwind at or above the airspeed",
        )
    if arrival_s > slowest:
        return SpeedSolution(
            min_mps,
            False,
            f"arrival at {arrival_s:.1f} s needs less than min_mps ({min_mps:g} m/s arrives at {slowest:.1f} s, "
            f"{arrival_s - slowest:.1f} s early)",
        )
    if arrival_s < fastest:
        return SpeedSolution(
            max_mps,
            False,
            f"arrival at {arrival_s:.1f} s needs more than max_mps ({max_mps:g} m/s arrives at {fastest:.1f} s, "
            f"{fastest - arrival_s:.1f} s late)",
        )
    root = bisection_root(arrival, arrival_s, min_mps, max_mps, slowest, fastest, decimals, _MONOTONE_MARGIN_MPS)
    speed = min(max(root, min_mps), max_mps)
    return SpeedSolution(speed, True, "")
