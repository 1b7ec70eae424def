"""The truth's wind of a Monte Carlo run: the scenario's forecast with a drawn forecast error.

The nominal flight (run 0) flies exactly the forecast. Every other run draws, from its own generator,
in this order (always all three, so a run's stream does not depend on the scenario's bounds):

- dv ~ U(-forecast_error_speed_mps, +forecast_error_speed_mps), added to the speed of every layer
  (of the steady wind when there are no layers);
- ddir ~ U(-forecast_error_dir_deg, +forecast_error_dir_deg), rotating the whole profile;
- calm_from ~ U(0, 360) deg, the direction of the wind a calm layer gets.

A layer of speed s from direction d becomes the air-mass vector (s + dv) along the direction of
d + ddir: its speed is |s + dv|, within dv of the forecast's. When the error more than cancels a light
wind (s + dv < 0) the truth blows the other way, at |s + dv|, so the truth changes continuously with
the forecast. A calm layer (s = 0) has no direction to rotate: it gets a wind of |dv| from calm_from,
the same direction for every calm layer of the run.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.world.scenario import FlightChecks
from planner.world.wind import WindForecast, WindLayer


@dataclass(frozen=True)
class ForecastError:
    """One run's error of the forecast (all zero: the truth is the forecast)."""

    speed_error_mps: float = 0.0
    dir_error_deg: float = 0.0
    calm_from_deg: float = 0.0

    @classmethod
    def draw(cls, flight: FlightChecks, rng: np.random.Generator) -> ForecastError:
        dv, ddir, calm = rng.uniform([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0])
        return cls(
            float(dv * flight.forecast_error_speed_mps),
            float(ddir * flight.forecast_error_dir_deg),
            float(calm * 360.0),
        )

    def _layer(self, from_deg: float, speed_mps: float) -> tuple[float, float]:
        """(from_deg in [0, 360), speed_mps) of one forecast level's truth (the rule above)."""
        if speed_mps == 0.0:
            return self.calm_from_deg % 360.0, abs(self.speed_error_mps)
        signed = speed_mps + self.speed_error_mps
        turned = from_deg + self.dir_error_deg + (180.0 if signed < 0.0 else 0.0)
        return turned % 360.0, abs(signed)

    def truth(self, forecast: WindForecast) -> WindForecast:
        """The forecast as this run's truth."""
        if self == ForecastError():
            return forecast
        if not forecast.layers:
            from_deg, speed = self._layer(forecast.from_deg, forecast.speed_mps)
            return replace(forecast, from_deg=from_deg, speed_mps=speed)
        layers = tuple(WindLayer(la.alt_msl_m, *self._layer(la.from_deg, la.speed_mps)) for la in forecast.layers)
        return replace(forecast, layers=layers)
