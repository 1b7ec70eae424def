"""Arrival at the target, the same rule as the SITL engine (flightsim/ardupilot/engine.py `_arrival_s`):
the first time on the route clock (t >= 0) that the remaining along-track distance to the target,
measured along the last leg (the waypoint before it -> the target), is within the target's
acceptance radius, while the aircraft is near that leg (< 500 m aside, < 2 km from the target);
linearly interpolated between samples. That is the instant the schedule predicts as `arrival_time_s`.
"""

from __future__ import annotations

import math

MAX_LATERAL_M = 500.0
MAX_DISTANCE_M = 2000.0


class ArrivalDetector:
    """Feed positions in time order with `update`; `arrival_s` is set once."""

    def __init__(self, prev_xy: tuple[float, float], target_xy: tuple[float, float], radius_m: float) -> None:
        dx, dy = target_xy[0] - prev_xy[0], target_xy[1] - prev_xy[1]
        n = math.hypot(dx, dy)
        self.unit = (dx / n, dy / n) if n > 0 else (0.0, 1.0)
        self.target = target_xy
        self.radius = radius_m
        self.arrival_s: float | None = None
        self._last: tuple[float, float] | None = None  # (t, along - radius) of the previous sample

    def update(self, t_s: float, x: float, y: float) -> float | None:
        if self.arrival_s is not None:
            return self.arrival_s
        rx, ry = self.target[0] - x, self.target[1] - y
        along = rx * self.unit[0] + ry * self.unit[1]
        lateral = abs(rx * self.unit[1] - ry * self.unit[0])
        a = along - self.radius
        hit = t_s >= 0 and a <= 0 and lateral < MAX_LATERAL_M and math.hypot(rx, ry) < MAX_DISTANCE_M
        if hit:
            if self._last is None:
                self.arrival_s = t_s
            else:
                t0, a0 = self._last
                f = a0 / (a0 - a) if a0 != a else 1.0
                self.arrival_s = t0 + f * (t_s - t0)
        self._last = (t_s, a)
        return self.arrival_s
