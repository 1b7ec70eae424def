"""What a pigeon's position encodes: the free waypoints of one path.

The paper's "dimension 9" with 11 waypoints: start and target are fixed, the 9 waypoints between
them are free. Each free waypoint k (k = 1..n-2) sits at the fraction k/(n-1) of the horizontal
start->target line and carries two coordinates: a lateral offset from that line (metres, positive to
the left of the direction of flight) and a height coordinate u in [0, ceiling] (metres). A position
is therefore a vector of 2 * (n - 2) numbers, laid out as [lat_1, u_1, lat_2, u_2, ...].

The height is terrain-following: u = 0 is the lowest allowed height at the waypoint (terrain
envelope + clearance), u = ceiling is the ceiling, linear in between; where the terrain rises above
the ceiling the waypoint sits at the floor and the path is infeasible (ceiling). Without this, most
random heights lie inside the terrain; with it, every waypoint clears the ground and only the legs
between waypoints can cut a hill. On the paper scenario (10 seeds, CM-PIO, independent) it shortened
the median paths from 30.6/27.7/24.8 km to 28.6/26.8/24.6 km.

Why not free (x, y, z) per waypoint: with a fixed along-track spacing the waypoints stay ordered, so
the path never folds back on itself, every leg is about (distance / (n-1)) long (well above l_min),
and the optimizer searches a 18-dimensional box instead of a 27-dimensional one. The lateral range
of each waypoint is the part of its lateral line that lies inside the flight space (and within
±lateral_limit_m), so the search box maps into the flight space and clipping to the box is the
repair for pigeons that leave it.

Array shapes: positions `(..., n_dim)`, waypoints `(..., n_wp, 3)`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner import compiled


@dataclass(frozen=True)
class FloorGrid:
    upper_m: np.ndarray  # (ny, nx) terrain envelope at the nodes (TerrainGrid.upper_m)
    cell_m: float
    clearance_m: float


@dataclass(frozen=True)
class Encoding:
    start_m: np.ndarray  # (3,)
    target_m: np.ndarray  # (3,)
    n_wp: int
    lateral_limit_m: float
    z_min_m: float
    z_max_m: float
    # Optional terrain-following height coordinate: floor_m(x, y) is the lowest allowed height at
    # (x, y) (terrain envelope + clearance). The encoded coordinate u in [z_min, z_max] then maps to
    # z = floor + (u - z_min) / (z_max - z_min) * (z_max - floor), so every waypoint clears the ground.
    floor_m: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    space_xy_m: tuple[float, float] | None = None  # (x_max, y_max) of the flight space
    # The same floor as a grid for the compiled decode (planner.kernels.decode_positions): floor_m(x, y)
    # is then grid_lookup(x, y) + clearance_m, with TerrainGrid.lookup's rule on (upper_m, cell_m).
    floor_grid: FloorGrid | None = None

    def _lateral_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Per free waypoint, the lateral offsets that keep it inside [0, x_max] x [0, y_max]."""
        frac = np.arange(1, self.n_wp - 1) / (self.n_wp - 1)
        base = self.start_m[:2] + frac[:, None] * (self.target_m[:2] - self.start_m[:2])
        lo = np.full(len(frac), -self.lateral_limit_m)
        hi = np.full(len(frac), self.lateral_limit_m)
        if self.space_xy_m is not None:
            _, left = self._frame()
            for axis, top in enumerate(self.space_xy_m):
                if abs(left[axis]) < 1e-12:
                    continue
                a = (0.0 - base[:, axis]) / left[axis]
                b = (top - base[:, axis]) / left[axis]
                lo = np.maximum(lo, np.minimum(a, b))
                hi = np.minimum(hi, np.maximum(a, b))
        return lo, np.maximum(hi, lo)

    @property
    def n_free(self) -> int:
        return self.n_wp - 2

    @property
    def n_dim(self) -> int:
        return 2 * self.n_free

    @property
    def lower(self) -> np.ndarray:
        lo, _ = self._lateral_range()
        return np.stack([lo, np.full_like(lo, self.z_min_m)], axis=-1).reshape(-1)

    @property
    def upper(self) -> np.ndarray:
        _, hi = self._lateral_range()
        return np.stack([hi, np.full_like(hi, self.z_max_m)], axis=-1).reshape(-1)

    def _frame(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.target_m[:2] - self.start_m[:2]
        norm = float(np.hypot(*d))
        along = d / norm if norm > 0 else np.array([1.0, 0.0])
        left = np.array([-along[1], along[0]])
        return along, left

    def decode(self, positions: np.ndarray, use_compiled: bool | None = None) -> np.ndarray:
        """positions (..., n_dim) -> waypoints (..., n_wp, 3), start and target included. With a
        floor_grid and the compiled kernels (the default where numba is installed) in one kernel call,
        the same numbers; `use_compiled=False` asks for this numpy version."""
        positions = np.asarray(positions, dtype=float)
        lead = positions.shape[:-1]
        frac = np.arange(1, self.n_wp - 1) / (self.n_wp - 1)  # (n_free,)
        _, left = self._frame()
        base_xy = self.start_m[:2] + frac[:, None] * (self.target_m[:2] - self.start_m[:2])
        fg = self.floor_grid
        if fg is not None and compiled.wanted(use_compiled):
            flat = np.ascontiguousarray(positions.reshape(-1, self.n_dim))
            wp = compiled.kernels().decode_positions(
                flat, self.start_m, self.target_m, base_xy, left, float(self.z_min_m), float(self.z_max_m),
                fg.upper_m, 1.0 / fg.cell_m, float(fg.clearance_m),
            )  # fmt: skip
            return wp.reshape(*lead, self.n_wp, 3)
        pairs = positions.reshape(*lead, self.n_free, 2)
        xy = base_xy + pairs[..., 0:1] * left
        z = pairs[..., 1:2]
        if self.floor_m is not None:
            floor = np.minimum(self.floor_m(xy[..., 0], xy[..., 1])[..., None], self.z_max_m)
            z = floor + (z - self.z_min_m) / (self.z_max_m - self.z_min_m) * (self.z_max_m - floor)
        free = np.concatenate([xy, z], axis=-1)
        start = np.broadcast_to(self.start_m, (*lead, 1, 3))
        target = np.broadcast_to(self.target_m, (*lead, 1, 3))
        return np.concatenate([start, free, target], axis=-2)

    def encode(self, waypoints: np.ndarray) -> np.ndarray:
        """Inverse of decode for waypoints that lie on their along-track stations."""
        waypoints = np.asarray(waypoints, dtype=float)
        _, left = self._frame()
        free = waypoints[..., 1:-1, :]
        lateral = (free[..., :2] - self.start_m[:2]) @ left
        z = free[..., 2]
        if self.floor_m is not None:
            floor = np.minimum(self.floor_m(free[..., 0], free[..., 1]), self.z_max_m)
            room = np.where(self.z_max_m > floor, self.z_max_m - floor, 1.0)
            z = self.z_min_m + np.clip((z - floor) / room, 0.0, 1.0) * (self.z_max_m - self.z_min_m)
        pairs = np.stack([lateral, z], axis=-1)
        return pairs.reshape(*waypoints.shape[:-2], self.n_dim)

    def random_positions(self, rng: np.random.Generator, n: int, n_modes: int = 3) -> np.ndarray:
        """Step 3: n random positions inside the box, drawn as smooth curves.

        The lateral offset and the height coordinate of each path are sums of the first n_modes
        half-sine modes sin(k pi s) along the path (s the along-track fraction) with random
        amplitudes (the k-th at most 1/k of the range), clipped into the box. Independent uniform
        draws per waypoint make zig-zags that break the turn and climb limits almost always, and a
        flock that starts with no feasible pigeon converges on the least bad one; smooth curves start
        most pigeons near feasibility and still span the whole box."""
        frac = np.arange(1, self.n_wp - 1) / (self.n_wp - 1)
        k = np.arange(1, n_modes + 1)
        modes = np.sin(np.pi * k[:, None] * frac[None, :])  # (K, n_free)
        lo, hi = self.lower.reshape(-1, 2).T, self.upper.reshape(-1, 2).T  # (2, n_free) each
        width = float(np.max(hi[0] - lo[0])) / 2
        lat = (rng.uniform(-1, 1, (n, n_modes)) * (width / k)) @ modes
        zr = self.z_max_m - self.z_min_m
        z = rng.uniform(self.z_min_m, self.z_max_m, (n, 1)) + (rng.uniform(-0.5, 0.5, (n, n_modes)) * (zr / k)) @ modes
        pos = np.stack([lat, z], axis=-1).reshape(n, -1)
        return np.clip(pos, self.lower, self.upper)

    def straight(self) -> np.ndarray:
        """The position of the straight start->target path (heights interpolated)."""
        frac = np.arange(1, self.n_wp - 1) / (self.n_wp - 1)
        z = self.start_m[2] + frac * (self.target_m[2] - self.start_m[2])
        return np.stack([np.zeros_like(z), z], axis=-1).reshape(-1)
