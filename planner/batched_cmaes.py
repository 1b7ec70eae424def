"""CMA-ES for all flocks at once: one array per state variable, one update per generation.

The `cma` package runs one strategy object per flock; its ask/tell are Python-level work of about
1 ms per flock per generation, three quarters of a 3-UAV plan (benchmarks/planner_timing.py, 2026-12-22:
0.17 s of a 0.29 s plateau_3uav plan; planner/cmaes.py `PackageStrategies`). Here the F strategies
are stacked -- mean (F, D), step size (F,), covariance (F, D, D), evolution paths (F, D) -- and every
generation is a handful of numpy calls on the whole stack, eigendecompositions included (numpy's
`eigh` takes stacks).

The algorithm is the (mu/mu_w, lambda)-CMA-ES with rank-one and rank-mu covariance updates and
cumulative step-size adaptation, with the default parameters of N. Hansen, "The CMA Evolution
Strategy: A Tutorial", arXiv:1604.00772 (2016), Appendix A (population 4 + floor(3 ln N), the
recombination weights of its eq 49-53 with the active, negative-weight covariance update of eq 46-47,
h_sigma stall of the rank-one path). Two things are `cma`'s
defaults rather than the tutorial's, kept so the search stays the one the benchmarks measured:
every coordinate's standard deviation is capped at MAXSTD of the unit box (cma's maxstd for bounds
[0, 1]), and the strategy searches the box through the same boundary transform (planner/unit_box.py,
cma's written out). Not kept: cma's lazy eigendecomposition (here every generation: 18 x 18, stacked,
microseconds) and its many options; the same seed does not give cma's samples.
"""

from __future__ import annotations

import math

import numpy as np


