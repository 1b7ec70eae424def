"""Compiled kernels (numba, cached on disk): the path cost and constraints of planner.problem, one loop
per path instead of numpy's whole-population temporaries.

`evaluate_paths` computes exactly what `PathProblem._evaluate_numpy` computes (same formulas, same
terrain sampling rule, same order of violations, see planner/problem.py); tests/planner/test_kernels.py
checks every output against the numpy version on random and planned populations (equal to 1e-9
relative: the sums run in another order). The numpy version stays the reference and the fallback:
`CMPIO_KERNELS=0` in the environment, or numba missing, selects it (planner/compiled.py, which also
imports this module only when a kernel is first needed).

Compilation: `cache=True` keeps the machine code in `__pycache__` beside this file (or numba's user
cache when that is not writable), so only the first call on a machine pays the compile time
(benchmarks/planner_timing.py prints it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_VIOLATIONS = 8  # length, min leg, turn, climb, ceiling, bounds, terrain, wind zone (problem.VIOLATION_SCALES)


@njit(cache=True, inline="always")
def _lookup(grid: np.ndarray, inv_cell: float, x: float, y: float) -> float:
    ny, nx = grid.shape
    i = int(x * inv_cell + 0.5)  # truncation toward zero, as numpy's astype(intp)
    j = int(y * inv_cell + 0.5)
    i = min(max(i, 0), nx - 1)
    j = min(max(j, 0), ny - 1)
    return grid[j, i]


@njit(cache=True, inline="always")
def _segment_point(p0x, p0y, p0z, dx, dy, dz, cx, cy, cz) -> float:
    wx, wy, wz = cx - p0x, cy - p0y, cz - p0z
    dd = dx * dx + dy * dy + dz * dz
    t = (wx * dx + wy * dy + wz * dz) / (dd if dd > 0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    ex, ey, ez = wx - t * dx, wy - t * dy, wz - t * dz
    return math.sqrt(ex * ex + ey * ey + ez * ez)


@njit(cache=True)
def evaluate_paths(
    wp,  # (n, m, 3)
    limits,  # (max_length, min_leg, max_turn_rad, max_climb_rad, max_dive_rad, ceiling, min_clearance, sx, sy, tol)
    fine,  # (ny, nx) terrain envelope
    fine_cell,
    coarse,  # (NY, NX)
    coarse_cell,
    zones,  # (Z, 3) centres
    keepout,  # (Z,)
    peaks,  # (P, 2)
    cost,  # (k1, k2, k3, K, epsilon)
    scales,  # (N_VIOLATIONS,)
):
    n, m = wp.shape[0], wp.shape[1]
    n_leg = m - 1
    objective = np.empty(n)
    fitness = np.empty(n)
    f_h_out = np.empty(n)
    f_safe_out = np.empty(n)
    feasible = np.empty(n, dtype=np.bool_)
    length = np.empty(n)
    viol = np.zeros((n, N_VIOLATIONS))
    max_length, min_leg, max_turn, max_climb, max_dive = limits[0], limits[1], limits[2], limits[3], limits[4]
    ceiling, clearance, sx, sy, tol = limits[5], limits[6], limits[7], limits[8], limits[9]
    inv_fine, inv_coarse = 1.0 / fine_cell, 1.0 / coarse_cell
    k_fine = math.ceil(coarse_cell / fine_cell) + 1
    n_zone, n_peak = zones.shape[0], peaks.shape[0]
    h = np.empty(n_leg)
    seg = np.empty(n_leg)
    for p in range(n):
        # legs (eq 1, 2, 10)
        total = 0.0
        short = 0.0
        for i in range(n_leg):
            dx = wp[p, i + 1, 0] - wp[p, i, 0]
            dy = wp[p, i + 1, 1] - wp[p, i, 1]
            dz = wp[p, i + 1, 2] - wp[p, i, 2]
            h2 = dx * dx + dy * dy
            h[i] = math.sqrt(h2)
            seg[i] = math.sqrt(h2 + dz * dz)
            total += seg[i]
            short += max(0.0, min_leg - seg[i])
        viol[p, 0] = max(0.0, total - max_length)
        viol[p, 1] = short
        # eq 3: turn between consecutive horizontal projections
        turn = 0.0
        for i in range(n_leg - 1):
            ax = wp[p, i + 1, 0] - wp[p, i, 0]
            ay = wp[p, i + 1, 1] - wp[p, i, 1]
            bx = wp[p, i + 2, 0] - wp[p, i + 1, 0]
            by = wp[p, i + 2, 1] - wp[p, i + 1, 1]
            if h[i] > 1e-6 and h[i + 1] > 1e-6:
                c = (ax * bx + ay * by) / max(h[i] * h[i + 1], 1e-9)
                a = math.acos(min(max(c, -1.0), 1.0))
                turn += max(0.0, a - max_turn)
        viol[p, 2] = turn
        # eq 4 (climb and dive), eq 5 (ceiling), bounds
        climb = 0.0
        for i in range(n_leg):
            g = math.atan2(wp[p, i + 1, 2] - wp[p, i, 2], h[i])
            climb += max(0.0, g - max_climb) + max(0.0, -g - max_dive)
        viol[p, 3] = climb
        ceil_v = 0.0
        bounds = 0.0
        z_mean = 0.0
        for i in range(m):
            x, y, z = wp[p, i, 0], wp[p, i, 1], wp[p, i, 2]
            ceil_v += max(0.0, z - ceiling)
            bounds += max(0.0, -x - tol) + max(0.0, x - sx - tol) + max(0.0, -y - tol) + max(0.0, y - sy - tol)
            bounds += max(0.0, -z - tol)
            z_mean += z
        viol[p, 4] = ceil_v
        viol[p, 5] = bounds
        # terrain: coarse samples every <= coarse cell, fine ones around the coarse samples that fail
        path_max = 0.0
        path_int = 0.0
        path_h = 0.0
        for i in range(n_leg):
            p0x, p0y = wp[p, i, 0], wp[p, i, 1]
            dx = wp[p, i + 1, 0] - p0x
            dy = wp[p, i + 1, 1] - p0y
            dz = wp[p, i + 1, 2] - wp[p, i, 2]
            z0 = wp[p, i, 2] - clearance
            path_h += h[i]
            count = math.ceil(h[i] / coarse_cell) + 1
            step = 1.0 / max(count - 1, 1)
            leg_max = 0.0
            leg_sum = 0.0
            for s in range(count):
                sc = s * step
                if _lookup(coarse, inv_coarse, p0x + sc * dx, p0y + sc * dy) > z0 + sc * dz:
                    for j in range(k_fine):
                        sf = min(max(sc + (j / (k_fine - 1) - 0.5) * step, 0.0), 1.0)
                        depth = max(_lookup(fine, inv_fine, p0x + sf * dx, p0y + sf * dy) - (z0 + sf * dz), 0.0)
                        leg_max = max(leg_max, depth)
                        leg_sum += depth
            path_max = max(path_max, leg_max)
            path_int += leg_sum * (step * h[i] / (k_fine - 1))
        viol[p, 6] = path_max + path_int / max(path_h, 1.0)
        # wind zones (keep-out) and the threat distance of eq 13 (peaks: ground projection)
        wind = 0.0
        nearest_sum = 0.0
        for i in range(n_leg):
            p0x, p0y, p0z = wp[p, i, 0], wp[p, i, 1], wp[p, i, 2]
            dx = wp[p, i + 1, 0] - p0x
            dy = wp[p, i + 1, 1] - p0y
            dz = wp[p, i + 1, 2] - p0z
            nearest = 1e9
            for k in range(n_zone):
                d = _segment_point(p0x, p0y, p0z, dx, dy, dz, zones[k, 0], zones[k, 1], zones[k, 2])
                wind += max(0.0, keepout[k] - d)
                nearest = min(nearest, d)
            for k in range(n_peak):
                d = _segment_point(p0x, p0y, 0.0, dx, dy, 0.0, peaks[k, 0], peaks[k, 1], 0.0)
                nearest = min(nearest, d)
            nearest_sum += nearest
        viol[p, 7] = wind
        # cost, eq 10-16, and the penalty of problem.py
        z_mean /= m
        var = 0.0
        for i in range(m):
            var += (wp[p, i, 2] - z_mean) ** 2
        f_h = math.sqrt(var / n_leg)
        through = viol[p, 6] > 0 or wind > 0
        avg_r = max(nearest_sum / n_leg, 1.0)
        f_safe = cost[4] if through else cost[3] / avg_r
        fit = cost[0] * total + cost[1] * f_h + cost[2] * f_safe
        badness = 0.0
        for k in range(N_VIOLATIONS):
            badness += viol[p, k] / scales[k]
        ok = badness == 0
        objective[p] = fit if ok else fit + cost[4] * (1.0 + badness)
        fitness[p] = fit
        f_h_out[p] = f_h
        f_safe_out[p] = f_safe
        feasible[p] = ok
        length[p] = total
    return objective, fitness, f_h_out, f_safe_out, feasible, length, viol


@njit(cache=True, inline="always")
def _position(wp, frac, n, t, k):
    """Point at arc-length fraction t on path wp (n, 3) with fractions frac (n,), starting the leg
    search at leg k (t never decreases along a walk); returns (x, y, z, k). The leg is the number of
    interior fractions at or below t, as planner.cooperation.positions_at_fractions takes it."""
    while k < n - 2 and frac[k + 1] <= t:
        k += 1
    f0, f1 = frac[k], frac[k + 1]
    span = f1 - f0
    w = (t - f0) / span if span > 0 else 0.0
    return (
        wp[k, 0] + w * (wp[k + 1, 0] - wp[k, 0]),
        wp[k, 1] + w * (wp[k + 1, 1] - wp[k, 1]),
        wp[k, 2] + w * (wp[k + 1, 2] - wp[k, 2]),
        k,
    )


@njit(cache=True)
def _fractions_rows(wp):
    """Cumulative arc-length fraction at each waypoint of each path, (rows, n)."""
    rows, n = wp.shape[0], wp.shape[1]
    out = np.zeros((rows, n))
    for r in range(rows):
        for i in range(1, n):
            dx = wp[r, i, 0] - wp[r, i - 1, 0]
            dy = wp[r, i, 1] - wp[r, i - 1, 1]
            dz = wp[r, i, 2] - wp[r, i - 1, 2]
            out[r, i] = out[r, i - 1] + math.sqrt(dx * dx + dy * dy + dz * dz)
        total = out[r, n - 1]
        if total > 0:
            for i in range(n):
                out[r, i] /= total
    return out


@njit(cache=True)
def _boxes(paths):
    """Per path the bounding box of its waypoints, (P, 6): x, y, z minima then maxima. A path's legs
    lie inside it, so two paths are never closer than their boxes."""
    P, n = paths.shape[0], paths.shape[1]
    out = np.empty((P, 6))
    for p in range(P):
        for c in range(3):
            lo = hi = paths[p, 0, c]
            for i in range(1, n):
                v = paths[p, i, c]
                lo = min(lo, v)
                hi = max(hi, v)
            out[p, c] = lo
            out[p, c + 3] = hi
    return out


@njit(cache=True)
def min_separation_common(cand, ref, split, own, within_m):
    """planner.cooperation.min_separation_common in one loop per pair: cand (P, n, 3) candidates, ref
    (R, n, 3) references, all arriving together (T = 1), `split` the phase switch -> (min_early,
    min_late), each (P, R); inf where a phase is empty.

    Pruned by bounding boxes: own[p] is the reference that candidate p is not compared with (its own
    UAV; -1 for none: left inf). Per candidate the references are taken nearest box first, and the
    rest are left inf once a box lies at least within_m away and at least as far as the closest
    distance found so far: each of those pairs is then at least within_m apart (no shortfall below
    within_m) and no closer than a pair already computed (the candidate's closest distance stands).
    within_m = inf computes every pair."""
    P, n = cand.shape[0], cand.shape[1]
    R = ref.shape[0]
    fc = _fractions_rows(cand)
    fr = _fractions_rows(ref)
    cb = _boxes(cand)
    rb = _boxes(ref)
    early = np.full((P, R), np.inf)
    late = np.full((P, R), np.inf)
    K = 2 * n + 1
    bps = np.empty(K)
    gaps = np.empty(R)
    for p in range(P):
        for r in range(R):
            g2 = 0.0
            for c in range(3):
                d = max(cb[p, c] - rb[r, c + 3], rb[r, c] - cb[p, c + 3], 0.0)
                g2 += d * d
            gaps[r] = math.sqrt(g2)
        order = np.argsort(gaps, kind="mergesort")
        closest = np.inf
        for r in order:
            if r == own[p]:
                continue
            if gaps[r] >= within_m and gaps[r] >= closest:
                break
            # the merged, sorted breakpoints: both paths' fractions and the split
            i = j = 0
            placed = False
            for q in range(K):
                take_split = (not placed) and (i >= n or split <= fc[p, i]) and (j >= n or split <= fr[r, j])
                if take_split:
                    bps[q] = split
                    placed = True
                elif j >= n or (i < n and fc[p, i] <= fr[r, j]):
                    bps[q] = fc[p, i]
                    i += 1
                else:
                    bps[q] = fr[r, j]
                    j += 1
            kc = kr = 0
            ax, ay, az, kc = _position(cand[p], fc[p], n, bps[0], kc)
            bx, by, bz, kr = _position(ref[r], fr[r], n, bps[0], kr)
            r0x, r0y, r0z = ax - bx, ay - by, az - bz
            e_min = l_min = np.inf
            for q in range(1, K):
                ax, ay, az, kc = _position(cand[p], fc[p], n, bps[q], kc)
                bx, by, bz, kr = _position(ref[r], fr[r], n, bps[q], kr)
                r1x, r1y, r1z = ax - bx, ay - by, az - bz
                dx, dy, dz = r1x - r0x, r1y - r0y, r1z - r0z
                dd = dx * dx + dy * dy + dz * dz
                s = -(r0x * dx + r0y * dy + r0z * dz) / (dd if dd > 0 else 1.0)
                s = min(max(s, 0.0), 1.0)
                ex, ey, ez = r0x + s * dx, r0y + s * dy, r0z + s * dz
                d = math.sqrt(ex * ex + ey * ey + ez * ez)
                if bps[q] <= split:
                    e_min = min(e_min, d)
                if bps[q - 1] >= split:
                    l_min = min(l_min, d)
                r0x, r0y, r0z = r1x, r1y, r1z
            early[p, r] = e_min
            late[p, r] = l_min
            closest = min(closest, e_min, l_min)
    return early, late


@njit(cache=True)
def decode_positions(X, start, target, base_xy, left, z_min, z_max, grid, inv_cell, clearance):
    """planner.encoding.Encoding.decode where the floor is the terrain envelope's lookup + clearance:
    X (P, 2 n_free) -> waypoints (P, n_free + 2, 3), the same operations in the same order (so the
    same bits: tests/planner/test_kernels.py)."""
    P = X.shape[0]
    n_free = base_xy.shape[0]
    out = np.empty((P, n_free + 2, 3))
    span = z_max - z_min
    for p in range(P):
        for c in range(3):
            out[p, 0, c] = start[c]
            out[p, n_free + 1, c] = target[c]
        for k in range(n_free):
            lateral = X[p, 2 * k]
            x = base_xy[k, 0] + lateral * left[0]
            y = base_xy[k, 1] + lateral * left[1]
            floor = min(_lookup(grid, inv_cell, x, y) + clearance, z_max)
            out[p, k + 1, 0] = x
            out[p, k + 1, 1] = y
            out[p, k + 1, 2] = floor + (X[p, 2 * k + 1] - z_min) / span * (z_max - floor)
    return out


@njit(cache=True)
def run_out_separation(ta, va, tb, vb, skews, run_out_s):
    """planner.cooperation.run_out_separation_m for P pairs (ta, va, tb, vb each (P, 3)) over the
    given arrival skews, the same operations in the same order: (P,). The dot products add their
    three terms as numpy's einsum does (x z first, measured with numpy 2.x), so the planner's plans
    stay bit-identical with and without the kernel; tests/planner/test_kernels.py compares to 1e-9."""
    P = ta.shape[0]
    out = np.empty(P)
    for p in range(P):
        dx, dy, dz = ta[p, 0] - tb[p, 0], ta[p, 1] - tb[p, 1], ta[p, 2] - tb[p, 2]
        ex, ey, ez = va[p, 0] - vb[p, 0], va[p, 1] - vb[p, 1], va[p, 2] - vb[p, 2]
        dd = (ex * ex + ez * ez) + ey * ey  # einsum's order of the three terms (numpy 2.x): the same bits
        best = np.inf
        for s in skews:
            rx, ry, rz = dx - vb[p, 0] * s, dy - vb[p, 1] * s, dz - vb[p, 2] * s
            t = -((rx * ex + rz * ez) + ry * ey) / (dd if dd > 0 else 1.0)
            t = min(max(t, 0.0), run_out_s)
            qx, qy, qz = rx + t * ex, ry + t * ey, rz + t * ez
            best = min(best, math.sqrt(qx * qx + qy * qy + qz * qz))
        out[p] = best
    return out
