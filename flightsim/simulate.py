"""All UAVs on one clock: JSBSim physics at 120 Hz, the autopilots and the wind at 20 Hz.

The clock is the route clock: t = 0 is the common route start (every UAV should pass its route start
S then). A UAV with a hold (mission.build's layout) begins airborne on its hold circle at its own
`start.start_time_s` < 0, trimmed at the hold EAS, and is phase-locked and released by
flightsim/groundstation/release.py; a plain mission begins at t = 0 at its start point. Every sample time is a
whole multiple of the control step, so the traces of all UAVs share one grid.

The run ends `loiter_check_s` after the last arrival once every UAV has arrived or failed (the UAVs
keep flying their end loiters, so separation is checked over them), or at `max_time_s`.
With a `keeper` (cmpio fly --keep-schedule) the ground station runs flightsim.groundstation.keeper per UAV
from S to the arrival, as the SITL worker does: on the route clock, leg = the waypoint being flown
to; its EAS command replaces the speed in force (a DO_CHANGE_SPEED sent in flight) until the next
waypoint's own speed item, which the keeper answers at once.
Nothing that happens in flight raises: terrain contact, stall, loss of control, a hold never left, a
waypoint never reached and an unflyable mission end that UAV's flight with a `failure` sentence.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flightsim.autopilot import Autopilot, gains_for, limits_from_profile
from flightsim.jsbsim_model import PHYSICS_HZ, JsbsimAircraft
from flightsim.keeper_setup import KeeperSetup
from flightsim.l1 import G_MPS2, L1Controller
from flightsim.navigator import HoldStart, Navigator
from flightsim.route import Route
from flightsim.speed_demand import SpeedDemand
from flightsim.vehicle_params import VehicleParams
from flightsim.wind import WindField
from planner.world.atmosphere import eas2tas_at
from planner.world.geodesy import geodetic_to_local, geodetic_to_local_en, local_to_geodetic
from planner.world.scenario import Profile, Scenario
from planner.world.terrain import terrain_height_m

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
LOITER_CHECK_S = 120.0  # as the SITL engine (flightsim/ardupilot/engine.py)


@dataclass(frozen=True)
class UavSetup:
    name: str
    sysid: int
    aircraft: str
    profile: Profile
    route: Route | None  # None: the mission could not be interpreted (`route_error` says why)
    seed: int
    route_error: str = ""
    params: VehicleParams | None = None  # None: plane-jet defaults with the profile's limits
    start: HoldStart | None = None  # the hold start (hold layout), drawn per run
    target_radius_m: float | None = None  # the arrival radius (schedule); None: the target's param2
    temperature_offset_k: float = 0.0
    keeper: KeeperSetup | None = None  # the ground station keeps the schedule (None: the mission alone)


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
    xtrack_m: np.ndarray  # NaN off the route legs (hold, end loiter)
    alt_err_m: np.ndarray
    speed_err_mps: np.ndarray
    arrival_time_s: float | None
    closest_target_m: float
    failure: str | None
    # Terrain clearance is checked from this time on: a real launch starts on the ground, so the
    # climb-out (until the takeoff item completes) is not held to min_clearance_m.
    airborne_from_s: float = -math.inf
    reached_s: dict[int, float] = field(default_factory=dict)  # NAV_WAYPOINT seq -> completion time
    released_s: float | None = None
    release_error_s: float | None = None

    @property
    def reached_target(self) -> bool:
        return self.arrival_time_s is not None


def _params(setup: UavSetup) -> VehicleParams:
    if setup.params is not None:
        return setup.params
    return VehicleParams(
        roll_limit_deg=setup.profile.max_bank_deg,
        airspeed_min_eas_mps=None,
        airspeed_max_eas_mps=None,
        airspeed_cruise_eas_mps=None,
    )


class _Flight:
    """Bookkeeping of one UAV during the run: aircraft, navigator, speed demand, inner loops."""

    def __init__(self, setup: UavSetup, scenario: Scenario, dt_s: float) -> None:
        self.setup = setup
        self.failure: str | None = None
        self.ap: Autopilot | None = None
        self.nav: Navigator | None = None
        self.ac: JsbsimAircraft | None = None
        self.rows: list[tuple] = []
        self.stall_s = 0.0
        self.upset_s = 0.0
        self.severity = -1
        self.closest_target_m = math.inf
        self.alpha_stall = STALL_ALPHA_RAD.get(setup.aircraft, DEFAULT_STALL_ALPHA_RAD)
        st = setup.start
        self.start_time_s = st.start_time_s if st is not None else 0.0
        if setup.route is None:
            self.failure = f"{setup.name}: mission cannot be flown: {setup.route_error}"
            return
        r, p, dtemp = setup.route, setup.profile, setup.temperature_offset_k
        if r.hold is not None and st is None:
            self.failure = (
                f"{setup.name}: mission cannot be flown: it has a hold but its schedule has no "
                f"start block (run `cmpio mission` again)"
            )
            return
        if st is not None and r.hold is not None:
            # On the hold circle at the drawn phase, heading along it in the hold direction.
            cx, cy, cz = r.hold.xyz_m
            rad = r.hold.radius_m
            x0, y0 = cx + rad * math.sin(st.phase_rad), cy + rad * math.cos(st.phase_rad)
            lat, lon, alt = (float(v) for v in local_to_geodetic(scenario.origin, np.array([[x0, y0, cz]]))[0])
            heading = (st.phase_rad + r.hold.direction * 0.5 * math.pi) % (2 * math.pi)
            eas = r.hold.eas_mps
        else:
            lat, lon, alt = r.start_lla
            heading, eas = r.initial_heading_rad, r.initial_eas_mps
        tas = eas * eas2tas_at(alt, dtemp)
        self.ac = JsbsimAircraft(setup.aircraft, seed=setup.seed, temperature_offset_k=dtemp)
        trim = self.ac.init_in_flight(lat, lon, alt, heading, tas)
        if not trim.ok:
            self.failure = (
                f"{setup.name}: mission cannot be flown: {setup.aircraft} does not trim at "
                f"{tas:.1f} m/s, {alt:.0f} m MSL"
            )
            return
        vp = _params(setup)
        lim = limits_from_profile(vp.roll_limit_deg, p.max_climb_deg, p.max_dive_deg, p.min_mps, p.max_mps)
        self.ap = Autopilot(lim, gains_for(setup.aircraft), dt_s, trim.throttle, trim.pitch_rad, tas)
        self.l1 = L1Controller(vp.navl1_period_s, vp.navl1_damping, vp.navl1_xtrack_i, dt_s)
        radius = setup.target_radius_m if setup.target_radius_m is not None else (r.target.acceptance_m or 20.0)
        self.nav = Navigator(r, vp, self.l1, st if r.hold is not None else None, radius, setup.name)
        self.speed = SpeedDemand(
            vp.tecs_clmb_max_mps,
            vp.tecs_sink_min_mps,
            dt_s,
            dtemp,
            vp.airspeed_min_eas_mps,
            vp.airspeed_max_eas_mps,
            p.min_mps,
            p.max_mps,
        )
        self.base_m = scenario.origin.base_altitude_msl_m
        self.target_xy = r.target.xyz_m[:2]
        self.dtemp = dtemp
        self.keeper = setup.keeper.new() if setup.keeper is not None else None

    def control(self, t: float, x: float, y: float, z: float, s):
        """One control step: navigation, speed demand, inner loops; the recorded row."""
        nav, ap = self.nav, self.ap
        alt_m = z + self.base_m
        k = eas2tas_at(alt_m, self.dtemp)  # once: the speed demand needs the same
        d = nav.step(t, x, y, z, s.v_east_mps, s.v_north_mps, s.yaw_rad, k)
        if self.keeper is not None and nav.phase == "route" and nav.arrival.arrival_s is None:
            leg = self.setup.keeper.leg(nav.wp_seq)
            cmd = self.keeper.update(t, x, y, leg) if leg is not None else None
            if cmd is not None and cmd.eas_mps is not None:
                nav.eas_mps = cmd.eas_mps
                d = d._replace(eas_mps=cmd.eas_mps)
        tas_dem = self.speed.update(d.eas_mps, alt_m, s.tas_mps, k)
        bank = math.cos(s.pitch_rad) * math.atan(d.lat_acc_mps2 / G_MPS2)  # l1.bank_from_lat_acc_rad
        ctl = ap.update(bank, d.h_dem_m, d.hdot_ff_mps, tas_dem, self.speed.rate_mps2, z, s)
        if nav.phase == "route":
            tx, ty = self.target_xy
            dist = math.hypot(tx - x, ty - y)
            if dist < self.closest_target_m:  # min(closest, dist)
                self.closest_target_m = dist
        errs = (self.l1.xtrack_m, ap.alt_err_m, ap.speed_err_mps) if d.on_route else (math.nan, math.nan, math.nan)
        return ctl, errs

    @property
    def arrival_s(self) -> float | None:
        return None if self.nav is None else self.nav.arrival.arrival_s


def simulate(
    setups: list[UavSetup],
    scenario: Scenario,
    wind: WindField,
    max_time_s: float,
    progress: Callable[[float], None] | None = None,
    loiter_check_s: float = LOITER_CHECK_S,
) -> list[Trace]:
    """Fly every UAV; returns one Trace per setup, in order. `max_time_s` is on the route clock."""
    dt = 1.0 / CONTROL_HZ
    flights = [_Flight(s, scenario, dt) for s in setups]
    waiting = sorted((f for f in flights if f.failure is None), key=lambda f: f.start_time_s)
    starts = {id(f): math.ceil(round(f.start_time_s / dt, 6)) for f in waiting}
    n_begin = min(starts.values(), default=0)
    n_end = math.ceil(max_time_s / dt)
    active: list[_Flight] = []
    fix = _LocalFix(scenario)
    above = _AboveTerrain(scenario)
    end_s: float | None = None  # the run's end once every UAV has arrived or failed
    for n in range(n_begin, n_end + 1):
        t = n * dt
        while waiting and starts[id(waiting[0])] <= n:
            active.append(waiting.pop(0))
            fix.fix.clear()  # a new aircraft: refresh every fix now
        if not active and not waiting:
            break
        # Once every UAV has arrived or failed it stays so (and the last arrival with it): asked until then.
        if end_s is None and not waiting:
            for f in flights:  # all(...) written out: asked at every step until the end is known
                if f.failure is None and f.arrival_s is None:
                    break
            else:
                last = max((f.arrival_s for f in flights if f.arrival_s is not None), default=-math.inf)
                end_s = last + loiter_check_s
        if end_s is not None and t >= end_s:
            break
        if not active:
            continue
        states = [f.ac.state() for f in active]
        if not fix.fix or (n - n_begin) % FIX_EVERY == 0:
            fix.refresh(active, states)
        fresh_ground = (n - n_begin) % GROUND_EVERY == 0
        if fresh_ground:
            pos = [fix.local(f, s) for f, s in zip(active, states, strict=True)]
            if all(above.clears(*p) for p in pos):  # every aircraft above the envelope: no contact
                ground = [-math.inf] * len(pos)
            else:  # the exact heights, of every aircraft in one call as always
                xy = np.array([p[:2] for p in pos])
                ground = terrain_height_m(scenario.terrain, xy[:, 0], xy[:, 1])
        still = []
        for i, (f, s) in enumerate(zip(active, states, strict=True)):
            x, y, z = pos[i] if fresh_ground else fix.local(f, s)
            # One test of the sum first (finite values of a flying aircraft never add up to an overflow;
            # a NaN or inf in any makes the sum so), the six one by one only when it fails.
            ok = math.isfinite(x + y + z + s.roll_rad + s.pitch_rad + s.tas_mps) or (
                math.isfinite(x)
                and math.isfinite(y)
                and math.isfinite(z)
                and math.isfinite(s.roll_rad)
                and math.isfinite(s.pitch_rad)
                and math.isfinite(s.tas_mps)
            )
            ctl, errs = f.control(t, x, y, z, s) if ok else (None, (math.nan,) * 3)
            we, wn, wu, sev = wind.sample_point(x, y, z) if ok else (0.0, 0.0, 0.0, 0)
            f.rows.append(
                (  # ROW_COLUMNS, in its order; errs = (xtrack_m, alt_err_m, speed_err_mps)
                    t,
                    s.lat_deg,
                    s.lon_deg,
                    s.alt_msl_m,
                    s.roll_rad,
                    s.pitch_rad,
                    s.yaw_rad,
                    s.tas_mps,
                    s.groundspeed_mps,
                    -s.v_down_mps,
                    s.throttle,
                    we,
                    wn,
                    wu,
                    f.nav.wp_seq,
                    *errs,
                    s.v_north_mps,
                    s.v_east_mps,
                    s.p_radps,
                    s.q_radps,
                    s.r_radps,
                )
            )
            f.failure = _check(f, t, x, y, z, float(ground[i]) if fresh_ground else -math.inf, s, ok, dt)
            if f.failure is not None:
                continue
            still.append(f)
            if sev != f.severity:
                f.severity = sev
                f.ac.set_turbulence(sev)
            f.ac.set_wind(we, wn, wu)
            f.ac.fly(ctl, STEPS_PER_CONTROL)  # Controls is (aileron, elevator, rudder, throttle)
        active = still
        if progress is not None and (n - n_begin) % 200 == 0:
            progress(t)
    for f in flights:
        if f.failure is None and f.arrival_s is None:
            f.failure = f"{f.setup.name}: did not reach the target within {max_time_s:.0f} s"
    return [_trace(f, scenario, wind) for f in flights]


def _check(f: _Flight, t: float, x: float, y: float, z: float, ground: float, s, ok: bool, dt: float) -> str | None:
    name = f.setup.name
    if not ok:
        return f"{name}: loss of control at t = {t:.1f} s (the flight dynamics diverged)"
    if z <= ground:
        return f"{name}: terrain contact at t = {t:.1f} s at ({x:.0f}, {y:.0f}) m, ground {ground:.0f} m"
    f.stall_s = f.stall_s + dt if (s.alpha_rad > f.alpha_stall or s.tas_mps < 0.7 * f.setup.profile.min_mps) else 0.0
    if f.stall_s >= PERSIST_S:
        return (
            f"{name}: stall at t = {t:.1f} s (alpha {math.degrees(s.alpha_rad):.1f} deg, airspeed {s.tas_mps:.1f} m/s)"
        )
    f.upset_s = f.upset_s + dt if (abs(s.roll_rad) > UPSET_ROLL_RAD or abs(s.pitch_rad) > UPSET_PITCH_RAD) else 0.0
    if f.upset_s >= PERSIST_S:
        return (
            f"{name}: loss of control at t = {t:.1f} s (roll {math.degrees(s.roll_rad):.0f} deg, "
            f"pitch {math.degrees(s.pitch_rad):.0f} deg)"
        )
    return f.nav.failure


# The columns of the row recorded at every control step (a plain tuple appended in the loop, for speed),
# in order; `_trace` reads them back by these names, never by position.
ROW_COLUMNS = (
    "t_s",
    "lat_deg",
    "lon_deg",
    "alt_msl_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "tas_mps",
    "groundspeed_mps",
    "climb_mps",
    "throttle",
    "wind_east_mps",
    "wind_north_mps",
    "wind_up_mps",
    "wp_seq",
    "xtrack_m",
    "alt_err_m",
    "speed_err_mps",
    "v_north_mps",
    "v_east_mps",
    "p_radps",
    "q_radps",
    "r_radps",
)
_COLUMN = {name: k for k, name in enumerate(ROW_COLUMNS)}


def _columns(a: np.ndarray, first: str, last: str | None = None) -> np.ndarray:
    """Column `first` of the rows, or the columns `first` to `last` inclusive."""
    if last is None:
        return a[:, _COLUMN[first]]
    return a[:, _COLUMN[first] : _COLUMN[last] + 1]


def _trace(f: _Flight, scenario: Scenario, wind: WindField) -> Trace:
    """Arrays of the recorded rows; the local position, the terrain under it and the wind-zone flags
    are recomputed here with the exact WGS84 conversion for every sample."""
    a = np.array(f.rows, dtype=float).reshape(-1, len(ROW_COLUMNS))

    def c(first: str, last: str | None = None) -> np.ndarray:
        return _columns(a, first, last)

    lla = c("lat_deg", "alt_msl_m")
    xyz = geodetic_to_local(scenario.origin, lla) if len(a) else np.zeros((0, 3))
    nav = f.nav
    return Trace(
        name=f.setup.name,
        sysid=f.setup.sysid,
        t_s=c("t_s"),
        lla=lla,
        xyz_m=xyz,
        att_rad=c("roll_rad", "yaw_rad"),
        tas_mps=c("tas_mps"),
        gs_mps=c("groundspeed_mps"),
        vz_mps=c("climb_mps"),
        throttle=c("throttle"),
        wind_mps=c("wind_east_mps", "wind_up_mps"),
        wp_seq=c("wp_seq").astype(int),
        terrain_m=terrain_height_m(scenario.terrain, xyz[:, 0], xyz[:, 1]),
        xtrack_m=c("xtrack_m"),
        alt_err_m=c("alt_err_m"),
        speed_err_mps=c("speed_err_mps"),
        v_ne_mps=c("v_north_mps", "v_east_mps"),
        rates_radps=c("p_radps", "r_radps"),
        inside=wind.inside(xyz),
        arrival_time_s=f.arrival_s,
        closest_target_m=f.closest_target_m,
        failure=f.failure,
        reached_s={} if nav is None else dict(nav.reached),
        released_s=None if nav is None else nav.released_at_s,
        release_error_s=None if nav is None else nav.release_error_s,
    )


class _AboveTerrain:
    """A cheap first test of the terrain-contact check: the planner's upper envelope of the terrain
    (planner/world/terrain.py TerrainGrid, never below the terrain inside the flight space) looked up at one
    node in plain Python. An aircraft above it cannot touch the ground; only when one is not are the
    exact heights computed (terrain_height_m, as before, so a contact and its message are the same).
    The formula terrain only (a raster's envelope is costlier to build than the checks it saves)."""

    def __init__(self, scenario: Scenario) -> None:
        self.grid = None
        if scenario.terrain.dem is None:
            from planner.world.terrain import TerrainGrid

            g = TerrainGrid.build(scenario.terrain, scenario.space)
            self.grid, self.inv = g.upper_m, 1.0 / g.cell_m
            self.x_max, self.y_max = scenario.space.x_max_m, scenario.space.y_max_m

    def clears(self, x: float, y: float, z: float) -> bool:
        """True if (x, y, z) is certainly above the terrain (False: not known)."""
        if self.grid is None or not (0.0 <= x <= self.x_max and 0.0 <= y <= self.y_max):
            return False
        ny, nx = self.grid.shape
        i = min(int(x * self.inv + 0.5), nx - 1)  # TerrainGrid.lookup's nearest node
        j = min(int(y * self.inv + 0.5), ny - 1)
        return z > self.grid.item(j, i)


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
        en = geodetic_to_local_en  # geodetic_to_local's x, y of one point, in plain floats
        for f, s in zip(flights, states, strict=True):
            lat, lon = s.lat_deg, s.lon_deg
            x0, y0 = en(self.origin, lat, lon)
            xl, yl = en(self.origin, lat + d, lon)
            xo, yo = en(self.origin, lat, lon + d)
            self.fix[id(f)] = (lat, lon, x0, y0, (xl - x0) / d, (xo - x0) / d, (yl - y0) / d, (yo - y0) / d)

    def local(self, f: _Flight, s) -> tuple[float, float, float]:
        lat0, lon0, x0, y0, xl, xo, yl, yo = self.fix[id(f)]
        dl, do = s.lat_deg - lat0, s.lon_deg - lon0
        return x0 + xl * dl + xo * do, y0 + yl * dl + yo * do, s.alt_msl_m - self.base_m