class BatchedStrategies:
    """F independent CMA-ES strategies in genotype space, started at x0 (F, D) with step size sigma0.

    ask() -> candidates (F, lam, D); tell(candidates, objective (F, lam)) updates every strategy.
    All draws come from `rng` (one standard-normal block per generation)."""

    def __init__(self, x0: np.ndarray, sigma0: float, rng: np.random.Generator, maxstd: float = math.inf):
        x0 = np.asarray(x0, dtype=float)
        F, N = x0.shape
        self.rng, self.maxstd = rng, float(maxstd)
        self.lam = 4 + int(3 * math.log(N))
        mu = self.lam // 2
        w = math.log((self.lam + 1) / 2) - np.log(np.arange(1, self.lam + 1))  # tutorial eq 49
        positive, negative = w[:mu], w[mu:]
        mueff = float(positive.sum() ** 2 / np.sum(positive**2))
        mueff_neg = float(negative.sum() ** 2 / np.sum(negative**2))
        self.cs = (mueff + 2) / (N + mueff + 5)
        self.ds = 1 + 2 * max(0.0, math.sqrt((mueff - 1) / (N + 1)) - 1) + self.cs
        self.cc = (4 + mueff / N) / (N + 4 + 2 * mueff / N)
        self.c1 = 2 / ((N + 1.3) ** 2 + mueff)
        self.cmu = min(1 - self.c1, 2 * (mueff - 2 + 1 / mueff) / ((N + 2) ** 2 + mueff))
        # eq 53: the negative weights' sum, the smallest of alpha_mu-, alpha_mueff- and alpha_posdef-
        alpha = min(1 + self.c1 / self.cmu, 1 + 2 * mueff_neg / (mueff + 2), (1 - self.c1 - self.cmu) / (N * self.cmu))
        self.weights = np.concatenate([positive / positive.sum(), alpha * negative / -negative.sum()])
        self.mu = mu
        self.chi_n = math.sqrt(N) * (1 - 1 / (4 * N) + 1 / (21 * N**2))  # E||N(0, I)||
        self.mueff = mueff
        self.mean = x0.copy()
        self.sigma = np.full(F, float(sigma0))
        self.C = np.broadcast_to(np.eye(N), (F, N, N)).copy()
        self.B = self.C.copy()
        self.sqrt_eig = np.ones((F, N))
        self.ps = np.zeros((F, N))
        self.pc = np.zeros((F, N))
        self.generation = 0
        self._cap_stds()

    def ask(self) -> np.ndarray:
        """(F, lam, D) candidates m + sigma B diag(sqrt eig) z."""
        z = self.rng.standard_normal((*self.mean.shape[:1], self.lam, self.mean.shape[1]))
        y = np.einsum("fke,fde->fkd", z * self.sqrt_eig[:, None, :], self.B)
        return self.mean[:, None, :] + self.sigma[:, None, None] * y

    def tell(self, candidates: np.ndarray, objective: np.ndarray) -> None:
        """Move every strategy towards its best half of `candidates` (lowest objective first)."""
        F, N = self.mean.shape
        order = np.argsort(objective, axis=1, kind="stable")
        ranked = np.take_along_axis(candidates, order[:, :, None], axis=1)
        y = (ranked - self.mean[:, None, :]) / self.sigma[:, None, None]
        y_w = np.einsum("k,fkd->fd", self.weights[: self.mu], y[:, : self.mu])
        self.mean = self.mean + self.sigma[:, None] * y_w

        # C^(-1/2) y = B diag(1 / sqrt eig) B^T y, for y_w and for every candidate's step
        def c_inv_sqrt(v: np.ndarray) -> np.ndarray:
            return np.einsum("fde,f...e->f...d", self.B, np.einsum("fed,f...e->f...d", self.B, v) / self._eig_shape(v))

        c_inv_sqrt_yw = c_inv_sqrt(y_w)
        self.ps = (1 - self.cs) * self.ps + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * c_inv_sqrt_yw
        self.generation += 1
        ps_norm = np.linalg.norm(self.ps, axis=1)
        stall = 1 - (1 - self.cs) ** (2 * self.generation)
        hsig = (ps_norm / math.sqrt(stall) < (1.4 + 2 / (N + 1)) * self.chi_n).astype(float)
        self.pc = (1 - self.cc) * self.pc + (hsig * math.sqrt(self.cc * (2 - self.cc) * self.mueff))[:, None] * y_w

        rank_one = np.einsum("fd,fe->fde", self.pc, self.pc)
        # eq 46: a negative weight scaled by N / ||C^(-1/2) y||^2, so the worst steps shrink C boundedly
        w = np.broadcast_to(self.weights, (F, self.lam)).copy()
        w[:, self.mu :] *= N / np.sum(c_inv_sqrt(y[:, self.mu :]) ** 2, axis=2)
        rank_mu = np.einsum("fk,fkd,fke->fde", w, y, y)
        lost = (1 - hsig) * self.cc * (2 - self.cc)  # the rank-one update's variance lost in a stall
        keep = 1 - self.c1 - self.cmu * float(self.weights.sum()) + self.c1 * lost
        self.C = keep[:, None, None] * self.C + self.c1 * rank_one + self.cmu * rank_mu
        self.sigma = self.sigma * np.exp((self.cs / self.ds) * (ps_norm / self.chi_n - 1))
        self._decompose()
        self._cap_stds()

    def _eig_shape(self, v: np.ndarray) -> np.ndarray:
        return self.sqrt_eig.reshape(self.sqrt_eig.shape[:1] + (1,) * (v.ndim - 2) + self.sqrt_eig.shape[1:])

    def _decompose(self) -> None:
        self.C = (self.C + np.swapaxes(self.C, 1, 2)) / 2
        eig, self.B = np.linalg.eigh(self.C)
        self.sqrt_eig = np.sqrt(np.maximum(eig, 1e-300))

    def _cap_stds(self) -> None:
        """sigma * sqrt(C_ii) <= maxstd for every coordinate: sigma is lowered where one exceeds it."""
        top = self.sigma * np.sqrt(np.max(np.diagonal(self.C, axis1=1, axis2=2), axis=1))
        self.sigma = np.where(top > self.maxstd, self.sigma * self.maxstd / top, self.sigma)
