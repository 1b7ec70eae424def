"""The ground station's wind server for ArduPlane SITL: each vehicle's SIM_WIND_* set to the scenario's
wind at that vehicle's position and height, as the terrain server serves its ground.

    server = WindServer(WindField.for_flight(scenario, truth, background_turbulence=False), base_m)
    for name, value in server.update("UAV1", utc_s, (x_m, y_m, z_m)).items():
        link.send_param(name, value)

Why per vehicle: SITL has one wind per instance (SIM_WIND_SPD / SIM_WIND_DIR / SIM_WIND_DIR_Z /
SIM_WIND_TURB, no field in space), and each instance flies one vehicle, so the ground station, which
knows where every vehicle is, can give each one the wind of the place it is in: the steady or layered
forecast (the flight's truth: the forecast, or the forecast shifted by `--sitl-wind`), plus every wind
zone's wind (eq 9 spheres with the cosine taper of flightsim/wind.py) and turbulence while it is
inside one. JSBSim's nominal flight flies the same field (`WindField.for_flight`, no background
turbulence).

How SITL takes them (ArduPilot's source, libraries/AP_HAL_SITL/SITL_State_common.cpp and
libraries/SITL/SIM_Aircraft.cpp `update_wind`):
- the SIM_WIND_* values are read at every physics step, through a first-order low-pass of 0.05 per
  step (time constant 20 steps, a few hundredths of a second), so a PARAM_SET acts at once;
- the low-pass runs on the direction in degrees: 350 -> 10 would sweep through 180. `update` sends
  the direction unwrapped, within 180 deg of the last one sent (SITL takes any angle);
- SIM_WIND_T 1 ("none"): the default 0 scales the speed by sqrt(alt / SIM_WIND_T_ALT) below 60 m of
  barometric altitude above home, 2 adds (alt - SIM_WIND_T_ALT) x SIM_WIND_T_COEF; with 1 the speed is
  the speed sent at every height, which is what the scenario's field already gives;
- SIM_WIND_SPD is the three-dimensional speed; SIM_WIND_DIR_Z its elevation (90 = straight up);
- SIM_WIND_TURB is, after SITL's own filter (x 10 and an IIR of 0.98 per step), about the standard
  deviation of each turbulence component in m/s, its horizontal direction drawn anew every step: a
  high-frequency noise, not Dryden's 10 s gusts. It is given the Dryden sigma that JSBSim takes for
  the zone's severity at that altitude (`dryden_sigma_mps`), so the intensity matches, the spectrum
  does not.

How often (`WindServer`): the field is evaluated at every position report (10 Hz of vehicle time,
5 m at 50 m/s). A zone of radius R tapers in over its outer `taper_m` (300 m by default): at 50 m/s
a 12 m/s zone wind ramps in over 6 s, 2 m/s per s; a layered forecast changes by 0.01-0.02 m/s per
metre, 0.05-0.1 m/s per s in a 6 deg climb. The server sends when the wind vector moved by
`STEP_MPS` (0.25 m/s) or the turbulence by `TURB_STEP_MPS` since the last send, at most every
`MIN_INTERVAL_S` (0.2 s of vehicle time: a zone's ramp then goes out in 0.4 m/s steps), and any
smaller residual left after `REFRESH_S` (2 s), so the wind flown never stays off the field by more
than `RESIDUAL_MPS` at a steady place. A 0.25 m/s error for a few seconds moves an aircraft by metres;
each send is at most four PARAM_SETs (a few hundred bytes), against the 10 Hz telemetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightsim.wind import WIND_20FT_KT, WindField
from planner.world.scenario import Scenario
from planner.world.wind import WindForecast, WindLayer, wind_from_deg_speed, wind_vector_mps

FT_M = 0.3048
KT_MPS = 0.514444
STEP_MPS = 0.25
TURB_STEP_MPS = 0.1
RESIDUAL_MPS = 0.02
MIN_INTERVAL_S = 0.2
REFRESH_S = 2.0
CALM_MPS = 0.05  # below this the direction is left as it was (undefined in a calm)

# MIL-F-8785C Figure 7 (high-altitude turbulence intensity, sigma in ft/s, by probability-of-exceedance
# curve = JSBSim's milspec severity 1-7), at these altitudes in ft: the table JSBSim's milspec model reads.
_POE_ALT_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0)
_POE_SIGMA_FPS = (
    (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
)


def dryden_sigma_mps(severity: int, alt_msl_m: float) -> float:
    """The horizontal Dryden intensity (m/s) of MIL-F-8785C severity 0-7 at `alt_msl_m`, as JSBSim's
    milspec model takes it (its ground at sea level): above 2000 ft the exceedance table, below
    1000 ft the low-altitude model from the wind at 20 ft, linear in between."""
    sev = int(min(max(severity, 0), 7))
    if sev == 0:
        return 0.0
    h = max(alt_msl_m / FT_M, 10.0)
    high = float(np.interp(h, _POE_ALT_FT, _POE_SIGMA_FPS[sev - 1]))
    w20 = WIND_20FT_KT[sev] * KT_MPS / FT_M  # ft/s
    if h <= 1000.0:
        sigma = 0.1 * w20 / (0.177 + 0.000823 * h) ** 0.4
    elif h <= 2000.0:
        sigma = 0.1 * w20 + (h - 1000.0) / 1000.0 * (high - 0.1 * w20)
    else:
        sigma = high
    return sigma * FT_M


@dataclass(frozen=True)
class SitlWind:
    """One vehicle's SITL wind: SIM_WIND_SPD (3-D speed, m/s), SIM_WIND_DIR (where it blows from, deg
    true, not wrapped), SIM_WIND_DIR_Z (elevation, deg, + up) and SIM_WIND_TURB (m/s)."""

    speed_mps: float
    from_deg: float
    dir_z_deg: float
    turbulence_mps: float

    def params(self) -> dict[str, float]:
        return {
            "SIM_WIND_SPD": round(self.speed_mps, 2),
            "SIM_WIND_DIR": round(self.from_deg, 1),
            "SIM_WIND_DIR_Z": round(self.dir_z_deg, 1),
            "SIM_WIND_TURB": round(self.turbulence_mps, 2),
        }


def wind_at(wind: WindField, base_alt_msl_m: float, xyz_m: tuple[float, float, float]) -> tuple[np.ndarray, float]:
    """The field's air-mass velocity (3,) [east, north, up] m/s and the SITL turbulence (m/s) at the local
    point `xyz_m` (z above the scenario's base altitude)."""
    x, y, z = (float(v) for v in xyz_m)
    e, n, u, sev = wind.sample_point(x, y, z)
    return np.array([e, n, u]), dryden_sigma_mps(sev, z + base_alt_msl_m)


def sitl_wind(vector_mps: np.ndarray, turbulence_mps: float, near_deg: float | None = None) -> SitlWind:
    """SITL's parameters for an air-mass velocity [east, north, up]: the direction in [0, 360), or
    unwrapped within 180 deg of `near_deg` (the one last sent) and kept at `near_deg` in a calm."""
    e, n, u = (float(v) for v in vector_mps)
    horizontal = math.hypot(e, n)
    speed = math.sqrt(horizontal * horizontal + u * u)
    if horizontal < CALM_MPS:
        from_deg = 0.0 if near_deg is None else near_deg
    else:
        from_deg = math.degrees(math.atan2(-e, -n)) % 360.0
        if near_deg is not None:
            from_deg += 360.0 * round((near_deg - from_deg) / 360.0)
    dir_z = math.degrees(math.atan2(u, horizontal)) if speed >= CALM_MPS else 0.0
    return SitlWind(speed, from_deg, dir_z, turbulence_mps)


@dataclass
class _Sent:
    utc_s: float
    vector_mps: np.ndarray
    turbulence_mps: float
    wind: SitlWind


@dataclass
class WindServer:
    """Per vehicle, the SIM_WIND_* parameters to send now (module docstring: how often and why)."""

    wind: WindField
    base_alt_msl_m: float
    step_mps: float = STEP_MPS
    turb_step_mps: float = TURB_STEP_MPS
    residual_mps: float = RESIDUAL_MPS
    min_interval_s: float = MIN_INTERVAL_S
    refresh_s: float = REFRESH_S
    sent: dict[str, _Sent] = field(default_factory=dict)
    sends: dict[str, int] = field(default_factory=dict)  # name -> PARAM_SETs sent

    def initial(self, xyz_m: tuple[float, float, float]) -> dict[str, float]:
        """The parameters for a vehicle's boot (its overrides file), at its launch point."""
        vec, turb = wind_at(self.wind, self.base_alt_msl_m, xyz_m)
        return {**sitl_wind(vec, turb).params(), "SIM_WIND_T": 1}

    def update(self, name: str, utc_s: float, xyz_m: tuple[float, float, float]) -> dict[str, float]:
        """The parameters of `name`'s wind that changed enough to be sent (empty: nothing to send)."""
        vec, turb = wind_at(self.wind, self.base_alt_msl_m, xyz_m)
        last = self.sent.get(name)
        if last is None:
            w = sitl_wind(vec, turb)
            self.sent[name] = _Sent(utc_s, vec, turb, w)
            self.sends[name] = self.sends.get(name, 0) + 4
            return w.params()
        age = utc_s - last.utc_s
        if age < self.min_interval_s:
            return {}
        dv = float(np.linalg.norm(vec - last.vector_mps))
        dt = abs(turb - last.turbulence_mps)
        big = dv >= self.step_mps or dt >= self.turb_step_mps
        stale = age >= self.refresh_s and (dv >= self.residual_mps or dt > 0.0)
        if not (big or stale):
            return {}
        w = sitl_wind(vec, turb, last.wind.from_deg)
        old = last.wind.params()
        out = {k: v for k, v in w.params().items() if v != old[k]}
        self.sent[name] = _Sent(utc_s, vec, turb, w)
        self.sends[name] = self.sends.get(name, 0) + len(out)
        return out


def flight_truth(scenario: Scenario, truth: tuple[float, float] | None, ref_alt_msl_m: float) -> WindForecast:
    """The background wind SITL flies: the forecast, or with `truth` = (speed m/s, from deg) (`--sitl-wind`)
    the forecast shifted by one vector so that at `ref_alt_msl_m` (the routes' mean altitude) it is the
    truth: a steady forecast becomes the truth itself, a layered one keeps its shape."""
    fc = scenario.wind
    if truth is None:
        return fc
    if not fc.layers:
        return WindForecast(from_deg=truth[1] % 360.0, speed_mps=truth[0])
    offset = wind_vector_mps(truth[1], truth[0]) - fc.vector_mps(ref_alt_msl_m)
    layers = []
    for la in fc.layers:
        frm, spd = wind_from_deg_speed(wind_vector_mps(la.from_deg, la.speed_mps) + offset)
        layers.append(WindLayer(la.alt_msl_m, float(frm), float(spd)))
    return WindForecast(layers=tuple(layers))


def flight_field(scenario: Scenario, truth: tuple[float, float] | None, ref_alt_msl_m: float) -> WindField:
    """What SITL's vehicles fly in: the background (`flight_truth`) and the zones, their turbulence
    included, no background turbulence (as JSBSim's nominal flight)."""
    return WindField.for_flight(scenario, flight_truth(scenario, truth, ref_alt_msl_m), background_turbulence=False)
