"""One UAV's path-planning problem: constraints (eq 1-5, 15, terrain and wind zones) and cost
(eq 10-13, 16), evaluated for a whole population of paths at once.

Wind zones are kept out with a margin: every leg must stay at least radius + `margins.wind_zone_m`
from every sphere's centre (`zone_keepout_m`), a hard constraint. The threat distance of eq 13
still measures to the centres.

Shapes: waypoints `(..., n_wp, 3)` -> every per-path output `(...)`.

Constraint handling (a feasibility rule written as a penalty): a path that violates any hard
constraint gets `objective = fitness + epsilon * (1 + sum_k v_k / s_k)`, where v_k is the amount of
violation k and s_k its scale (`VIOLATION_SCALES`). Epsilon (the paper's eq 12 penalty) is chosen
larger than any feasible fitness, so every infeasible path ranks behind every feasible one, and
among infeasible paths the one that violates less ranks first, which guides the search back into
the feasible region. Feasible paths have objective == fitness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner import compiled
from planner.world.scenario import Cost, Profile, Scenario, Space, WindZone
from planner.world.terrain import TerrainGrid

# Scales that turn each violation amount into "one unit of badness".
VIOLATION_SCALES = {
    "length_m": 1000.0,
    "min_leg_m": 100.0,
    "turn_rad": 0.1,
    "climb_rad": 0.05,
    "ceiling_m": 100.0,
    "bounds_m": 100.0,
    "terrain_m": 50.0,
    "wind_zone_m": 100.0,
}


BOUNDS_TOLERANCE_M = 1e-6
CHUNK_PATHS = 1024


@dataclass(frozen=True)
class Evaluation:
    """Per-path results, each of shape (...)."""

    objective: np.ndarray  # what the optimizer minimizes
    fitness: np.ndarray  # eq 16
    altitude_m: np.ndarray  # f_H, eq 11
    threat: np.ndarray  # f_safe, eq 12
    feasible: np.ndarray  # bool
    violations: dict[str, np.ndarray]  # name -> amount (unit in the name)
    length_m: np.ndarray  # the path's 3D length

    @property
    def distance_m(self) -> np.ndarray:
        """f_L of eq 10: the path length itself (one array, two names: the paper's and the plain one)."""
        return self.length_m


def segment_point_distance(p0: np.ndarray, p1: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from segments p0->p1 (..., k) to points c (..., k), broadcast; zero-length segments
    are points. Written per component (k is 2 or 3): einsum and norm cost more at these sizes."""
    k = p0.shape[-1]
    d = [p1[..., i] - p0[..., i] for i in range(k)]
    w = [c[..., i] - p0[..., i] for i in range(k)]
    dd = sum(x * x for x in d)
    t = np.clip(sum(a * b for a, b in zip(w, d, strict=True)) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.sqrt(sum((wi - t * di) ** 2 for wi, di in zip(w, d, strict=True)))


class PathProblem:
    """The constraints and cost of one UAV in one scenario."""

    def __init__(self, scenario: Scenario, uav_index: int, grid: TerrainGrid | None = None) -> None:
        uav = scenario.uavs[uav_index]
        self.profile: Profile = uav.profile
        self.space: Space = scenario.space
        self.cost: Cost = scenario.cost
        self.wind_zones: tuple[WindZone, ...] = scenario.wind_zones
        self.grid = grid if grid is not None else TerrainGrid.build(scenario.terrain, scenario.space)
        self.peaks_xy_m = np.array([[p.x_m, p.y_m] for p in scenario.terrain.peaks]).reshape(-1, 2)
        self.zone_centres_m = np.array([w.centre_m for w in scenario.wind_zones]).reshape(-1, 3)
        self.zone_radii_m = np.array([w.radius_m for w in scenario.wind_zones])
        self.zone_keepout_m = self.zone_radii_m + scenario.margins.wind_zone_m  # (n_zone,)
        p = self.profile
        self._kernel_args = (
            np.array([p.max_length_m, p.min_leg_m, np.radians(p.max_turn_deg), np.radians(p.max_climb_deg),
                      np.radians(p.max_dive_deg), p.ceiling_m, p.min_clearance_m, self.space.x_max_m,
                      self.space.y_max_m, BOUNDS_TOLERANCE_M]),
            np.ascontiguousarray(self.grid.upper_m),
            float(self.grid.cell_m),
            np.ascontiguousarray(self.grid.coarse_upper_m),
            float(self.grid.coarse_cell_m),
            np.ascontiguousarray(self.zone_centres_m, dtype=float),
            np.ascontiguousarray(self.zone_keepout_m, dtype=float),
            np.ascontiguousarray(self.peaks_xy_m, dtype=float),
            np.array([self.cost.k1, self.cost.k2, self.cost.k3, self.cost.threat_k_m2, self.cost.threat_epsilon]),
            np.array([VIOLATION_SCALES[k] for k in VIOLATION_SCALES]),
        )  # fmt: skip

    def floor_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Lowest height a waypoint at (x, y) may have: terrain envelope + min clearance."""
        return self.grid.lookup(x_m, y_m) + self.profile.min_clearance_m

    # ------------------------------------------------------------------ constraints

    @staticmethod
    def legs(wp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Leg vectors (..., n_leg, 3), their 3D lengths and horizontal lengths (..., n_leg)."""
        leg = np.diff(wp, axis=-2)
        h2 = leg[..., 0] ** 2 + leg[..., 1] ** 2
        return leg, np.sqrt(h2 + leg[..., 2] ** 2), np.sqrt(h2)

    def violations(
        self,
        wp: np.ndarray,
        zone_dist: np.ndarray | None = None,
        legs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> dict[str, np.ndarray]:
        """Amount of each hard-constraint violation per path (0 where satisfied)."""
        p = self.profile
        leg, leg_len, horiz = self.legs(wp) if legs is None else legs
        out: dict[str, np.ndarray] = {}
        out["length_m"] = np.maximum(0.0, leg_len.sum(-1) - p.max_length_m)  # eq 1
        out["min_leg_m"] = np.maximum(0.0, p.min_leg_m - leg_len).sum(-1)  # eq 2
        # eq 3: angle between consecutive horizontal projections.
        a0, a1 = leg[..., :-1, :2], leg[..., 1:, :2]
        n0, n1 = horiz[..., :-1], horiz[..., 1:]
        cosang = np.einsum("...i,...i->...", a0, a1) / np.maximum(n0 * n1, 1e-9)
        turn = np.arccos(np.clip(cosang, -1.0, 1.0))
        turn = np.where((n0 > 1e-6) & (n1 > 1e-6), turn, 0.0)
        out["turn_rad"] = np.maximum(0.0, turn - np.radians(p.max_turn_deg)).sum(-1)
        # eq 4, with separate climb and dive limits (the paper's single angle is both).
        gamma = np.arctan2(leg[..., 2], horiz)
        out["climb_rad"] = (
            np.maximum(0.0, gamma - np.radians(p.max_climb_deg)) + np.maximum(0.0, -gamma - np.radians(p.max_dive_deg))
        ).sum(-1)
        out["ceiling_m"] = np.maximum(0.0, wp[..., 2] - p.ceiling_m).sum(-1)  # eq 5
        sx, sy = self.space.x_max_m, self.space.y_max_m
        # Waypoints decoded on the edge of the box land within rounding error of the space's edge:
        # BOUNDS_TOLERANCE_M absorbs that, nothing more.
        tol = BOUNDS_TOLERANCE_M
        out["bounds_m"] = (
            np.maximum(0.0, -wp[..., 0] - tol)
            + np.maximum(0.0, wp[..., 0] - sx - tol)
            + np.maximum(0.0, -wp[..., 1] - tol)
            + np.maximum(0.0, wp[..., 1] - sy - tol)
            + np.maximum(0.0, -wp[..., 2] - tol)
        ).sum(-1)
        out["terrain_m"] = self._terrain_violation(wp, horiz)
        out["wind_zone_m"] = self._wind_violation(self.zone_distances_m(wp) if zone_dist is None else zone_dist)
        return out

    def _terrain_violation(self, wp: np.ndarray, horiz: np.ndarray) -> np.ndarray:
        """Deepest penetration below (terrain upper envelope + min clearance) along the path, plus the
        length-weighted mean penetration, so that a path that is less deep *and* shorter inside ranks
        better.

        Sampling rule, in two levels. Each leg is sampled every <= coarse_cell (400 m) against the
        coarse envelope, which bounds the fine envelope within coarse_cell of the sample: where a
        coarse sample clears, the whole stretch of leg nearest to it clears. Only the stretches of
        coarse samples that do not clear are sampled again every <= cell (50 m) against the fine
        envelope, which in turn bounds the true terrain within cell/2 of a sample (TerrainGrid). So
        no terrain can hide between samples, and legs high above the ground cost one sample per
        400 m."""
        g = self.grid
        lead = wp.shape[:-2]
        n_leg = wp.shape[-2] - 1
        p0 = wp[..., :-1, :].reshape(-1, 3)
        d = (wp[..., 1:, :] - wp[..., :-1, :]).reshape(-1, 3)
        h = horiz.reshape(-1)
        clear_z = p0[:, 2] - self.profile.min_clearance_m
        # Level 1: ragged coarse samples of every leg, flat.
        counts = np.ceil(h / g.coarse_cell_m).astype(np.intp) + 1
        starts = np.cumsum(counts) - counts
        step = 1.0 / np.maximum(counts - 1, 1)  # in leg-parameter units (a vertical leg has one sample)
        sc = (np.arange(int(counts.sum())) - np.repeat(starts, counts)) * np.repeat(step, counts)
        xc = np.repeat(p0[:, 0], counts) + sc * np.repeat(d[:, 0], counts)
        yc = np.repeat(p0[:, 1], counts) + sc * np.repeat(d[:, 1], counts)
        zc = np.repeat(clear_z, counts) + sc * np.repeat(d[:, 2], counts)
        fail = np.flatnonzero(g.lookup(xc, yc, coarse=True) > zc)
        leg_max = np.zeros(len(h))
        leg_int = np.zeros(len(h))
        if fail.size:
            # Level 2: K fine samples across the stretch [s - step/2, s + step/2] of each failed sample.
            k = int(np.ceil(g.coarse_cell_m / g.cell_m)) + 1
            legs = np.searchsorted(starts, fail, side="right") - 1  # sorted, as fail is
            offs = (np.arange(k) / (k - 1) - 0.5)[None, :] * step[legs, None]
            sf = np.clip(sc[fail, None] + offs, 0.0, 1.0)  # (n_fail, k)
            xf = p0[legs, 0, None] + sf * d[legs, 0, None]
            yf = p0[legs, 1, None] + sf * d[legs, 1, None]
            zf = clear_z[legs, None] + sf * d[legs, 2, None]
            depth = np.maximum(g.lookup(xf, yf) - zf, 0.0)
            first = np.concatenate([[0], np.flatnonzero(np.diff(legs)) + 1])
            uniq = legs[first]
            leg_max[uniq] = np.maximum.reduceat(depth.max(-1), first)
            # integral of depth over horizontal distance (sample depth x sample spacing)
            leg_int[uniq] = np.add.reduceat(depth.sum(-1), first) * (step[uniq] * h[uniq] / (k - 1))
        path_max = leg_max.reshape(*lead, n_leg).max(-1)
        path_len = np.maximum(h.reshape(*lead, n_leg).sum(-1), 1.0)
        path_mean = leg_int.reshape(*lead, n_leg).sum(-1) / path_len
        return path_max + path_mean

    def zone_distances_m(self, wp: np.ndarray) -> np.ndarray:
        """3D distance from every leg to every wind-zone centre, (..., n_leg, n_zone)."""
        return segment_point_distance(wp[..., :-1, None, :], wp[..., 1:, None, :], self.zone_centres_m)

    def peak_distances_m(self, wp: np.ndarray) -> np.ndarray:
        """Distance from every leg's ground projection to every peak centre, (..., n_leg, n_peak)."""
        return segment_point_distance(wp[..., :-1, None, :2], wp[..., 1:, None, :2], self.peaks_xy_m)

    def _wind_violation(self, zone_dist: np.ndarray) -> np.ndarray:
        """Summed depth of every leg's deepest point inside every sphere (eq 9) grown by the margin."""
        return np.maximum(0.0, self.zone_keepout_m - zone_dist).sum((-2, -1))

    # ------------------------------------------------------------------ cost

    def threat_distance_m(self, wp: np.ndarray, zone_dist: np.ndarray | None = None) -> np.ndarray:
        """avgR of eq 13: mean over legs of r_i, the distance from leg i to the nearest threat centre.
        Threats are the peaks (distance from the leg's ground projection to the peak's centre) and the
        wind zones (3D distance from the leg to the sphere's centre). Without threats: 1e9 m."""
        if zone_dist is None:
            zone_dist = self.zone_distances_m(wp)
        both = np.concatenate([self.peak_distances_m(wp), zone_dist], axis=-1)
        nearest = both.min(-1, initial=1e9)
        return nearest.mean(-1)

    def evaluate(self, wp: np.ndarray, use_compiled: bool | None = None) -> Evaluation:
        """Cost and constraints of every path in wp (..., n_wp, 3). With the compiled kernel
        (planner.kernels, the default where numba is installed) in one call; otherwise, in numpy,
        large batches are cut into chunks of CHUNK_PATHS paths so the flat terrain-sample arrays stay
        in cache. `use_compiled=False` asks for the numpy reference."""
        wp = np.asarray(wp, dtype=float)
        lead = wp.shape[:-2]
        n = int(np.prod(lead, dtype=np.int64))
        if compiled.wanted(use_compiled):
            return self._evaluate_compiled(wp)
        if n <= CHUNK_PATHS:
            return self._evaluate(wp)
        flat = wp.reshape(n, *wp.shape[-2:])
        parts = [self._evaluate(flat[i : i + CHUNK_PATHS]) for i in range(0, n, CHUNK_PATHS)]

        def join(values: list[np.ndarray]) -> np.ndarray:
            return np.concatenate(values).reshape(lead)

        return Evaluation(
            **{
                f: join([getattr(p, f) for p in parts])
                for f in ("objective", "fitness", "altitude_m", "threat", "feasible", "length_m")
            },
            violations={k: join([p.violations[k] for p in parts]) for k in parts[0].violations},
        )

    def _evaluate_compiled(self, wp: np.ndarray) -> Evaluation:
        lead = wp.shape[:-2]
        flat = np.ascontiguousarray(wp.reshape(-1, *wp.shape[-2:]))
        objective, fitness, f_h, f_safe, feasible, length, viol = compiled.kernels().evaluate_paths(
            flat, *self._kernel_args
        )
        return Evaluation(
            objective=objective.reshape(lead),
            fitness=fitness.reshape(lead),
            altitude_m=f_h.reshape(lead),
            threat=f_safe.reshape(lead),
            feasible=feasible.reshape(lead),
            violations={k: viol[:, i].reshape(lead) for i, k in enumerate(VIOLATION_SCALES)},
            length_m=length.reshape(lead),
        )

    def _evaluate(self, wp: np.ndarray) -> Evaluation:
        """The numpy reference of the cost and constraints (planner.kernels computes the same)."""
        zone_dist = self.zone_distances_m(wp)
        legs = self.legs(wp)
        viol = self.violations(wp, zone_dist, legs)
        f_l = legs[1].sum(-1)  # eq 10
        n = wp.shape[-2] - 1  # number of legs
        z = wp[..., 2]
        f_h = np.sqrt(((z - z.mean(-1, keepdims=True)) ** 2).sum(-1) / n)  # eq 11, 1/n as printed
        through = (viol["terrain_m"] > 0) | (viol["wind_zone_m"] > 0)
        avg_r = np.maximum(self.threat_distance_m(wp, zone_dist), 1.0)
        c = self.cost
        f_safe = np.where(through, c.threat_epsilon, c.threat_k_m2 / avg_r)  # eq 12-13
        fitness = c.k1 * f_l + c.k2 * f_h + c.k3 * f_safe  # eq 16
        badness = sum(viol[k] / VIOLATION_SCALES[k] for k in VIOLATION_SCALES)
        feasible = badness == 0
        objective = np.where(feasible, fitness, fitness + c.threat_epsilon * (1.0 + badness))
        return Evaluation(
            objective=objective,
            fitness=fitness,
            altitude_m=f_h,
            threat=f_safe,
            feasible=feasible,
            violations=viol,
            length_m=f_l,
        )
