"""The yardstick: a deterministic search for the shortest path that satisfies the hard constraints.

Theta* (Nash, Daniel, Koenig and Felner 2007, "Theta*: any-angle path planning on grids") over a 3D
lattice of the flight space, then string pulling and a continuous relaxation of the vertices. The
result is a feasible path (as far as the listed constraints go) whose length is a near-lower bound on
what an optimizer of the same problem can reach: the lattice and the conservative terrain envelope
make it slightly longer than the true optimum, never shorter than a feasible path can be.

Lattice: nodes every `cell_m` horizontally (x = i * cell_m, y = j * cell_m) and every `layer_m`
vertically, from the ceiling down. A node is valid when it lies at or above the floor (the terrain
envelope + min clearance, `PathProblem.floor_m`), at or below the ceiling, and outside every wind
sphere. Each node is linked to the nodes within `reach` cells horizontally on its own layer and
within `climb_reach` cells on the layers just above and below, where the climb or dive angle of the
link is within the profile's limits.

Edges (line of sight) are checked with the planner's rules: the leg is sampled every half cell of
the terrain envelope (at least as dense as `PathProblem`'s fine check), stays outside every wind
sphere (3D segment distance), below the ceiling, inside the flight space, and within the climb and
dive limits (eq 4); the legs that pass are then checked with `PathProblem.violations` itself, so
the search accepts exactly the legs the planner's evaluation accepts.

What is enforced: terrain clearance, ceiling, wind zones, flight-space bounds, climb and dive angle on
every leg (eq 4, 5, 9), and the turn angle (eq 3) between consecutive legs of the path Theta* builds
(a link is refused when it would turn the path by more than max_turn_deg at its parent). What is
not: the minimal leg length (eq 2) — a grid path bends where obstacles force it, legs can be short —
and the turn limit is only as good as the parent chain of Theta* (greedy: a node keeps the best
parent found, which may forbid a later, sharper-but-shorter continuation). The start heading is free
(the problem gives none).

Shapes: waypoints (n, 3) in the local frame (x east, y north, z up), metres.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from planner.problem import PathProblem

_CHECKED = ("terrain_m", "wind_zone_m", "ceiling_m", "climb_rad", "bounds_m")


@dataclass(frozen=True)
class ShortestPath:
    waypoints_m: np.ndarray  # (n, 3), start and target included
    length_m: float
    status: str  # "exact" (every leg passes PathProblem's checks), "approximate" or "failed"
    expansions: int
    raw_length_m: float  # Theta* before string pulling and relaxation
    turn_ok: bool  # every turn within max_turn_deg


class _Checker:
    """Vectorized leg and turn checks for one UAV."""

    def __init__(self, problem: PathProblem, sample_m: float) -> None:
        self.problem = problem
        p = problem.profile
        self.clearance = p.min_clearance_m
        self.ceiling = p.ceiling_m
        self.tan_climb = np.tan(np.radians(p.max_climb_deg))
        self.tan_dive = np.tan(np.radians(p.max_dive_deg))
        self.cos_turn = np.cos(np.radians(p.max_turn_deg))
        self.sample_m = sample_m
        self.x_max, self.y_max = problem.space.x_max_m, problem.space.y_max_m
        self.centres = problem.zone_centres_m
        self.radii = problem.zone_keepout_m  # radius + margins.wind_zone_m, as the planner

    def legs(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """Check of legs p0 -> p1 (K, 3) -> ok (K,): cheap tests first, then `exact_legs` on the survivors."""
        d = p1 - p0
        h = np.hypot(d[:, 0], d[:, 1])
        ok = (d[:, 2] <= self.tan_climb * h + 1e-9) & (-d[:, 2] <= self.tan_dive * h + 1e-9) & (h > 1e-6)
        ok &= (np.maximum(p0[:, 2], p1[:, 2]) <= self.ceiling) & (np.minimum(p0[:, 2], p1[:, 2]) >= 0.0)
        for q in (p0, p1):
            ok &= (q[:, 0] >= 0) & (q[:, 0] <= self.x_max) & (q[:, 1] >= 0) & (q[:, 1] <= self.y_max)
        for c, r in zip(self.centres, self.radii, strict=True):
            dd = np.einsum("ki,ki->k", d, d)
            t = np.clip(np.einsum("ki,ki->k", c - p0, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
            ok &= np.linalg.norm(p0 + t[:, None] * d - c, axis=-1) >= r
        if not ok.any():
            return ok
        idx = np.flatnonzero(ok)
        n = np.ceil(h[idx] / self.sample_m).astype(np.intp) + 1
        s = np.minimum(np.arange(int(n.max()))[None, :] / np.maximum(n - 1, 1)[:, None], 1.0)  # (k, n_max)
        x = p0[idx, 0, None] + s * d[idx, 0, None]
        y = p0[idx, 1, None] + s * d[idx, 1, None]
        z = p0[idx, 2, None] + s * d[idx, 2, None]
        clear = (z - self.clearance >= self.problem.grid.lookup(x, y)).all(-1)
        ok[idx] = clear
        # The planner's own check on the survivors, so that no leg passes here and fails there (the two
        # samplings hit different nodes of the envelope where it is steep).
        idx = np.flatnonzero(ok)
        if idx.size:
            ok[idx] = self.exact_legs(p0[idx], p1[idx])
        return ok

    def exact_legs(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """The planner's own check of legs p0 -> p1 (K, 3) -> ok (K,)."""
        v = self.problem.violations(np.stack([p0, p1], axis=1))
        return np.all([v[k] == 0 for k in _CHECKED], axis=0)

    def turns(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Turn at b of a -> b -> c within the limit (eq 3, horizontal projection). (K, 3) -> (K,)."""
        u = b[:, :2] - a[:, :2]
        w = c[:, :2] - b[:, :2]
        nu, nw = np.linalg.norm(u, axis=-1), np.linalg.norm(w, axis=-1)
        cos = np.einsum("ki,ki->k", u, w) / np.maximum(nu * nw, 1e-9)
        return (nu < 1e-6) | (nw < 1e-6) | (cos >= self.cos_turn - 1e-12)


def _length(wp: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(wp, axis=0), axis=-1).sum())


def shortest_path(
    problem: PathProblem,
    start_m: np.ndarray,
    target_m: np.ndarray,
    cell_m: float = 200.0,
    layer_m: float = 50.0,
    reach: int = 2,
    climb_reach: int = 3,
    enforce_turn: bool = True,
    max_expansions: int = 400_000,
) -> ShortestPath:
    """Theta* from start to target, then string pulling and vertex relaxation (see the module text)."""
    start = np.asarray(start_m, dtype=float)
    goal = np.asarray(target_m, dtype=float)
    chk = _Checker(problem, sample_m=0.5 * problem.grid.cell_m)
    nx = int(np.floor(problem.space.x_max_m / cell_m)) + 1
    ny = int(np.floor(problem.space.y_max_m / cell_m)) + 1
    ceiling = problem.profile.ceiling_m
    xs, ys = np.arange(nx) * cell_m, np.arange(ny) * cell_m
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    floor = problem.floor_m(gx, gy)
    nz = int(np.floor((ceiling - max(0.0, float(floor.min()))) / layer_m)) + 1
    zs = ceiling - np.arange(nz) * layer_m  # layer 0 at the ceiling
    valid = zs[:, None, None] >= floor[None]  # (nz, ny, nx)
    pts = np.stack(np.broadcast_arrays(gx[None], gy[None], zs[:, None, None]), axis=-1).reshape(-1, 3)
    for c, r in zip(problem.zone_centres_m, problem.zone_keepout_m, strict=True):
        valid &= (np.linalg.norm(pts - c, axis=-1) > r).reshape(valid.shape)
    n_grid = valid.size
    S, G = n_grid, n_grid + 1  # two extra nodes: start and goal
    coords = np.concatenate([pts, start[None], goal[None]])
    valid_flat = np.concatenate([valid.ravel(), [True, True]])

    # Neighbour offsets (dk, dj, di) in layers, rows, columns.
    offs = []
    for dk in (-1, 0, 1):
        r = reach if dk == 0 else climb_reach
        for dj in range(-r, r + 1):
            for di in range(-r, r + 1):
                if dk == 0 and dj == 0 and di == 0:
                    continue
                h = cell_m * np.hypot(di, dj)
                dz = -dk * layer_m  # layer index grows downwards
                if dz > chk.tan_climb * h or -dz > chk.tan_dive * h:
                    continue
                offs.append((dk, dj, di))
    offs = np.array(offs)

    def near_nodes(p: np.ndarray) -> np.ndarray:
        """Grid nodes around a free point (the start), within the neighbour offsets of its nearest node."""
        i, j = round(p[0] / cell_m), round(p[1] / cell_m)
        k = int(np.clip(round((ceiling - p[2]) / layer_m), 0, nz - 1))
        return _grid_neighbours(k, j, i)

    def _grid_neighbours(k: int, j: int, i: int) -> np.ndarray:
        kk, jj, ii = k + offs[:, 0], j + offs[:, 1], i + offs[:, 2]
        inside = (kk >= 0) & (kk < nz) & (jj >= 0) & (jj < ny) & (ii >= 0) & (ii < nx)
        flat = (kk * ny + jj) * nx + ii
        flat = flat[inside]
        return flat[valid_flat[flat]]

    goal_radius = cell_m * (climb_reach + 1.5)
    g = np.full(n_grid + 2, np.inf)
    parent = np.full(n_grid + 2, -1, dtype=np.intp)
    closed = np.zeros(n_grid + 2, dtype=bool)
    g[S] = 0.0
    parent[S] = S

    def h(idx):
        return np.linalg.norm(coords[idx] - goal, axis=-1)

    heap = [(float(h(S)), 0.0, S)]
    expansions = 0
    while heap and expansions < max_expansions:
        _f, g_s, s = heapq.heappop(heap)
        if closed[s] or g_s > g[s]:
            continue
        if s == G:
            break
        closed[s] = True
        expansions += 1
        if s == S:
            cand = near_nodes(start)
        else:
            k, rem = divmod(s, ny * nx)
            j, i = divmod(rem, nx)
            cand = _grid_neighbours(k, j, i)
        if np.linalg.norm(coords[s] - goal) <= goal_radius:
            cand = np.append(cand, G)
        cand = cand[~closed[cand]]
        if cand.size == 0:
            continue
        ps = parent[s]
        pc = coords[cand]
        # Path 1: s -> s'. Path 2 (Theta*): parent(s) -> s', skipping s.
        both = chk.legs(
            np.concatenate([np.broadcast_to(coords[s], pc.shape), np.broadcast_to(coords[ps], pc.shape)]),
            np.concatenate([pc, pc]),
        )
        ok1, ok2 = both[: len(cand)], both[len(cand) :]
        if ps == s:
            ok2[:] = False
        if enforce_turn:
            if ps != s:
                ok1 &= chk.turns(np.broadcast_to(coords[ps], pc.shape), np.broadcast_to(coords[s], pc.shape), pc)
            pps = parent[ps]
            if pps != ps and ps != s:
                ok2 &= chk.turns(np.broadcast_to(coords[pps], pc.shape), np.broadcast_to(coords[ps], pc.shape), pc)
        c1 = np.where(ok1, g_s + np.linalg.norm(pc - coords[s], axis=-1), np.inf)
        c2 = np.where(ok2, g[ps] + np.linalg.norm(pc - coords[ps], axis=-1), np.inf)
        cost = np.minimum(c1, c2)
        better = cost < g[cand]
        if not better.any():
            continue
        cand, cost, via2 = cand[better], cost[better], (c2 <= c1)[better]
        g[cand] = cost
        parent[cand] = np.where(via2, ps, s)
        fv = cost + h(cand)
        for n_, c_, f_ in zip(cand.tolist(), cost.tolist(), fv.tolist(), strict=True):
            heapq.heappush(heap, (f_, c_, n_))

    if not np.isfinite(g[G]):
        wp = np.stack([start, goal])
        return ShortestPath(wp, _length(wp), "failed", expansions, np.inf, False)
    chain = [G]
    while chain[-1] != S:
        chain.append(int(parent[chain[-1]]))
    wp = coords[chain[::-1]].copy()
    raw = _length(wp)
    wp = _string_pull(wp, chk, enforce_turn)
    wp = _relax(wp, chk, enforce_turn)
    legs_ok = bool(chk.exact_legs(wp[:-1], wp[1:]).all())
    turn_ok = bool(chk.turns(wp[:-2], wp[1:-1], wp[2:]).all()) if len(wp) > 2 else True
    return ShortestPath(wp, _length(wp), "exact" if legs_ok else "approximate", expansions, raw, turn_ok)


def _turns_ok_at(wp: np.ndarray, idx: list[int], chk: _Checker) -> bool:
    idx = [i for i in idx if 0 < i < len(wp) - 1]
    if not idx:
        return True
    a = np.array(idx)
    return bool(chk.turns(wp[a - 1], wp[a], wp[a + 1]).all())


def _string_pull(wp: np.ndarray, chk: _Checker, enforce_turn: bool) -> np.ndarray:
    """Greedy shortcut: from each kept vertex, jump to the farthest later vertex in exact line of sight."""
    out = [0]
    i = 0
    n = len(wp)
    while i < n - 1:
        later = np.arange(n - 1, i, -1)
        ok = chk.exact_legs(np.broadcast_to(wp[i], (len(later), 3)), wp[later])
        j = i + 1
        for cand, good in zip(later.tolist(), ok.tolist(), strict=True):
            if not good:
                continue
            if enforce_turn and len(out) >= 2:
                trial = np.stack([wp[out[-2]], wp[i], wp[cand]])
                if not _turns_ok_at(trial, [1], chk):
                    continue
            j = cand
            break
        out.append(j)
        i = j
    return wp[out]


def _relax(wp: np.ndarray, chk: _Checker, enforce_turn: bool, passes: int = 60) -> np.ndarray:
    """Move each interior vertex towards the chord of its neighbours while both legs stay valid
    (PathProblem's check) and no turn breaks the limit; stop when a pass gains less than 1 cm."""
    wp = wp.copy()
    for _ in range(passes):
        before = _length(wp)
        for i in range(1, len(wp) - 1):
            a, b, c = wp[i - 1], wp[i], wp[i + 1]
            d = c - a
            t = np.clip(np.dot(b - a, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
            m = a + t * d
            for step in (1.0, 0.5, 0.25, 0.125, 0.0625):
                nb = b + step * (m - b)
                if np.linalg.norm(nb - a) + np.linalg.norm(c - nb) >= np.linalg.norm(b - a) + np.linalg.norm(c - b):
                    break
                if not chk.exact_legs(np.stack([a, nb]), np.stack([nb, c])).all():
                    continue
                trial = wp.copy()
                trial[i] = nb
                if enforce_turn and not _turns_ok_at(trial, [i - 1, i, i + 1], chk):
                    continue
                wp = trial
                break
        # Drop vertices that became collinear (or whose removal is valid).
        keep = [0]
        for i in range(1, len(wp) - 1):
            a, c = wp[keep[-1]], wp[i + 1]
            collinear = np.linalg.norm(np.cross(wp[i] - a, c - a)) < 1e-6 * max(np.linalg.norm(c - a), 1.0)
            if collinear and chk.exact_legs(a[None], c[None])[0]:  # same line, other samples: re-check
                continue
            keep.append(i)
        keep.append(len(wp) - 1)
        wp = wp[keep]
        if before - _length(wp) < 0.01:
            break
    return wp
