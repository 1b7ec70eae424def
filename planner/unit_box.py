"""The unit box [0, 1]^D as the CMA-ES strategies search it: a periodic, C^1 map from all of R onto [0, 1].

The strategies run unbounded in genotype space; a genotype g becomes a point of the box by the
linear-quadratic transformation N. Hansen's `cma` package uses for its box bounds (its
`BoundTransform`; the planner's default strategies, planner/batched_cmaes.py, need only this map and
its inverse, so importing `cma` and its statistics and plotting dependencies is left to
`--algorithm route+pycma` and the tests, which check every bit against it).

For a box [lb, ub] with margins al = au = a (for [0, 1]: a = min(1/2, max(1, |bound|) / 20) = 1/20),
the map is periodic with period p = 2 (ub - lb + al + au) = 2.2 and, in one period, reads

    identity                                   on [lb + a, ub - a]
    lb + (g - (lb - a))^2 / (4 a)              on [lb - a, lb + a]   (a parabola touching lb at lb - a)
    ub - (g - (ub + a))^2 / (4 a)              on [ub - a, ub + a]

with mirror images beyond lb - a and ub + a. A genotype is brought into [lb - a, ub + a] first: shifted
by whole periods when it lies more than half a box width beyond the mirrored margin, then reflected
about lb - a or ub + a. The arithmetic below is written in the order that makes it equal, bit for bit,
to the package's (tests/planner/test_unit_box.py), so plans do not change with the implementation.
"""

from __future__ import annotations

import numpy as np

LOWER = 0.0
UPPER = 1.0
MARGIN = min((UPPER - LOWER) / 2, max(1.0, abs(LOWER)) / 20)  # 0.05, the same for both bounds of [0, 1]
PERIOD = 2 * (UPPER - LOWER + MARGIN + MARGIN)
PERIOD_START = LOWER - 2 * MARGIN - (UPPER - LOWER) / 2.0
PERIOD_END = UPPER + 2 * MARGIN + (UPPER - LOWER) / 2.0


def to_unit(genotypes: np.ndarray) -> np.ndarray:
    """Genotypes of any shape -> their points in [0, 1] (same shape, a new array)."""
    y = np.array(genotypes, dtype=float)  # a copy: the caller's genotypes are told back unchanged
    far = (y < PERIOD_START) | (y > PERIOD_END)
    if far.any():
        y[far] -= PERIOD * ((y[far] - PERIOD_START) // PERIOD)
    above = y > UPPER + MARGIN
    y[above] -= 2 * (y[above] - UPPER - MARGIN)
    below = y < LOWER - MARGIN
    y[below] += 2 * (LOWER - MARGIN - y[below])
    low = y < LOWER + MARGIN
    y[low] = LOWER + (y[low] - (LOWER - MARGIN)) ** 2 / 4 / MARGIN
    high = y > UPPER - MARGIN
    y[high] = UPPER - (y[high] - (UPPER + MARGIN)) ** 2 / 4 / MARGIN
    return y


def to_genotype(points: np.ndarray) -> np.ndarray:
    """Points in [0, 1] of any shape -> the genotypes in [-a, 1 + a] that map onto them (ValueError outside).

    Element by element in Python floats, as the package computes it: its `x ** 0.5` on a float is C's
    pow(), which numpy's array power replaces by sqrt(), and the two may differ in the last bit. Used
    once per refinement on the start (F * D values)."""
    p = np.asarray(points, dtype=float)
    out = np.empty(p.shape)
    flat = out.reshape(-1)
    for k, v in enumerate(p.reshape(-1).tolist()):
        if not LOWER <= v <= UPPER:
            raise ValueError(f"to_genotype: {v} is outside the unit box")
        if v < LOWER + MARGIN:
            flat[k] = (LOWER - MARGIN) + 2 * (MARGIN * (v - LOWER)) ** 0.5
        elif v < UPPER - MARGIN:
            flat[k] = v
        else:
            flat[k] = (UPPER + MARGIN) - 2 * (MARGIN * (UPPER - v)) ** 0.5
    return out
