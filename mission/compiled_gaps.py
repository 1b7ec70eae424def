"""The hold search's pair distances as one compiled loop (numba, cached on disk): what
`hold_gaps.HoldGaps.measure` computes with numpy, the same operations in the same order for each pair,
so the two give the same bits (tests/mission/test_compiled_gaps.py compares them on every pair of
random 8-UAV worlds; every call the 24- and 96-UAV grids make was replayed both ways when this was
written). numpy needs about 25 array passes per call and a (pairs, 91, 3) temporary for the final
tracks; here one pass over the pairs, each pair's tracks read in place.

Used only when the planner's kernels are loaded in the process already (`planner.compiled.loaded`):
importing numba costs more than the hold search of a small plan, and a plan that used the kernels has
paid for it (24 UAVs: 47.7 k pairs, 0.17 s in numpy, 0.03 s here).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _separation(h: float, v: float, need_m: float, step_m: float) -> float:
    """hold_gaps.separation_equivalent_m for one pair; v >= 0."""
    return max(math.hypot(h, v), need_m * v / step_m)


@njit(cache=True, inline="always")
def _entry(sx, sy, ex, ey, own_z, ox, oy, oz, r, later, need_m, step_m, swing_m) -> float:
    """hold_gaps.entry_gap_m for one entry against one hold."""
    if not later:
        return np.inf
    dz = oz - own_z
    dx, dy = ex - sx, ey - sy
    ll = dx * dx + dy * dy
    along = (ox - sx) * dx + (oy - sy) * dy
    t = 0.0 if ll == 0.0 else min(max(along / ll, 0.0), 1.0)
    nearest = math.hypot(sx + t * dx - ox, sy + t * dy - oy)
    farthest = max(math.hypot(sx - ox, sy - oy), math.hypot(ex - ox, ey - oy))
    if nearest <= r and r <= farthest:
        climb = 0.0
    elif r < nearest:
        climb = nearest - r
    else:
        climb = r - farthest
    near = climb
    if swing_m > 0.0:
        lo = abs(math.hypot(ex - ox, ey - oy) - r)
        near = min(climb, lo - swing_m if lo > swing_m else 0.0)
    if abs(dz) < step_m:
        return _separation(near, abs(dz), need_m, step_m)
    return climb if dz < 0 else np.inf


@njit(cache=True)
def pair_gaps(
    i, j, a, b,  # (m,) UAVs and their option indices
    start,  # (n, 2) launch sites
    end,  # (n, K, 2) climb-out ends
    centre,  # (n, K, 3) hold centres
    radius,  # (n, K)
    reach_centre,  # (n, K, 2)
    reach,  # (n, K)
    track,  # (n, K, T, 3) final tracks
    need_m, step_m, swing_m, prune,
):  # fmt: skip
    m = i.size
    out = np.empty(m)
    for p in range(m):
        u, w, oa, ob = i[p], j[p], a[p], b[p]
        gap = math.hypot(
            reach_centre[u, oa, 0] - reach_centre[w, ob, 0], reach_centre[u, oa, 1] - reach_centre[w, ob, 1]
        )
        gap = gap - reach[u, oa] - reach[w, ob]
        out[p] = gap
        if prune and not gap < need_m:
            continue
        hu, hw = centre[u, oa], centre[w, ob]
        ru, rw = radius[u, oa], radius[w, ob]
        dz = abs(hu[2] - hw[2])
        d = math.hypot(hu[0] - hw[0], hu[1] - hw[1])
        ring = max(max(d - ru - rw, abs(ru - rw) - d), 0.0)
        own = _entry(start[u, 0], start[u, 1], end[u, oa, 0], end[u, oa, 1], hu[2], hw[0], hw[1], hw[2], rw,
                     u > w, need_m, step_m, swing_m)  # fmt: skip
        other = _entry(start[w, 0], start[w, 1], end[w, ob, 0], end[w, ob, 1], hw[2], hu[0], hu[1], hu[2], ru,
                       w > u, need_m, step_m, swing_m)  # fmt: skip
        cheap = min(min(_separation(ring, dz, need_m, step_m), own), other)
        out[p] = cheap
        if prune and not cheap >= need_m:
            continue
        tu, tw = track[u, oa], track[w, ob]
        final = np.inf
        for t in range(tu.shape[0]):
            dx, dy = tu[t, 0] - tw[t, 0], tu[t, 1] - tw[t, 1]
            s = _separation(math.sqrt(dx * dx + dy * dy), abs(tu[t, 2] - tw[t, 2]), need_m, step_m)
            if s < final:
                final = s
        out[p] = min(cheap, final)
    return out
