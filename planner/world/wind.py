"""The scenario's wind forecast: one steady wind, or a profile of layers over altitude.

Written in the scenario's `[wind]` table the way a forecast is read: `from_deg` is the direction the
wind blows FROM, in degrees true (meteorological), `speed_mps` its speed. Everything inside works with
the air-mass velocity (east, north) in m/s, the direction the air moves TOWARDS: a wind from 270°
blows towards +east, a wind from 0° towards -north.

With `layers` the forecast is a profile: the east and north components are interpolated linearly in
altitude (MSL) between the layers and held constant below the lowest and above the highest; the
top-level `from_deg` / `speed_mps` are then ignored. Interpolating the components (not speed and
direction) keeps the profile continuous through a calm layer and through a veer of more than 180°.

Planning, mission timing and the flight simulation all use this one forecast; the Monte Carlo
flights draw their truth around it (`flight.forecast_error_speed_mps`, `forecast_error_dir_deg`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def wind_vector_mps(from_deg: float | np.ndarray, speed_mps: float | np.ndarray) -> np.ndarray:
    """Air-mass velocity (..., 2) = (east, north), m/s, of a wind blowing FROM `from_deg` (degrees
    true) at `speed_mps`; inputs broadcast against each other."""
    th = np.radians(np.asarray(from_deg, dtype=float))
    sp = np.asarray(speed_mps, dtype=float)
    # + 0.0 turns the -0.0 of a calm into 0.0 (same bytes wherever the vector is written)
    return np.stack(np.broadcast_arrays(0.0 - sp * np.sin(th), 0.0 - sp * np.cos(th)), axis=-1)


def wind_from_deg_speed(vector_mps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of `wind_vector_mps`: (from_deg in [0, 360), speed_mps) of air-mass velocities (..., 2)."""
    v = np.asarray(vector_mps, dtype=float)
    speed = np.hypot(v[..., 0], v[..., 1])
    from_deg = np.mod(np.degrees(np.arctan2(-v[..., 0], -v[..., 1])), 360.0)
    return from_deg, speed


@dataclass(frozen=True)
class WindLayer:
    """One forecast level: the wind at `alt_msl_m` (metres above mean sea level)."""

    alt_msl_m: float
    from_deg: float
    speed_mps: float


@dataclass(frozen=True)
class WindForecast:
    """The forecast wind. Without layers the steady wind (`from_deg`, `speed_mps`) everywhere; with
    layers (sorted by altitude, strictly increasing) the layer profile and the steady values ignored."""

    from_deg: float = 0.0
    speed_mps: float = 0.0
    layers: tuple[WindLayer, ...] = ()

    @property
    def is_calm(self) -> bool:
        """True when the forecast is still air at every altitude."""
        if self.layers:
            return all(layer.speed_mps == 0.0 for layer in self.layers)
        return self.speed_mps == 0.0

    def vector_mps(self, alt_msl_m: float | np.ndarray) -> np.ndarray:
        """Air-mass velocity (..., 2) = (east, north), m/s, at altitudes `alt_msl_m` of shape (...)
        (a scalar gives shape (2,))."""
        alt = np.asarray(alt_msl_m, dtype=float)
        if not self.layers:
            steady = wind_vector_mps(self.from_deg, self.speed_mps)
            return np.broadcast_to(steady, (*alt.shape, 2)).copy()
        alts = np.array([layer.alt_msl_m for layer in self.layers])
        vec = wind_vector_mps(
            np.array([layer.from_deg for layer in self.layers]), np.array([layer.speed_mps for layer in self.layers])
        )  # (k, 2)
        east = np.interp(alt, alts, vec[:, 0])  # np.interp holds the end values outside the range
        north = np.interp(alt, alts, vec[:, 1])
        return np.stack([east, north], axis=-1)

    def as_dict(self) -> dict:
        """The forecast as written in a schedule: {from_deg, speed_mps, layers: [{alt_msl_m, ...}]}."""
        return {
            "from_deg": self.from_deg,
            "speed_mps": self.speed_mps,
            "layers": [
                {"alt_msl_m": la.alt_msl_m, "from_deg": la.from_deg, "speed_mps": la.speed_mps} for la in self.layers
            ],
        }


def describe(forecast: WindForecast) -> str:
    """One line for reports: 'calm', 'from 270° at 3 m/s' or 'layers: ...'."""
    if forecast.is_calm:
        return "calm"
    if not forecast.layers:
        return f"from {forecast.from_deg:g}° at {forecast.speed_mps:g} m/s"
    return "layers: " + ", ".join(
        f"{la.alt_msl_m:g} m MSL from {la.from_deg:g}° at {la.speed_mps:g} m/s" for la in forecast.layers
    )
