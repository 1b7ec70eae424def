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
    for k in range(n_steps + 1):
        t = k * dt
        if not active or all(f.done for f in flights):
            break
        states = [f.ac.state() for f in active]
        lla = np.array([[s.lat_deg, s.lon_deg, s.alt_msl_m] for s in states])
        xyz = geodetic_to_local(scenario.origin, lla)
        ground = terrain_height_m(scenario.terrain, xyz[:, 0], xyz[:, 1])
        w, sev, inside = wind.sample(xyz)
        still = []
        for i, (f, s) in enumerate(zip(active, states, strict=True)):
            x, y, z = (float(v) for v in xyz[i])
            ap = f.ap
            ok = all(math.isfinite(v) for v in (x, y, z, s.roll_rad, s.pitch_rad, s.tas_mps))
            ctl = ap.update(t, x, y, z, s) if ok else None
            f.rows.append((
                t, *lla[i], x, y, z, s.roll_rad, s.pitch_rad, s.yaw_rad, s.tas_mps, s.groundspeed_mps,
                -s.v_down_mps, s.throttle, *w[i], ap.wp_seq, float(ground[i]),
                np.nan if ap.xtrack_m is None else ap.xtrack_m,
                np.nan if ap.alt_err_m is None else ap.alt_err_m,
                np.nan if ap.speed_err_mps is None else ap.speed_err_mps,
                s.v_north_mps, s.v_east_mps, s.p_radps, s.q_radps, s.r_radps,
                *inside[i],
            ))
            f.failure = _check(f, t, x, y, z, float(ground[i]), s, ok, dt)
            if f.failure is not None:
                continue
            still.append(f)
            if int(sev[i]) != f.severity:
                f.severity = int(sev[i])
                f.ac.set_turbulence(f.severity)
            f.ac.set_wind(float(w[i, 0]), float(w[i, 1]), float(w[i, 2]))
            f.ac.set_controls(ctl.aileron, ctl.elevator, ctl.rudder, ctl.throttle)
            f.ac.step(STEPS_PER_CONTROL)
        active = still
        if progress is not None and k % 200 == 0:
            progress(t)
    else:
        for f in flights:
            if f.failure is None and not f.done:
                r = f.setup.route
                f.failure = (f"{f.setup.name}: did not reach the target (seq {r.target.seq}) within "
                             f"{max_time_s:.0f} s")
    for f in flights:
        if f.failure is None and f.ap is not None and not f.ap.loiter:
            f.failure = f"{f.setup.name}: did not reach the target within {max_time_s:.0f} s"
    return [_trace(f, len(wind.radii_m)) for f in flights]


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


def _trace(f: _Flight, n_zone: int) -> Trace:
    cols = 27 + n_zone
    a = np.array(f.rows, dtype=float).reshape(-1, cols)
    ap = f.ap
    return Trace(
        name=f.setup.name, sysid=f.setup.sysid, t_s=a[:, 0], lla=a[:, 1:4], xyz_m=a[:, 4:7],
        att_rad=a[:, 7:10], tas_mps=a[:, 10], gs_mps=a[:, 11], vz_mps=a[:, 12], throttle=a[:, 13],
        wind_mps=a[:, 14:17], wp_seq=a[:, 17].astype(int), terrain_m=a[:, 18], xtrack_m=a[:, 19],
        alt_err_m=a[:, 20], speed_err_mps=a[:, 21], v_ne_mps=a[:, 22:24], rates_radps=a[:, 24:27],
        inside=a[:, 27:].astype(bool),
        arrival_time_s=None if ap is None else ap.arrived_t_s,
        closest_target_m=math.inf if ap is None else ap.closest_target_m,
        failure=f.failure,
    )
