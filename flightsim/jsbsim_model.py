"""The JSBSim boundary: the only module of cmpio that imports `jsbsim`.

One `JsbsimAircraft` wraps one `FGFDMExec`. Everything that crosses this boundary is SI (m, s, rad,
m/s); the conversion to JSBSim's feet and degrees happens here and nowhere else.

Aircraft are looked up by name: `cmpio_uav` (and any other model under `flightsim/models/aircraft/`)
from cmpio's own model folder, everything else from JSBSim's bundled aircraft (e.g. `c172p`).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import jsbsim

from flightsim.errors import FlightError
from flightsim.wind import WIND_20FT_KT

FT_M = 0.3048
MODELS_DIR = Path(__file__).resolve().parent / "models"
PHYSICS_HZ = 120.0


@contextlib.contextmanager
def _quiet_stdout():
    """Silence JSBSim's own console output (its banner, trim reports), which it writes to the C
    stdout whatever the debug level, so it does not break into the CLI's table and progress bar."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (e.g. captured by pytest)
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)


def _aircraft_root(name: str) -> Path:
    """The JSBSim root folder holding `aircraft/<name>/<name>.xml`; FlightError if there is none."""
    if not name or not all(c.isalnum() or c in "-_" for c in name):
        raise FlightError(f"aircraft {name!r}: not a valid aircraft name (letters, digits, '-', '_')")
    for root in (MODELS_DIR, Path(jsbsim.get_default_root_dir())):
        if (root / "aircraft" / name / f"{name}.xml").is_file():
            return root
    own = sorted(p.name for p in (MODELS_DIR / "aircraft").iterdir() if p.is_dir())
    raise FlightError(
        f"aircraft {name!r}: no such JSBSim model; cmpio's own: {', '.join(own)}, "
        f"or a bundled JSBSim aircraft such as c172p"
    )


def check_aircraft(name: str) -> None:
    """Raise FlightError (one line) if `name` is not a loadable aircraft."""
    _aircraft_root(name)


