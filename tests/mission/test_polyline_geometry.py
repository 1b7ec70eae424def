"""The speed-independent geometry handed to fly_by_path gives the times of the plain waypoints, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.polyline_geometry import polyline_geometry
from mission.timing import fly_by_path
from mission.vertical_profile import ClimbLimits


@pytest.mark.parametrize("seed", range(30))
def test_geometry_times_equal_the_waypoints_times(seed) -> None:
    rng = np.random.default_rng(seed)
    n_leg = int(rng.integers(1, 10))
    heading = rng.uniform(-math.pi, math.pi)
    pts = [np.array([0.0, 0.0, rng.uniform(0.0, 1200.0)])]
    for k in range(n_leg):
        if k:
            heading += math.radians(rng.uniform(-120.0, 120.0))
        length = rng.uniform(100.0, 8000.0)
        pts.append(pts[-1] + [length * math.sin(heading), length * math.cos(heading), rng.uniform(-500, 500)])
    wp = np.array(pts)
    geo = polyline_geometry(wp)
    before = {f: np.array(getattr(geo, f)) for f in ("horizontal_m", "geometric_slope", "turn_rad", "track")}
    cap = [math.inf, 255.0, rng.uniform(20.0, 255.0, n_leg + 1)][seed % 3]
    limits = None if seed % 2 else ClimbLimits(rng.uniform(2.0, 10.0), rng.uniform(2.0, 10.0))
    for wind in (None, rng.uniform(-15.0, 15.0, (n_leg, 2)), rng.uniform(-60.0, 60.0, (n_leg, 2))):
        for v in (np.array([rng.uniform(35.0, 65.0)]), rng.uniform(35.0, 65.0, n_leg)):
            a = fly_by_path(wp, v, 30.0, 20.0, cap, wind, limits)
            b = fly_by_path(geo, v, 30.0, 20.0, cap, wind, limits)
            for field in a.__dataclass_fields__:
                assert np.asarray(getattr(a, field)).tobytes() == np.asarray(getattr(b, field)).tobytes(), field
    for f, value in before.items():  # shared by every call: never written to
        assert np.array_equal(getattr(geo, f), value)
    assert polyline_geometry(geo) is geo


def test_a_leg_too_short_to_fly_is_rejected() -> None:
    with pytest.raises(ValueError, match="leg 1"):
        polyline_geometry(np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0], [1000.0, 0.5, 100.0]]))
