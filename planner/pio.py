"""Pigeon-inspired optimization (Duan and Qiao 2014), the paper's eq 17-22.

Update rules on stacked sub-populations: positions `X` of shape (n_flock, n_pop, n_dim), one flock
(sub-population) per UAV. Every rule is one numpy expression over the whole array.
"""

from __future__ import annotations

import numpy as np


def map_compass_update(
    X: np.ndarray,
    V: np.ndarray,
    X_gbest: np.ndarray,
    Nc: int,
    R: float,
    v_limit: float,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Map and compass operator.

    X, V: (F, M, D); X_gbest: (F, D); lower, upper: (F, D). One uniform draw per coordinate.
    The velocity is limited to the evolution-speed range (-v_limit, v_limit) of Table 4 and the
    position is clipped into the search box (repair by projection)."""
    rand = rng.random(X.shape)
    V = V * np.exp(-R * Nc) + rand * (X_gbest[:, None, :] - X)  # eq 17
    V = np.clip(V, -v_limit, v_limit)
    X = np.clip(X + V, lower[:, None, :], upper[:, None, :])  # eq 18
    return X, V


def landmark_keep(n_current: int, n_min: int) -> int:
    """Eq 20: the flock halves every landmark iteration, but never below n_min pigeons (the paper
    does not say where halving stops; 50 -> 25 -> 13 -> 7 -> 4 -> 2 -> 2 ...)."""
    return max(int(np.ceil(n_current / 2)), n_min)


def landmark_update(X: np.ndarray, objective: np.ndarray, n_keep: int, rng: np.random.Generator) -> np.ndarray:
    """Landmark operator: keep the n_keep best pigeons of each flock, move them towards the
    fitness-weighted centre.

    X: (F, M, D); objective: (F, M), lower is better. Returns (F, n_keep, D).
    Eq 19 weights each pigeon by its fitness F(X) = fitness(X) (eq 22), which pulls the centre
    towards the *worse* pigeons when fitness is minimized; we weight by 1 / fitness instead (the
    intent of the operator: the centre of the good pigeons). Eq 19's extra factor N in the
    denominator is dropped: with it the "centre" is not a weighted mean of positions."""
    order = np.argsort(objective, axis=1, kind="stable")[:, :n_keep]
    X = np.take_along_axis(X, order[:, :, None], axis=1)
    obj = np.take_along_axis(objective, order, axis=1)
    weight = 1.0 / np.maximum(obj, 1e-12)  # (F, N)
    centre = (X * weight[:, :, None]).sum(1) / weight.sum(1)[:, None]  # eq 19
    rand = rng.random(X.shape)
    return X + rand * (centre[:, None, :] - X)  # eq 21
