"""All UAVs on one clock: JSBSim physics at 120 Hz, the autopilots and the wind at 20 Hz.

t = 0 is the release of every UAV at its start point (trimmed in flight). The run ends when every UAV
has arrived at its target (entered the target's acceptance radius) or failed, or at `max_time_s`.
Arrived UAVs keep flying (loitering) until the run ends, so separation is checked to the end.
Nothing that happens in flight raises: terrain contact, stall, loss of control, a waypoint never
reached and an unflyable mission end that UAV's flight with a `failure` sentence.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flightsim.autopilot import Autopilot, gains_for, limits_from_profile
from flightsim.jsbsim_model import PHYSICS_HZ, JsbsimAircraft
from flightsim.route import Route
from flightsim.wind import WindField
from mission.geodesy import geodetic_to_local
from planner.scenario import Profile, Scenario
from planner.terrain import terrain_height_m

CONTROL_HZ = 20.0
STEPS_PER_CONTROL = round(PHYSICS_HZ / CONTROL_HZ)
# Angle of attack beyond which the aircraft counts as stalled (a little below the lift peak).
STALL_ALPHA_RAD = {"cmpio_uav": math.radians(13.0), "c172p": math.radians(16.0)}
DEFAULT_STALL_ALPHA_RAD = math.radians(15.0)
UPSET_ROLL_RAD = math.radians(80.0)
UPSET_PITCH_RAD = math.radians(50.0)
PERSIST_S = 1.0  # a stall or upset must last this long to count
FIX_EVERY = 20  # control steps between exact geodetic fixes (see _LocalFix)
GROUND_EVERY = 4  # control steps between terrain-contact checks (5 Hz)


@dataclass(frozen=True)
class UavSetup:
    name: str
    sysid: int
    aircraft: str
    profile: Profile
    route: Route | None  # None: the mission could not be interpreted (`route_error` says why)
    seed: int
    route_error: str = ""


@dataclass
class Trace:
    """One UAV's flight, sampled at the control rate. Arrays: (k,) or (k, 3)."""

    name: str
    sysid: int
    t_s: np.ndarray
    lla: np.ndarray  # lat_deg, lon_deg, alt_msl_m
    xyz_m: np.ndarray  # local frame
    att_rad: np.ndarray  # roll, pitch, yaw
    tas_mps: np.ndarray
    gs_mps: np.ndarray
    vz_mps: np.ndarray  # climb rate
    throttle: np.ndarray
    wind_mps: np.ndarray  # east, north, up
    wp_seq: np.ndarray
    terrain_m: np.ndarray  # terrain height under the aircraft (local z)
    v_ne_mps: np.ndarray  # (k, 2) ground velocity north, east
    rates_radps: np.ndarray  # (k, 3) body rates p, q, r
    inside: np.ndarray  # (k, n_zone) bool
    xtrack_m: np.ndarray  # NaN while loitering
    alt_err_m: np.ndarray
    speed_err_mps: np.ndarray
    arrival_time_s: float | None
    closest_target_m: float
    failure: str | None
    # Terrain clearance is checked from this time on: a real launch starts on the ground, so the
    # climb-out (until the takeoff item completes) is not held to min_clearance_m.
    airborne_from_s: float = -math.inf

    @property
    def reached_target(self) -> bool:
        return self.arrival_time_s is not None


class _Flight:
    """Bookkeeping of one UAV during the run."""

    def __init__(self, setup: UavSetup, dt_s: float) -> None:
        self.setup = setup
        self.failure: str | None = None
        self.ap: Autopilot | None = None
        self.ac: JsbsimAircraft | None = None
        self.rows: list[tuple] = []
        self.stall_s = 0.0
        self.upset_s = 0.0
        self.severity = -1
        self.alpha_stall = STALL_ALPHA_RAD.get(setup.aircraft, DEFAULT_STALL_ALPHA_RAD)
        if setup.route is None:
            self.failure = f"{setup.name}: mission cannot be flown: {setup.route_error}"
            return
        r, p = setup.route, setup.profile
        self.ac = JsbsimAircraft(setup.aircraft, seed=setup.seed)
        trim = self.ac.init_in_flight(r.start_lla[0], r.start_lla[1], r.start_lla[2],
                                      r.initial_heading_rad, r.initial_speed_mps)
        if not trim.ok:
            self.failure = (f"{setup.name}: mission cannot be flown: {setup.aircraft} does not trim at "
                            f"{r.initial_speed_mps:.1f} m/s, {r.start_lla[2]:.0f} m MSL")
            return
        lim = limits_from_profile(p.max_bank_deg, p.max_climb_deg, p.max_dive_deg, p.min_mps, p.max_mps)
        self.ap = Autopilot(r, lim, gains_for(setup.aircraft), dt_s, trim.throttle, trim.pitch_rad)

    @property
    def done(self) -> bool:
        return self.failure is not None or (self.ap is not None and self.ap.loiter)


