"""Cauchy mutant PIO operators, the paper's eq 23-31.

Shapes as in `planner.pio`: X (n_flock, n_pop, n_dim), X_gbest (n_flock, n_dim).
"""

from __future__ import annotations

import numpy as np


def cauchy_c1(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Eq 25-26: c1 = tan(pi (rand - 1/2)), a standard Cauchy draw (centred on 0, heavy tails).
    One draw per pigeon (the paper writes c1 as a scalar weight of the whole position)."""
    return np.tan(np.pi * (rng.random(shape) - 0.5))


def cauchy_c2(rng: np.random.Generator, shape: tuple[int, ...], c2_max: float = 1.0) -> np.ndarray:
    """Eq 29-30: c2 drawn from the half-Cauchy of eq 29, truncated to [0, c2_max].

    Eq 30 prints c2 = tan(2/pi * rand); the inverse of eq 29's CDF (2/pi) arctan(c2) = rand is
    c2 = tan(pi/2 * rand), which is unbounded as rand -> 1 and exceeds 1 half of the time, so the
    pigeon overshoots X_gbest (eq 31). We draw from the same half-Cauchy conditioned on c2 <= c2_max
    (inverse CDF: c2 = tan(rand * arctan(c2_max))): c2 >= 0, bounded, and with c2_max = 1 never
    beyond X_gbest."""
    return np.tan(rng.random(shape) * np.arctan(c2_max))


def cauchy_map_compass(
    X0: np.ndarray, X_gbest: np.ndarray, c1: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Eq 27: X' = X0 + c1 (X0 - X_gbest), clipped into the search box. c1: (F, M)."""
    X = X0 + c1[:, :, None] * (X0 - X_gbest[:, None, :])
    return np.clip(X, lower[:, None, :], upper[:, None, :])


def keep_better(X0: np.ndarray, obj0: np.ndarray, X1: np.ndarray, obj1: np.ndarray):
    """Eq 28: per pigeon, keep the mutant X' only if it is strictly better (ties keep X0)."""
    take = obj1 < obj0
    return np.where(take[:, :, None], X1, X0), np.where(take, obj1, obj0)


def cauchy_landmark(X: np.ndarray, X_gbest: np.ndarray, c2: np.ndarray) -> np.ndarray:
    """Eq 31: X = X + c2 (X_gbest - X); c2: (F, M). With c2 in [0, 1] the result stays between X
    and X_gbest, hence inside the (convex) search box."""
    return X + c2[:, :, None] * (X_gbest[:, None, :] - X)