class AircraftState(NamedTuple):
    """One sample of the simulated aircraft, SI units. Ground velocity is NED (north, east, down).
    A named tuple: one is made per aircraft and control step, and a frozen dataclass's __init__ (17
    fields set one by one) was a measurable part of the flight loop."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    tas_mps: float
    alpha_rad: float
    beta_rad: float
    v_north_mps: float
    v_east_mps: float
    v_down_mps: float
    throttle: float

    @property
    def groundspeed_mps(self) -> float:
        return math.hypot(self.v_north_mps, self.v_east_mps)


_new = tuple.__new__  # AircraftState(...) without its Python-level __new__ (one per aircraft and step)


@dataclass(frozen=True)
class TrimResult:
    ok: bool
    throttle: float
    pitch_rad: float
    elevator_trim: float


_STATE_PROPS = (
    "position/lat-geod-deg",
    "position/long-gc-deg",
    "position/geod-alt-ft",
    "attitude/phi-rad",
    "attitude/theta-rad",
    "attitude/psi-rad",
    "velocities/p-rad_sec",
    "velocities/q-rad_sec",
    "velocities/r-rad_sec",
    "velocities/vt-fps",
    "aero/alpha-rad",
    "aero/beta-rad",
    "velocities/v-north-fps",
    "velocities/v-east-fps",
    "velocities/v-down-fps",
    "fcs/throttle-pos-norm",
)


class JsbsimAircraft:
    """One JSBSim aircraft, stepped at `PHYSICS_HZ`. `seed` feeds JSBSim's turbulence generators.

    `temperature_offset_k` (the scenario's ISA + ΔT) goes to JSBSim's `atmosphere/delta-T` (°R), so its
    air is as warm as the one the missions are written for. JSBSim then integrates the pressure of the
    warmer column (at 4.5 km, +10 K gives 2 % more density than planner.world.atmosphere's pressure-altitude
    convention); the autopilot holds TAS = EAS · planner.world.atmosphere.eas2tas, so the speeds flown are the
    mission's either way and only the aerodynamics see the small difference."""

    def __init__(self, aircraft: str, seed: int = 0, temperature_offset_k: float = 0.0) -> None:
        root = _aircraft_root(aircraft)
        self.name = aircraft
        with _quiet_stdout():
            self.fdm = jsbsim.FGFDMExec(str(root), None)
            self.fdm.set_debug_level(0)
            loaded = self.fdm.load_model(aircraft)
        if not loaded:
            raise FlightError(f"aircraft {aircraft!r}: JSBSim could not load {root}/aircraft/{aircraft}")
        self.fdm.set_dt(1.0 / PHYSICS_HZ)
        seed32 = int(seed) % 2_147_483_647
        self.fdm["simulation/randomseed"] = seed32
        self.fdm["atmosphere/randomseed"] = seed32
        if temperature_offset_k:
            self.fdm["atmosphere/delta-T"] = 1.8 * temperature_offset_k  # K -> °R
        pm = self.fdm.get_property_manager()
        self._nodes = [pm.get_node(p, False) for p in _STATE_PROPS]
        self._reads = [node.get_double_value for node in self._nodes]  # bound once: state() calls them every step
        self._w = [pm.get_node(f"atmosphere/wind-{a}-fps", False) for a in ("north", "east", "down")]
        self._ctl = [pm.get_node(f"fcs/{c}-cmd-norm", False) for c in ("aileron", "elevator", "rudder")]
        self._thr = pm.get_node("fcs/throttle-cmd-norm", False)
        self._w_set: tuple[float, float, float] | None = None  # the wind last written by set_wind
        # A piston engine (manifold pressure exists) must be leaned at altitude; electric ones not.
        self._piston = "propulsion/engine/map-inhg" in self.fdm.query_property_catalog("map-inhg")
        self._t0_s = 0.0

    # ------------------------------------------------------------------ setup

    def _set_ic(
        self, lat_deg: float, lon_deg: float, alt_msl_m: float, heading_rad: float, tas_mps: float, gamma_rad: float
    ) -> None:
        f = self.fdm
        f["ic/lat-geod-deg"] = lat_deg
        f["ic/long-gc-deg"] = lon_deg
        f["ic/h-sl-ft"] = alt_msl_m / FT_M
        # JSBSim's own (flat) ground stays at sea level, far below; cmpio checks the real terrain.
        f["ic/terrain-elevation-ft"] = 0.0
        f["ic/psi-true-deg"] = math.degrees(heading_rad)
        f["ic/vt-fps"] = tas_mps / FT_M
        f["ic/gamma-deg"] = math.degrees(gamma_rad)
        for a in ("north", "east", "down"):
            f[f"atmosphere/wind-{a}-fps"] = 0.0
        f.run_ic()

    def init_in_flight(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_msl_m: float,
        heading_rad: float,
        tas_mps: float,
        gamma_rad: float = 0.0,
        throttle_guess: float = 0.5,
    ) -> TrimResult:
        """Release the aircraft in flight and trim it (full trim, wings level, flight-path angle gamma).

        An electric motor starts at 0 rpm, where JSBSim's reaction torque (power / rpm) is huge: the
        propeller is first spun up for 1 s with its torque reaction switched off (propeller-sense 0),
        then the initial condition is re-applied and trimmed (jsbsim notes)."""
        f = self.fdm
        self._set_ic(lat_deg, lon_deg, alt_msl_m, heading_rad, tas_mps, gamma_rad)
        f["propulsion/set-running"] = -1
        f["fcs/throttle-cmd-norm"] = throttle_guess
        self._lean()
        sense = f["propulsion/engine/propeller-sense"]
        f["propulsion/engine/propeller-sense"] = 0.0
        for _ in range(int(PHYSICS_HZ)):
            f.run()
        f["propulsion/engine/propeller-sense"] = sense
        self._set_ic(lat_deg, lon_deg, alt_msl_m, heading_rad, tas_mps, gamma_rad)
        self._lean()
        ok = True
        with _quiet_stdout():
            try:
                f["simulation/do_simple_trim"] = 1
            except jsbsim.TrimFailureError:
                ok = False
        self._t0_s = f["simulation/sim-time-sec"]
        return TrimResult(
            ok=ok,
            throttle=float(f["fcs/throttle-cmd-norm"]),
            pitch_rad=float(f["attitude/theta-rad"]),
            elevator_trim=float(f["fcs/pitch-trim-cmd-norm"]),
        )

    def _lean(self) -> None:
        """Piston engines: best-power mixture for the current density (1.14 x delta, jsbsim notes)."""
        if self._piston:
            self.fdm["fcs/mixture-cmd-norm"] = min(1.0, 1.14 * self.fdm["atmosphere/delta"])

    def set_turbulence(self, severity: int) -> None:
        """Dryden turbulence (JSBSim milspec, turb-type 3) of MIL-F-8785C severity 0-7; 0 switches it off."""
        f = self.fdm
        sev = int(min(max(severity, 0), 7))
        f["atmosphere/turb-type"] = 3 if sev > 0 else 0
        f["atmosphere/turbulence/milspec/severity"] = sev
        f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = WIND_20FT_KT[sev] * 0.514444 / FT_M

    # ------------------------------------------------------------------ stepping

    def set_wind(self, east_mps: float, north_mps: float, up_mps: float) -> None:
        """Air-mass velocity (where the air moves towards)."""
        w = (east_mps, north_mps, up_mps)
        if w == self._w_set:  # the same air as the last step (no zone or layer changes it): nothing to write
            return
        self._w_set = w
        self._w[0].set_double_value(north_mps / FT_M)
        self._w[1].set_double_value(east_mps / FT_M)
        self._w[2].set_double_value(-up_mps / FT_M)

    def set_controls(self, aileron: float, elevator: float, rudder: float, throttle: float) -> None:
        """Normalised commands: aileron +1 rolls right, elevator +1 pitches nose down, rudder +1 yaws left."""
        self._ctl[0].set_double_value(aileron)
        self._ctl[1].set_double_value(elevator)
        self._ctl[2].set_double_value(rudder)
        self._thr.set_double_value(throttle)

    def fly(self, controls: tuple[float, float, float, float], n: int) -> None:
        """`set_controls(*controls)` then `step(n)` in one call (the flight loop's, per aircraft and
        control step): controls = (aileron, elevator, rudder, throttle)."""
        aileron, elevator, rudder, throttle = controls
        ctl = self._ctl
        ctl[0].set_double_value(aileron)
        ctl[1].set_double_value(elevator)
        ctl[2].set_double_value(rudder)
        self._thr.set_double_value(throttle)
        run = self.fdm.run
        for _ in range(n):
            run()
        if self._piston:
            self._lean()

    def step(self, n: int) -> None:
        run = self.fdm.run
        for _ in range(n):
            run()
        if self._piston:
            self._lean()

    def state(self) -> AircraftState:
        # Positional: a named tuple made from keywords costs a dict of them per aircraft and step.
        lat, lon, alt_ft, phi, theta, psi, p, q, r, vt, alpha, beta, vn, ve, vd, thr = [read() for read in self._reads]
        return _new(
            AircraftState,
            (
                self.fdm.get_sim_time() - self._t0_s,
                lat,
                lon,
                alt_ft * FT_M,
                phi,
                theta,
                psi,
                p,
                q,
                r,
                vt * FT_M,
                alpha,
                beta,
                vn * FT_M,
                ve * FT_M,
                vd * FT_M,
                thr,
            ),
        )