def simulate(setups: list[UavSetup], scenario: Scenario, wind: WindField, max_time_s: float,
             progress: Callable[[float], None] | None = None) -> list[Trace]:
    """Fly every UAV; returns one Trace per setup, in order."""
    dt = 1.0 / CONTROL_HZ
    flights = [_Flight(s, dt) for s in setups]
    active = [f for f in flights if f.failure is None]
    n_steps = math.ceil(max_time_s / dt)
    fix = _LocalFix(scenario)
    for k in range(n_steps + 1):
        t = k * dt
        if not active or all(f.done for f in flights):
            break
        states = [f.ac.state() for f in active]
        if k % FIX_EVERY == 0:
            fix.refresh(active, states)
        fresh_ground = k % GROUND_EVERY == 0
        if fresh_ground:
            xy = np.array([fix.local(f, s)[:2] for f, s in zip(active, states, strict=True)])
            ground = terrain_height_m(scenario.terrain, xy[:, 0], xy[:, 1])
        still = []
        for i, (f, s) in enumerate(zip(active, states, strict=True)):
            x, y, z = fix.local(f, s)
            ap = f.ap
            ok = all(math.isfinite(v) for v in (x, y, z, s.roll_rad, s.pitch_rad, s.tas_mps))
            ctl = ap.update(t, x, y, z, s) if ok else None
            we, wn, wu, sev = wind.sample_point(x, y, z) if ok else (0.0, 0.0, 0.0, 0)
            f.rows.append((
                t, s.lat_deg, s.lon_deg, s.alt_msl_m, s.roll_rad, s.pitch_rad, s.yaw_rad, s.tas_mps,
                s.groundspeed_mps, -s.v_down_mps, s.throttle, we, wn, wu, ap.wp_seq,
                math.nan if ap.xtrack_m is None else ap.xtrack_m,
                math.nan if ap.alt_err_m is None else ap.alt_err_m,
                math.nan if ap.speed_err_mps is None else ap.speed_err_mps,
                s.v_north_mps, s.v_east_mps, s.p_radps, s.q_radps, s.r_radps,
            ))
            f.failure = _check(f, t, x, y, z, float(ground[i]) if fresh_ground else -math.inf, s, ok, dt)
            if f.failure is not None:
                continue
            still.append(f)
            if sev != f.severity:
                f.severity = sev
                f.ac.set_turbulence(sev)
            f.ac.set_wind(we, wn, wu)
            f.ac.set_controls(ctl.aileron, ctl.elevator, ctl.rudder, ctl.throttle)
            f.ac.step(STEPS_PER_CONTROL)
        active = still
        if progress is not None and k % 200 == 0:
            progress(t)
    for f in flights:
        if f.failure is None and f.ap is not None and not f.ap.loiter:
            f.failure = f"{f.setup.name}: did not reach the target within {max_time_s:.0f} s"
    return [_trace(f, scenario, wind) for f in flights]


