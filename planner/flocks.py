"""Flock problems: how the pigeons of every UAV's sub-population are scored and led.

`IndependentFlocks` plans each UAV on its own (the paper's "plan without cooperation").
`CooperativeFlocks` is the co-evolution of Figure 3: each flock evolves on its own and meets the
others only when fitness is evaluated, through their current best paths (the reference set).

Cooperative objective (how eq 36-38 combine with the fitness): the hard cooperative requirements
(separation D / d against every other UAV's best path, overlapping arrival windows) are treated like
the hard path constraints: a pigeon that misses them gets `objective += epsilon * (1 + shortfall)`.
The coordination coefficient f_co = f_space + f_time does not change the objective; it decides
Step 4: among the m best pigeons (by objective) the one with the largest f_co leads its flock.

Arrival windows and cruise times are flown in the scenario's forecast wind (planner.wind_timing);
separation in time keeps the uniform-fraction model (cooperation), a planning approximation in wind.
"""

from __future__ import annotations

import numpy as np

from planner import cooperation as co
from planner import wind_timing as wt
from planner.encoding import Encoding
from planner.problem import PathProblem
from planner.world.scenario import Scenario

UNFLYABLE_TIME_S = 1e7  # stands for +inf (a leg the forecast wind does not let the UAV fly)


class IndependentFlocks:
    def __init__(self, problems: list[PathProblem], encodings: list[Encoding]) -> None:
        self.problems = problems
        self.encodings = encodings
        self.lower = np.stack([e.lower for e in encodings])
        self.upper = np.stack([e.upper for e in encodings])
        # Flocks whose UAVs share a profile are evaluated in one call (a path problem depends on the
        # UAV only through its profile; start and target are in the waypoints).
        groups: dict[int, list[int]] = {}
        for f, p in enumerate(problems):
            groups.setdefault(id(p.profile), []).append(f)
        self.groups = [np.array(g) for g in groups.values()]

    def set_reference(self, elite_X: np.ndarray) -> None:
        pass

    # Seeded variants (planner/route.py): per flock a route position that replaces the first pigeon,
    # and SEED_SHARE of the flock drawn around it (SEED_SPREAD of the search box); the rest random.
    seed_positions: list[np.ndarray | None] | None = None
    SEED_SHARE = 0.2
    SEED_SPREAD = 0.03

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Step 3: (F, n, D) random starting positions (a seeded variant: some around the route)."""
        X = np.stack([e.random_positions(rng, n) for e in self.encodings])
        if self.seed_positions is None:
            return X
        n_near = max(0, min(n - 1, round(self.SEED_SHARE * n) - 1))
        for f, pos in enumerate(self.seed_positions):
            if pos is None:
                continue
            width = self.upper[f] - self.lower[f]
            near = pos + rng.normal(0.0, 1.0, size=(n_near, pos.size)) * self.SEED_SPREAD * width
            X[f, 0] = pos
            X[f, 1 : 1 + n_near] = np.clip(near, self.lower[f], self.upper[f])
        return X

    def decode(self, X: np.ndarray) -> np.ndarray:
        """(F, M, D) -> waypoints (F, M, n_wp, 3)."""
        return np.stack([e.decode(x) for e, x in zip(self.encodings, X, strict=True)])

    def base_objective(self, wp: np.ndarray) -> np.ndarray:
        """Each path's own objective, (F, M)."""
        obj = np.empty(wp.shape[:2])
        for g in self.groups:
            obj[g] = self.problems[g[0]].evaluate(wp[g]).objective
        return obj

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        obj = self.base_objective(self.decode(X))
        return obj, np.zeros_like(obj)

    def leaders(self, objective: np.ndarray, coordination: np.ndarray) -> np.ndarray:
        return np.argmin(objective, axis=1)


