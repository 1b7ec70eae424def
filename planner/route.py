"""The route stage: a deterministic first guess per UAV, found globally, to seed the flocks (Step 3).

Why: each UAV has a few distinct corridors (either side of a peak, through a gap or round it) and a
flock started at random often settles in a longer one; polishing cannot change the corridor. A grid
search finds the right corridor at once.

How (all on the planner's own terrain floor, ceiling and wind zones):
1. A horizontal grid of `cell_m` over the flight space. A cell is blocked where the floor (terrain
   envelope + clearance) is above the ceiling, or inside a wind zone's keep-out radius (radius + the
   margin; the zone is treated as a cylinder: conservative, a seed need not fly over a sphere).
2. Dijkstra over the 8-connected cells (scipy's csgraph) from the start's cell to the target's; edge
   weights are horizontal lengths.
3. String pulling: from each kept corner, the farthest later cell whose straight segment crosses no
   blocked cell (sampled every quarter cell) becomes the next corner.
4. Projection onto the encoding's stations: free waypoint k sits on the line across the start->target
   line at fraction k/(n-1); its lateral offset is where the pulled route first crosses that line.
5. Heights: each waypoint at the highest floor over its two neighbouring legs' horizontal spans (a
   conservative taut string: a leg's straight line then clears the floor below it), as the encoding's
   terrain-following coordinate.

The result is a position in the encoding's search box; it need not be feasible (the turn and climb
limits are not part of the grid search): the optimizer takes it from there.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from planner.encoding import Encoding
from planner.problem import PathProblem

DEFAULT_CELL_M = 250.0
_STEPS = ((1, 0), (0, 1), (1, 1), (1, -1))  # each undirected 8-neighbour edge once


class _Grid:
    def __init__(self, problem: PathProblem, enc: Encoding, cell_m: float) -> None:
        sp = problem.space
        self.cell_m = cell_m
        self.nx = max(2, int(np.ceil(sp.x_max_m / cell_m)) + 1)
        self.ny = max(2, int(np.ceil(sp.y_max_m / cell_m)) + 1)
        self.xs = np.linspace(0.0, sp.x_max_m, self.nx)
        self.ys = np.linspace(0.0, sp.y_max_m, self.ny)
        gx, gy = np.meshgrid(self.xs, self.ys, indexing="ij")  # (nx, ny)
        blocked = problem.floor_m(gx.ravel(), gy.ravel()).reshape(gx.shape) > enc.z_max_m
        for c, r in zip(problem.zone_centres_m, problem.zone_keepout_m, strict=True):
            blocked |= np.hypot(gx - c[0], gy - c[1]) < r
        self.blocked = blocked

    def cells(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest node (i, j) of every point of `pts` (n, 2)."""
        i = np.clip(np.rint(pts[:, 0] / (self.xs[1] - self.xs[0])).astype(int), 0, self.nx - 1)
        j = np.clip(np.rint(pts[:, 1] / (self.ys[1] - self.ys[0])).astype(int), 0, self.ny - 1)
        return i, j

    def index(self, xy: np.ndarray) -> tuple[int, int]:
        i, j = self.cells(np.asarray(xy, dtype=float)[None, :2])
        return int(i[0]), int(j[0])

    def point(self, k: int) -> np.ndarray:
        i, j = divmod(k, self.ny)
        return np.array([self.xs[i], self.ys[j]])

    def graph(self):
        free = ~self.blocked
        rows, cols, w = [], [], []
        ids = np.arange(self.nx * self.ny).reshape(self.nx, self.ny)
        for di, dj in _STEPS:
            i0, i1 = max(0, -di), self.nx - max(0, di)
            j0, j1 = max(0, -dj), self.ny - max(0, dj)
            a = ids[i0:i1, j0:j1]
            b = ids[i0 + di : i1 + di, j0 + dj : j1 + dj]
            ok = free.ravel()[a.ravel()] & free.ravel()[b.ravel()]
            length = self.cell_m * np.hypot(di, dj)
            rows.append(a.ravel()[ok])
            cols.append(b.ravel()[ok])
            w.append(np.full(int(ok.sum()), length))
        r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        n = self.nx * self.ny
        return coo_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n, n))

    def segment_free(self, p: np.ndarray, q: np.ndarray) -> bool:
        i, j = self.cells(_samples(p, q, self.cell_m))
        return not bool(self.blocked[i, j].any())


def _samples(p: np.ndarray, q: np.ndarray, cell_m: float) -> np.ndarray:
    """Points from p to q (both included) at most a quarter cell apart, (n, 2)."""
    n = max(2, int(np.ceil(np.hypot(*(q - p)) / (0.25 * cell_m))) + 1)
    return p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)


