"""The stacked CMA-ES: it converges as fast as the `cma` package on the standard test functions, its
strategies do not interact, its step sizes respect the cap, and a seed fixes its search."""

from __future__ import annotations

import cma
import numpy as np
import pytest

from planner.batched_cmaes import BatchedStrategies

N = 18  # the planner's coordinates per UAV


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x**2, axis=-1)


_ROTATION = np.linalg.qr(np.random.default_rng(11).standard_normal((N, N)))[0]


def rotated_ellipsoid(x: np.ndarray) -> np.ndarray:
    """Condition number 1e4 on axes no coordinate lines up with: only a learned covariance solves it fast."""
    scale = 10.0 ** (2 * np.arange(N) / (N - 1))
    return np.sum((scale * (x @ _ROTATION.T)) ** 2, axis=-1)


def evaluations_to(f, target: float, x0: np.ndarray, seed: int) -> int:
    s = BatchedStrategies(x0[None, :], 0.5, np.random.default_rng(seed))
    for g in range(1, 3000):
        X = s.ask()
        y = f(X)
        if y.min() < target:
            return g * s.lam
        s.tell(X, y)
    raise AssertionError("no convergence in 3000 generations")


def package_evaluations_to(f, target: float, x0: np.ndarray, seed: int) -> int:
    es = cma.CMAEvolutionStrategy(x0, 0.5, {"verbose": -9, "seed": seed + 1})
    for g in range(1, 3000):
        X = es.ask()
        y = f(np.array(X))
        if y.min() < target:
            return g * es.popsize
        es.tell(X, y.tolist())
    raise AssertionError("no convergence in 3000 generations")


@pytest.mark.parametrize("f", [sphere, rotated_ellipsoid])
def test_it_converges_about_as_fast_as_the_cma_package(f):
    """Median evaluations to f < 1e-8 from the same start, five seeds each: within 1.25x of cma's
    (measured 2026-12-22: sphere 2388 vs 2292, rotated ellipsoid 6936 vs 6348; without the active
    update the ellipsoid took 9276)."""
    x0 = np.full(N, 1.0)
    ours = np.median([evaluations_to(f, 1e-8, x0, seed) for seed in range(5)])
    theirs = np.median([package_evaluations_to(f, 1e-8, x0, seed) for seed in range(5)])
    assert ours < 1.25 * theirs, (ours, theirs)


def test_the_stacked_strategies_do_not_interact():
    """Flocks 0 and 1 see the same objective in both runs, flock 2 a different one: flocks 0 and 1 take
    the same steps to the bit (each flock's draws and updates are its own slice of the stack)."""
    x0 = np.random.default_rng(3).uniform(-1, 1, (3, N))
    a = BatchedStrategies(x0, 0.3, np.random.default_rng(8))
    b = BatchedStrategies(x0, 0.3, np.random.default_rng(8))
    for _ in range(40):
        Xa, Xb = a.ask(), b.ask()
        ya, yb = sphere(Xa), sphere(Xb)
        yb[2] = rotated_ellipsoid(Xb[2] - 0.5)
        a.tell(Xa, ya)
        b.tell(Xb, yb)
    assert np.array_equal(a.mean[:2], b.mean[:2]) and np.array_equal(a.C[:2], b.C[:2])
    assert not np.allclose(a.mean[2], b.mean[2])


def test_every_coordinates_standard_deviation_stays_under_the_cap():
    """A linear objective drives the step size up without bound; the cap holds it at maxstd."""
    s = BatchedStrategies(np.zeros((2, N)), 0.1, np.random.default_rng(1), maxstd=1 / 3)
    for _ in range(60):
        X = s.ask()
        s.tell(X, X[..., 0])
        stds = s.sigma[:, None] * np.sqrt(np.diagonal(s.C, axis1=1, axis2=2))
        assert np.all(stds <= 1 / 3 + 1e-12)
    assert np.max(stds) > 0.33  # it did reach the cap
    assert np.all(s.mean[:, 0] < -5)  # and it minimized


def test_the_same_seed_gives_the_same_search():
    def run(seed: int) -> np.ndarray:
        s = BatchedStrategies(np.ones((2, N)), 0.2, np.random.default_rng(seed))
        for _ in range(20):
            X = s.ask()
            s.tell(X, rotated_ellipsoid(X))
        return s.mean

    assert np.array_equal(run(4), run(4))
    assert not np.array_equal(run(4), run(5))
