"""The scenario's wind: spheres with their own wind vector, plus the background wind of the forecast.

The background is the scenario's `[wind]` forecast (planner.world.wind): steady, or with `[[wind.layers]]`
interpolated in altitude at the aircraft's height (local z + origin.base_altitude_msl_m). A flight
(`for_flight`) flies in its truth: the forecast itself in the nominal run, the forecast with the run's
drawn error in a Monte Carlo run (flightsim/forecast_error.py); only the zones are scaled then.

Inside a sphere of radius R the wind is the zone's vector times a cosine taper over the outermost
`taper_m` of the sphere: factor 0.5 (1 - cos(pi min(1, (R - r) / taper))), 0 on the surface and
1 from `taper_m` inside it on. The taper lies inside the sphere so the wind exists exactly where the
planner's threat sphere is (time "inside a wind zone" is time with r < R). Zones add up where they
overlap. Turbulence: the largest `turbulence_severity` of the zones the aircraft is inside, and at
least the scenario's `flight.background_turbulence_severity` everywhere (Dryden, JSBSim's milspec
model, seeded per aircraft by the simulation) unless the flight asks for no background turbulence:
the nominal flight (flightsim/monte_carlo.py `draw_run`) flies the forecast and the zones without
it, the field the SITL engine serves each ArduPlane where it flies (flightsim/ardupilot/wind_server.py:
no background SIM_WIND_TURB, a zone's turbulence inside the zone). Why: JSBSim takes the Dryden intensity of a
severity from MIL-F-8785C's altitude table at the aircraft's altitude above sea level (its ground is
at sea level here); severity 2 is sigma ~1 m/s per axis at 0.3-1.5 km MSL (headwind_69n) but
~0.01 m/s at 4-5 km MSL (the plateau scenarios). Over a 600 s route that gust, integrated along
the track, moved each arrival by +-2 s (1 sigma, measured over 9 seeds on headwind_69n)
independently per UAV; ArduPlane in the same wind without turbulence was within 0.6 s.

Positions are (n, 3) local [x, y, z] in metres; wind vectors are (n, 3) [east, north, up] m/s
(where the air moves towards).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.world.scenario import Scenario
from planner.world.wind import WindForecast

# Dryden (MIL-F-8785C) wind speed at 20 ft used for the low-altitude part of JSBSim's milspec model,
# per severity: light 15 kt, moderate 30 kt, severe 45 kt (MIL-F-8785C W20). Above ~2000 ft AGL
# JSBSim uses the severity's exceedance table alone (flightsim/ardupilot/wind_server.py has the table).
WIND_20FT_KT = (0.0, 15.0, 15.0, 30.0, 30.0, 45.0, 45.0, 45.0)


@dataclass(frozen=True)
class WindField:
    centres_m: np.ndarray  # (n_zone, 3)
    radii_m: np.ndarray  # (n_zone,)
    tapers_m: np.ndarray  # (n_zone,)
    vectors_mps: np.ndarray  # (n_zone, 3) east, north, up, already scaled
    severities: np.ndarray  # (n_zone,) int 0-7
    background_mps: np.ndarray  # (3,)
    turbulence: bool
    background_severity: int = 0
    layer_z_m: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (k,) local z of forecast layers
    layer_mps: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (k, 3) their wind, scaled
    _zones: tuple = field(init=False, repr=False, compare=False)
    _background: tuple = field(init=False, repr=False, compare=False)  # background_mps as 3 floats

    def __post_init__(self) -> None:
        zones = tuple(
            (*(float(v) for v in c), float(r), float(t), *(float(v) for v in w), int(sv))
            for c, r, t, w, sv in zip(
                self.centres_m, self.radii_m, self.tapers_m, self.vectors_mps, self.severities, strict=True
            )
        )
        object.__setattr__(self, "_zones", zones)
        object.__setattr__(self, "_background", tuple(float(v) for v in self.background_mps))

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, wind_scale: float = 1.0, turbulence: bool = True, background: bool = True
    ) -> WindField:
        """The scenario's forecast and wind zones, both scaled by `wind_scale`."""
        return cls._build(
            scenario, scenario.wind if background else WindForecast(), wind_scale, wind_scale, turbulence, background
        )

    @classmethod
    def for_flight(
        cls,
        scenario: Scenario,
        truth: WindForecast,
        zone_scale: float = 1.0,
        turbulence: bool = True,
        background_turbulence: bool = True,
    ) -> WindField:
        """What one flight flies in: the truth's background wind as it is (the forecast itself in the
        nominal run, flightsim/forecast_error.py in a Monte Carlo run) plus the zones scaled by
        `zone_scale`; the scenario's background turbulence only with `background_turbulence` (the
        zones' own turbulence with `turbulence`)."""
        return cls._build(scenario, truth, zone_scale, 1.0, turbulence, background_turbulence)

    @classmethod
    def _build(
        cls,
        scenario: Scenario,
        fc: WindForecast,
        zone_scale: float,
        background_scale: float,
        turbulence: bool,
        background_turbulence: bool,
    ) -> WindField:
        zones = scenario.wind_zones
        fl = scenario.flight
        steady = fc.vector_mps(0.0) if not fc.layers else np.zeros(2)
        bg = np.array([steady[0], steady[1], 0.0])
        base_m = scenario.origin.base_altitude_msl_m
        layer_z = np.array([la.alt_msl_m - base_m for la in fc.layers], dtype=float)
        layer_en = fc.vector_mps(layer_z + base_m).reshape(-1, 2)
        layer_mps = np.column_stack([layer_en, np.zeros(len(layer_z))])
        return cls(
            centres_m=np.array([[z.x_m, z.y_m, z.z_m] for z in zones], dtype=float).reshape(-1, 3),
            radii_m=np.array([z.radius_m for z in zones], dtype=float),
            tapers_m=np.array([z.taper_m for z in zones], dtype=float),
            vectors_mps=zone_scale
            * np.array([[z.wind_east_mps, z.wind_north_mps, z.wind_up_mps] for z in zones], dtype=float).reshape(-1, 3),
            severities=np.array([z.turbulence_severity for z in zones], dtype=int),
            background_mps=background_scale * bg,
            turbulence=turbulence,
            background_severity=int(fl.background_turbulence_severity) if background_turbulence else 0,
            layer_z_m=layer_z,
            layer_mps=background_scale * layer_mps,
        )

    def _layer_wind(self, z_m: np.ndarray) -> np.ndarray:
        """(n, 3) forecast-layer wind at local heights z (n,): linear in z, held beyond the end layers."""
        return np.stack([np.interp(z_m, self.layer_z_m, self.layer_mps[:, i]) for i in range(3)], axis=-1)

    def inside(self, xyz_m: np.ndarray) -> np.ndarray:
        """(n, n_zone) bool: the point lies strictly inside the sphere."""
        d = np.linalg.norm(xyz_m[:, None, :] - self.centres_m[None, :, :], axis=2)
        return d < self.radii_m[None, :]

    def sample_point(self, x_m: float, y_m: float, z_m: float) -> tuple[float, float, float, int]:
        """`sample` for one point in plain Python (the simulation loop calls it per UAV and step):
        wind east, north, up (m/s) and turbulence severity."""
        we, wn, wu = self._background
        if len(self.layer_z_m):
            le, ln, lu = (float(v) for v in self._layer_wind(np.array([z_m]))[0])
            we, wn, wu = we + le, wn + ln, wu + lu
        sev = self.background_severity
        for cx, cy, cz, r, taper, ve, vn, vu, zs in self._zones:
            depth = r - math.sqrt((x_m - cx) ** 2 + (y_m - cy) ** 2 + (z_m - cz) ** 2)
            if depth <= 0.0:
                continue
            f = 1.0 if taper <= 0.0 else 0.5 * (1.0 - math.cos(math.pi * min(1.0, depth / taper)))
            we += f * ve
            wn += f * vn
            wu += f * vu
            sev = max(sev, zs)
        return we, wn, wu, (sev if self.turbulence else 0)

    def sample(self, xyz_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Wind (n, 3), turbulence severity (n,) and inside flags (n, n_zone) at the points (n, 3)."""
        d = np.linalg.norm(xyz_m[:, None, :] - self.centres_m[None, :, :], axis=2)
        depth = self.radii_m[None, :] - d
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(self.tapers_m[None, :] > 0, depth / self.tapers_m[None, :], np.inf)
        factor = np.where(depth > 0, 0.5 * (1.0 - np.cos(np.pi * np.clip(frac, 0.0, 1.0))), 0.0)
        wind = self.background_mps[None, :] + factor @ self.vectors_mps
        if len(self.layer_z_m):
            wind = wind + self._layer_wind(xyz_m[:, 2])
        inside = depth > 0
        sev = (
            np.max(np.where(inside, self.severities[None, :], 0), axis=1, initial=self.background_severity)
            if self.turbulence
            else np.zeros(len(xyz_m), dtype=int)
        )
        return wind, sev, inside
