"""The live separation monitor: distances between the vehicles now and their predicted closest approach.

Each vehicle's last GLOBAL_POSITION_INT (local position and ground velocity) is stamped with its own
GPS UTC (`clock.VehicleClock`). The monitor brings every vehicle to one common instant (the latest
instant all live vehicles have reported, so nothing is extrapolated further than one telemetry gap),
and for each pair computes the distance then and the closest approach within `horizon_s` if both kept
their velocity and turn rate (`ahead`: a vehicle circling its hold is predicted on its circle, one on
a leg along the leg). A turn that is about to start is not foreseen: it is a warning with `horizon_s`
of lead, not a guarantee (the plan's separation is). Pure logic, no I/O.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Fix:
    """One vehicle's last position: UTC (s), local xyz (m), ground velocity east/north/up (m/s), and
    its turn rate (rad/s, positive clockwise seen from above)."""

    utc_s: float
    xyz_m: tuple[float, float, float]
    v_enu_mps: tuple[float, float, float]
    turn_radps: float = 0.0
    # On its route: the planned path ahead, (eta_s (n,), xy_m (n, 2)) on the schedule's clock, and where
    # the vehicle is on it now (tau_s, the keeper's schedule time): it is predicted along the plan.
    plan: tuple | None = None
    tau_s: float | None = None


@dataclass(frozen=True)
class PairState:
    a: str
    b: str
    distance_m: float  # at the common instant
    closest_m: float  # predicted closest approach within the horizon
    in_s: float  # when (from the common instant)


def ahead(fix: Fix, dt_s: np.ndarray) -> np.ndarray:
    """Positions (k, 3) `dt_s` (k,) after the fix. On its route (`fix.plan`): along the planned path at
    the planned pace from where it is now (so a planned turn is foreseen; after the last waypoint it
    holds the target). Otherwise turning at its turn rate at constant speed and climb (a coordinated
    turn: on a hold or an end loiter the prediction stays on the circle; on a leg the straight line)."""
    x, y, z = fix.xyz_m
    if fix.plan is not None and fix.tau_s is not None:
        eta, xy = fix.plan
        tau = fix.tau_s + dt_s
        px = np.interp(tau, eta, xy[:, 0])
        py = np.interp(tau, eta, xy[:, 1])
        # the plan's point now differs from the fix by the tracking error: carry that offset along
        ox = x - float(np.interp(fix.tau_s, eta, xy[:, 0]))
        oy = y - float(np.interp(fix.tau_s, eta, xy[:, 1]))
        return np.stack([px + ox, py + oy, np.full_like(tau, z)], axis=1)
    ve, vn, vu = fix.v_enu_mps
    w = fix.turn_radps
    if abs(w) < 1e-4:
        dx, dy = ve * dt_s, vn * dt_s
    else:
        # course chi clockwise from north: d(east)/dt = V sin chi, d(north)/dt = V cos chi, chi' = w
        v = math.hypot(ve, vn)
        chi = math.atan2(ve, vn)
        dx = v / w * (np.cos(chi) - np.cos(chi + w * dt_s))
        dy = v / w * (np.sin(chi + w * dt_s) - np.sin(chi))
    return np.stack([x + dx, y + dy, z + vu * dt_s], axis=1)


PREDICT_STEP_S = 1.0


def pair_states(fixes: dict[str, Fix], horizon_s: float = 60.0) -> tuple[float | None, list[PairState]]:
    """The common instant (None without two fixes) and every pair's distance and closest approach
    within `horizon_s` (each vehicle predicted by `ahead`, sampled every PREDICT_STEP_S)."""
    if len(fixes) < 2:
        return None, []
    now = min(f.utc_s for f in fixes.values())
    steps = np.arange(0.0, horizon_s + 1e-9, PREDICT_STEP_S)
    paths = {n: ahead(f, now - f.utc_s + steps) for n, f in fixes.items()}
    out = []
    for a, b in itertools.combinations(sorted(fixes), 2):
        d = np.linalg.norm(paths[b] - paths[a], axis=1)
        k = int(np.argmin(d))
        out.append(PairState(a, b, float(d[0]), float(d[k]), float(steps[k])))
    return now, out


def nearest(pairs: list[PairState], name: str) -> tuple[str | None, float]:
    """The nearest other vehicle of `name` and its distance (inf without one)."""
    best: tuple[str | None, float] = (None, math.inf)
    for p in pairs:
        if name in (p.a, p.b) and p.distance_m < best[1]:
            best = (p.b if p.a == name else p.a, p.distance_m)
    return best
