"""mission.circles: the vectorized ring gaps against the one-pair rule."""

from __future__ import annotations

import numpy as np

from mission.circles import Circle, ring_gap_m, signed_ring_gaps_m


def test_signed_ring_gaps_are_ring_gap_m_where_positive_and_broadcast() -> None:
    rng = np.random.default_rng(2)
    a = rng.uniform(-5e3, 5e3, size=(40, 2))
    b = rng.uniform(-5e3, 5e3, size=(60, 2))
    ra, rb = rng.uniform(50.0, 3000.0, 40), rng.uniform(50.0, 3000.0, 60)
    got = signed_ring_gaps_m(a[:, :1], a[:, 1:], ra[:, None], b[None, :, 0], b[None, :, 1], rb[None, :])
    assert got.shape == (40, 60)
    for i in range(40):
        for j in range(60):
            ca, cb = Circle((a[i, 0], a[i, 1], 0.0), ra[i], "cw"), Circle((b[j, 0], b[j, 1], 0.0), rb[j], "ccw")
            d = np.hypot(a[i, 0] - b[j, 0], a[i, 1] - b[j, 1])
            assert abs(max(got[i, j], 0.0) - ring_gap_m(ca, cb)) <= 1e-9  # np.hypot vs math.hypot: last bit
            assert abs(got[i, j] - max(d - ra[i] - rb[j], abs(ra[i] - rb[j]) - d)) <= 1e-9


def test_signed_ring_gaps_outside_inside_and_crossing() -> None:
    x = np.array([3000.0, 100.0, 900.0])
    got = signed_ring_gaps_m(0.0, 0.0, 1000.0, x, np.zeros(3), np.array([500.0, 200.0, 500.0]))
    assert got.tolist() == [1500.0, 700.0, -400.0]  # apart, one inside the other, crossing (0 in ring_gap_m)
