"""The live separation monitor: distances between the vehicles now and their predicted closest approach.

Each vehicle's last GLOBAL_POSITION_INT (local position and ground velocity) is stamped with its own
GPS UTC (`clock.VehicleClock`). The monitor brings every vehicle to one common instant (the latest
instant all live vehicles have reported, so nothing is extrapolated further than one telemetry gap),
and for each pair computes the distance then and the closest approach within `horizon_s` if both kept
their velocity (closed form: t* = -(dp . dv) / |dv|^2, clipped to [0, horizon]). Straight-line
prediction is pessimistic in turns and blind to a turn that is about to start; it is a warning with
`horizon_s` of lead, not a guarantee (the plan's separation is). Pure logic, no I/O.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Fix:
    """One vehicle's last position: UTC (s), local xyz (m), ground velocity east/north/up (m/s)."""

    utc_s: float
    xyz_m: tuple[float, float, float]
    v_enu_mps: tuple[float, float, float]


@dataclass(frozen=True)
class PairState:
    a: str
    b: str
    distance_m: float  # at the common instant
    closest_m: float  # predicted closest approach within the horizon
    in_s: float  # when (from the common instant)


def at(fix: Fix, utc_s: float) -> np.ndarray:
    """The fix moved along its velocity to `utc_s`."""
    return np.asarray(fix.xyz_m) + np.asarray(fix.v_enu_mps) * (utc_s - fix.utc_s)


def pair_states(fixes: dict[str, Fix], horizon_s: float = 60.0) -> tuple[float | None, list[PairState]]:
    """The common instant (None without two fixes) and every pair's distance and closest approach."""
    if len(fixes) < 2:
        return None, []
    now = min(f.utc_s for f in fixes.values())
    pos = {n: at(f, now) for n, f in fixes.items()}
    out = []
    for a, b in itertools.combinations(sorted(fixes), 2):
        dp = pos[b] - pos[a]
        dv = np.asarray(fixes[b].v_enu_mps) - np.asarray(fixes[a].v_enu_mps)
        vv = float(dv @ dv)
        t = 0.0 if vv < 1e-9 else min(max(-float(dp @ dv) / vv, 0.0), horizon_s)
        out.append(PairState(a, b, float(np.linalg.norm(dp)), float(np.linalg.norm(dp + dv * t)), t))
    return now, out


def nearest(pairs: list[PairState], name: str) -> tuple[str | None, float]:
    """The nearest other vehicle of `name` and its distance (inf without one)."""
    best: tuple[str | None, float] = (None, math.inf)
    for p in pairs:
        if name in (p.a, p.b) and p.distance_m < best[1]:
            best = (p.b if p.a == name else p.a, p.distance_m)
    return best