class CooperativeFlocks(IndependentFlocks):
    def __init__(self, scenario: Scenario, problems: list[PathProblem], encodings: list[Encoding]) -> None:
        super().__init__(problems, encodings)
        c = scenario.cooperation
        # Planned separation keeps a margin over D and d for the flown deviation from the plan.
        self.D_m = c.early_separation_m + scenario.margins.separation_m
        self.d_m = c.late_separation_m + scenario.margins.separation_m
        # The run-outs past the targets keep d itself: their arrival skew is the margin for timing, which
        # is what separation_m stands for on the planned paths (docs/model.md: Constraints, margins).
        self.d_run_out_m = c.late_separation_m
        self.early_fraction = c.early_phase_fraction
        self.run_out_s, self.skew_s = scenario.margins.run_out_s, scenario.margins.arrival_skew_s
        self.n_s = c.time_coefficient_s
        self.m = c.leader_candidates
        self.epsilon = scenario.cost.threat_epsilon
        prof = [u.profile for u in scenario.uavs]
        self.vmin, self.vmax = co.planning_speed_range(
            np.array([p.min_mps for p in prof]), np.array([p.max_mps for p in prof])
        )
        self.vcruise = np.array([p.cruise_mps for p in prof])
        self.forecast = scenario.wind
        self.base_alt_m = scenario.origin.base_altitude_msl_m
        self.ref_X: np.ndarray | None = None
        self.set_reference(np.stack([e.straight() for e in encodings]))

    def set_reference(self, elite_X: np.ndarray) -> None:
        if self.ref_X is not None and np.array_equal(elite_X, self.ref_X):
            return
        self.ref_X = elite_X.copy()
        self.ref_wp = self.decode(elite_X[:, None, :])[:, 0]  # (F, n_wp, 3)
        self.ref_win, self.ref_cruise = self._times(self.ref_wp, self.vmin, self.vmax, self.vcruise)
        self.ref_T = co.common_arrival_time(self.ref_win, self.ref_cruise).time_s
        self.ref_run_out_vel = co.run_out_velocity_mps(self.ref_wp, self.ref_T)  # (F, 3)

    def _times(
        self, wp: np.ndarray, vmin: np.ndarray, vmax: np.ndarray, vcruise: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Arrival windows (..., 2) and cruise-speed times (...) of paths wp (..., n_wp, 3) in the wind."""
        fc, base = self.forecast, self.base_alt_m
        winds = None if fc.is_calm else wt.leg_winds_mps(wp, fc, base)
        window = np.stack(
            [wt.path_time_s(wp, vmax, fc, base, winds), wt.path_time_s(wp, vmin, fc, base, winds)], axis=-1
        )
        cruise = wt.path_time_s(wp, vcruise, fc, base, winds)
        if fc.is_calm:
            return window, cruise
        # A path the wind makes unflyable (+inf) ranks as very late, but with finite numbers.
        return np.minimum(window, UNFLYABLE_TIME_S), np.minimum(cruise, UNFLYABLE_TIME_S)

    def score(self, wp: np.ndarray) -> dict[str, np.ndarray]:
        """Cooperative terms of every flock's candidate paths wp (F, M, n_wp, 3) against the other
        flocks' current best paths. Returns arrays of shape (F, M)."""
        F = wp.shape[0]
        other = ~np.eye(F, dtype=bool)  # other[f, j]: j is another UAV than f
        window, cruise_self = self._times(wp, self.vmin[:, None], self.vmax[:, None], self.vcruise[:, None])
        t_min, t_max = window[..., 0], window[..., 1]  # (F, M)
        lo_o = np.where(other, self.ref_win[None, :, 0], -np.inf).max(-1)  # (F,)
        hi_o = np.where(other, self.ref_win[None, :, 1], np.inf).min(-1)
        gap = np.maximum(0.0, np.maximum(t_min, lo_o[:, None]) - np.minimum(t_max, hi_o[:, None]))  # eq 35
        if F > 1:
            # Common arrival: everyone at the same path fraction, so separation is checked with T = 1.
            # (pairs whose boxes are D apart and no nearer than the closest pair are not computed: exact
            # shortfalls and closest distances all the same)
            e_min, l_min = co.min_separation_common(
                wp, self.ref_wp, self.early_fraction, within_m=max(self.D_m, self.d_m)
            )  # (F, M, F)
            # Past the targets: straight run-outs at the mean ground speed of the reference's common T.
            # (only the pairs whose run-outs can come within d_run_out are computed: the rest add no shortfall)
            r_min = co.run_out_separation_m(
                wp[:, :, None, -1],
                co.run_out_velocity_mps(wp, self.ref_T)[:, :, None],
                self.ref_wp[None, None, :, -1],
                self.ref_run_out_vel[None, None],
                self.run_out_s,
                self.skew_s,
                within_m=self.d_run_out_m,
            )  # (F, M, F)
            short_pair = (
                np.maximum(0.0, self.D_m - e_min) / max(self.D_m, 1.0)
                + np.maximum(0.0, self.d_m - l_min) / max(self.d_m, 1.0)
                + np.maximum(0.0, self.d_run_out_m - r_min) / max(self.d_run_out_m, 1.0)
            )
            short = np.where(other[:, None, :], short_pair, 0.0).sum(-1)
            closest = np.where(other[:, None, :], np.minimum(e_min, l_min), np.inf).min(-1)
            gaps = np.where(
                other[:, None, :], np.abs(cruise_self[:, :, None] - self.ref_cruise[None, None, :]), 0.0
            ).max(-1)
        else:
            short = np.zeros_like(t_min)
            closest = np.zeros_like(t_min)
            gaps = np.zeros_like(t_min)
        f_space = np.where(short == 0, closest, 0.0)  # eq 37
        f_time = co.time_coefficient_from_gap(gaps, self.n_s, gap == 0)  # eq 38
        return {"shortfall": short + gap / 10.0, "f_co": f_space + f_time}

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wp = self.decode(X)
        base = self.base_objective(wp)
        s = self.score(wp)
        bad = s["shortfall"]
        return np.where(bad > 0, base + self.epsilon * (1.0 + bad), base), s["f_co"]  # f_co: eq 36

    def leaders(self, objective: np.ndarray, coordination: np.ndarray) -> np.ndarray:
        """Step 4: of the m best pigeons, the one with the largest coordination coefficient."""
        order = np.argsort(objective, axis=1, kind="stable")[:, : self.m]
        fco = np.take_along_axis(coordination, order, axis=1)
        return order[np.arange(len(order)), np.argmax(fco, axis=1)]