def _pull(grid: _Grid, pts: np.ndarray) -> np.ndarray:
    """String pulling: keep only the corners the straight line cannot skip."""
    out = [pts[0]]
    k = 0
    while k < len(pts) - 1:
        nxt = k + 1
        for m in range(len(pts) - 1, k + 1, -1):
            if grid.segment_free(pts[k], pts[m]):
                nxt = m
                break
        out.append(pts[nxt])
        k = nxt
    return np.array(out)


def _crossing_lateral(route_xy: np.ndarray, base: np.ndarray, along: np.ndarray, left: np.ndarray) -> float:
    """Lateral offset (along `left`) where the route first crosses the line through `base` normal to `along`."""
    s = (route_xy - base) @ along
    for a in range(len(s) - 1):
        if s[a] == 0.0:
            return float((route_xy[a] - base) @ left)
        if s[a] < 0.0 <= s[a + 1] or s[a] > 0.0 >= s[a + 1]:
            t = s[a] / (s[a] - s[a + 1])
            p = route_xy[a] + t * (route_xy[a + 1] - route_xy[a])
            return float((p - base) @ left)
    return 0.0


SLOPE_MARGIN = 0.9  # the route's climbs and dives stay within this fraction of the profile's limits


def _slope_limited(z_free: np.ndarray, xy: np.ndarray, enc: Encoding, problem: PathProblem) -> np.ndarray:
    """The lowest heights >= z_free whose legs climb and dive within the profile's limits: a dive too
    steep raises the waypoints after it, a climb too steep the ones before it (start and target are
    fixed; what cannot be met there is left to the optimizer)."""
    h = np.hypot(*np.diff(xy, axis=0).T)  # horizontal leg lengths, (n_wp - 1,)
    climb = np.tan(np.radians(problem.profile.max_climb_deg)) * SLOPE_MARGIN
    dive = np.tan(np.radians(problem.profile.max_dive_deg)) * SLOPE_MARGIN
    z = np.concatenate([[enc.start_m[2]], z_free, [enc.target_m[2]]])
    for _ in range(3):
        for k in range(1, len(z) - 1):  # forward: no steeper dive into k
            z[k] = max(z[k], z[k - 1] - dive * h[k - 1])
        for k in range(len(z) - 2, 0, -1):  # backward: no steeper climb out of k
            z[k] = max(z[k], z[k + 1] - climb * h[k])
    return np.minimum(z[1:-1], enc.z_max_m)


def route_corners(problem: PathProblem, enc: Encoding, cell_m: float = DEFAULT_CELL_M) -> np.ndarray | None:
    """The pulled horizontal route (n, 2) from start to target (steps 1-3), or None when the grid has
    no route."""
    grid = _Grid(problem, enc, cell_m)
    start, target = enc.start_m[:2], enc.target_m[:2]
    si, sj = grid.index(start)
    ti, tj = grid.index(target)
    grid.blocked[si, sj] = grid.blocked[ti, tj] = False  # the ends are given
    s_id, t_id = si * grid.ny + sj, ti * grid.ny + tj
    _, pred = dijkstra(grid.graph().tocsr(), indices=s_id, return_predecessors=True)
    if pred[t_id] < 0 and t_id != s_id:
        return None
    chain = [t_id]
    while chain[-1] != s_id:
        chain.append(int(pred[chain[-1]]))
    cells = np.array([grid.point(k) for k in reversed(chain)])
    return _pull(grid, np.vstack([start, cells[1:-1], target]) if len(cells) > 2 else np.vstack([start, target]))


def route_position(problem: PathProblem, enc: Encoding, cell_m: float = DEFAULT_CELL_M) -> np.ndarray | None:
    """The route stage's position (enc.n_dim,) for one UAV, or None when the grid has no route."""
    route = route_corners(problem, enc, cell_m)
    if route is None:
        return None
    start, target = enc.start_m[:2], enc.target_m[:2]
    along, left = enc._frame()
    frac = np.arange(1, enc.n_wp - 1) / (enc.n_wp - 1)
    bases = start + frac[:, None] * (target - start)
    lateral = np.array([_crossing_lateral(route, b, along, left) for b in bases])
    xy = np.vstack([start, bases + lateral[:, None] * left, target])

    # Heights: the highest floor along each waypoint's two legs, sampled every quarter cell.
    leg_max = []
    for p, q in itertools.pairwise(xy):
        pts = _samples(p, q, cell_m)
        leg_max.append(float(problem.floor_m(pts[:, 0], pts[:, 1]).max()))
    z = np.maximum(np.array(leg_max[:-1]), np.array(leg_max[1:]))  # per free waypoint
    z = _slope_limited(z, xy, enc, problem)
    floor_here = problem.floor_m(xy[1:-1, 0], xy[1:-1, 1])
    span = np.maximum(enc.z_max_m - floor_here, 1e-9)
    u = enc.z_min_m + np.clip((z - floor_here) / span, 0.0, 1.0) * (enc.z_max_m - enc.z_min_m)
    pos = np.stack([lateral, u], axis=-1).reshape(-1)
    return np.clip(pos, enc.lower, enc.upper)