def _check(f: _Flight, t: float, x: float, y: float, z: float, ground: float, s, ok: bool,
           dt: float) -> str | None:
    name, ap = f.setup.name, f.ap
    if not ok:
        return f"{name}: loss of control at t = {t:.1f} s (the flight dynamics diverged)"
    if z <= ground:
        return f"{name}: terrain contact at t = {t:.1f} s at ({x:.0f}, {y:.0f}) m, ground {ground:.0f} m"
    f.stall_s = f.stall_s + dt if (s.alpha_rad > f.alpha_stall or
                                   s.tas_mps < 0.7 * f.setup.profile.min_mps) else 0.0
    if f.stall_s >= PERSIST_S:
        return (f"{name}: stall at t = {t:.1f} s (alpha {math.degrees(s.alpha_rad):.1f} deg, "
                f"airspeed {s.tas_mps:.1f} m/s)")
    f.upset_s = f.upset_s + dt if (abs(s.roll_rad) > UPSET_ROLL_RAD or
                                   abs(s.pitch_rad) > UPSET_PITCH_RAD) else 0.0
    if f.upset_s >= PERSIST_S:
        return (f"{name}: loss of control at t = {t:.1f} s (roll {math.degrees(s.roll_rad):.0f} deg, "
                f"pitch {math.degrees(s.pitch_rad):.0f} deg)")
    if ap.timed_out:
        wp = ap.route.waypoints[ap.idx]
        return f"{name}: waypoint seq {wp.seq} never reached (leg time-out at t = {t:.1f} s)"
    if ap.target_missed:
        return (f"{name}: passed the target (seq {ap.route.target.seq}) without entering its "
                f"{ap.route.target.radius_m:.0f} m acceptance radius (closest {ap.closest_target_m:.0f} m)")
    return None


def _trace(f: _Flight, scenario: Scenario, wind: WindField) -> Trace:
    """Arrays of the recorded rows; the local position, the terrain under it and the wind-zone flags
    are recomputed here with the exact WGS84 conversion for every sample."""
    a = np.array(f.rows, dtype=float).reshape(-1, 23)
    lla = a[:, 1:4]
    xyz = geodetic_to_local(scenario.origin, lla) if len(a) else np.zeros((0, 3))
    ap = f.ap
    return Trace(
        name=f.setup.name, sysid=f.setup.sysid, t_s=a[:, 0], lla=lla, xyz_m=xyz,
        att_rad=a[:, 4:7], tas_mps=a[:, 7], gs_mps=a[:, 8], vz_mps=a[:, 9], throttle=a[:, 10],
        wind_mps=a[:, 11:14], wp_seq=a[:, 14].astype(int),
        terrain_m=terrain_height_m(scenario.terrain, xyz[:, 0], xyz[:, 1]), xtrack_m=a[:, 15],
        alt_err_m=a[:, 16], speed_err_mps=a[:, 17], v_ne_mps=a[:, 18:20], rates_radps=a[:, 20:23],
        inside=wind.inside(xyz),
        arrival_time_s=None if ap is None else ap.arrived_t_s,
        closest_target_m=math.inf if ap is None else ap.closest_target_m,
        failure=f.failure,
    )


class _LocalFix:
    """Local position of each aircraft in the loop: the exact WGS84 conversion at a fix, refreshed
    every FIX_EVERY control steps for all aircraft in one call, and its Jacobian (by differences of
    1e-4 deg) in between. Over 1 s (50 m) the linearisation error is below 1 mm."""

    def __init__(self, scenario: Scenario) -> None:
        self.origin = scenario.origin
        self.base_m = scenario.origin.base_altitude_msl_m
        self.fix: dict[int, tuple[float, ...]] = {}

    def refresh(self, flights: list[_Flight], states: list) -> None:
        d = 1e-4
        rows = []
        for s in states:
            rows += [(s.lat_deg, s.lon_deg, self.base_m), (s.lat_deg + d, s.lon_deg, self.base_m),
                     (s.lat_deg, s.lon_deg + d, self.base_m)]
        xyz = geodetic_to_local(self.origin, np.array(rows))
        for i, (f, s) in enumerate(zip(flights, states, strict=True)):
            p0, pl, po = xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]
            self.fix[id(f)] = (s.lat_deg, s.lon_deg, float(p0[0]), float(p0[1]),
                               float(pl[0] - p0[0]) / d, float(po[0] - p0[0]) / d,
                               float(pl[1] - p0[1]) / d, float(po[1] - p0[1]) / d)

    def local(self, f: _Flight, s) -> tuple[float, float, float]:
        lat0, lon0, x0, y0, xl, xo, yl, yo = self.fix[id(f)]
        dl, do = s.lat_deg - lat0, s.lon_deg - lon0
        return x0 + xl * dl + xo * do, y0 + yl * dl + yo * do, s.alt_msl_m - self.base_m
