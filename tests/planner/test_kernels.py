"""The compiled path cost (planner/kernels.py) against the numpy reference (PathProblem._evaluate):
every output equal to 1e-9 relative on random populations and on perturbed planned paths, in every
bundled scenario (formula and raster terrain, with and without wind zones and peaks); the compiled
decoding bit for bit equal to Encoding.decode's numpy version."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner import compiled
from planner.plan import plan_scenario
from planner.problem import PathProblem
from planner.world.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
pytestmark = pytest.mark.skipif(not compiled.ENABLED, reason="numba is not installed or CMPIO_KERNELS=0")


def _assert_same(problem: PathProblem, wp: np.ndarray) -> None:
    a = problem.evaluate(wp, use_compiled=True)
    b = problem.evaluate(wp, use_compiled=False)
    for field in ("objective", "fitness", "altitude_m", "threat", "length_m"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-9, atol=1e-9, err_msg=field)
    np.testing.assert_array_equal(a.feasible, b.feasible)
    assert list(a.violations) == list(b.violations)
    for key in a.violations:
        np.testing.assert_allclose(a.violations[key], b.violations[key], rtol=1e-9, atol=1e-7, err_msg=key)


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_random_populations(toml):
    s = load_scenario(toml)
    rng = np.random.default_rng(7)
    for i, u in enumerate(s.uavs[:2]):
        problem = PathProblem(s, i)
        start, target = np.array(u.start_m), np.array(u.target_m)
        m = s.algorithm.waypoints
        base = start + np.linspace(0.0, 1.0, m)[:, None] * (target - start)
        wp = base[None] + rng.normal(0.0, 1.0, (400, m, 3)) * np.array([1500.0, 1500.0, 300.0])
        wp[:, 0], wp[:, -1] = start, target
        wp[:5, 3] = wp[:5, 2]  # zero-length legs
        wp[5:10, 4, :2] = wp[5:10, 3, :2]  # vertical legs
        _assert_same(problem, wp.reshape(20, 20, m, 3))  # any leading shape


@pytest.mark.parametrize("toml", [ROOT / "scenarios" / n for n in ("plateau_3uav.toml", "jacksboro_dem.toml")],
                         ids=lambda p: p.stem)  # fmt: skip
def test_planned_paths_and_their_neighbours(toml):
    s = load_scenario(toml)
    plan = plan_scenario(s, seed=1).to_dict()
    rng = np.random.default_rng(3)
    for i, u in enumerate(plan["uavs"]):
        wp = np.asarray(u["waypoints_m"])
        near = wp[None] + rng.normal(0.0, 1.0, (300, *wp.shape)) * np.array([60.0, 60.0, 40.0])
        near[:, 0], near[:, -1] = wp[0], wp[-1]
        near[0] = wp
        problem = PathProblem(s, i)
        _assert_same(problem, near)
        assert problem.evaluate(near, use_compiled=True).feasible.sum() >= 1  # the plan itself, at least


@pytest.mark.parametrize("split", [0.0, 0.3, 0.8, 1.0])
def test_separation_kernel_equals_the_numpy_reference(split):
    from planner import cooperation as co

    rng = np.random.default_rng(11)
    F, M, n = 4, 60, 9
    base = np.linspace(0.0, 1.0, n)[:, None] * np.array([20000.0, 15000.0, 600.0])
    cand = base[None, None] + rng.normal(0.0, 1.0, (F, M, n, 3)) * np.array([1500.0, 1500.0, 100.0])
    ref = base[None] + rng.normal(0.0, 1.0, (F, n, 3)) * np.array([1500.0, 1500.0, 100.0])
    cand[0, 0] = ref[0]  # the same path: distance 0 throughout
    cand[1, 1, 3] = cand[1, 1, 2]  # a zero-length leg
    cand[2, 2] = ref[2] + np.array([300.0, 0.0, 0.0])  # parallel at 300 m
    ref[3] = ref[3, :1]  # a path that never moves (all fractions 0)
    a = co.min_separation_common(cand, ref, split, use_compiled=True)
    b = co.min_separation_common(cand, ref, split, use_compiled=False)
    for x, y in zip(a, b, strict=True):
        assert x.shape == (F, M, F)
        np.testing.assert_array_equal(np.isinf(x), np.isinf(y))
        finite = np.isfinite(y)
        np.testing.assert_allclose(x[finite], y[finite], rtol=1e-9, atol=1e-6)
    if split < 1.0:
        assert a[1][2, 2, 2] == pytest.approx(300.0)
    if split > 0.0:
        assert a[0][0, 0, 0] == pytest.approx(0.0, abs=1e-6)


def test_box_pruned_separation_keeps_every_shortfall_and_closest_distance():
    """Eight UAVs spread over 40 km, candidates of each against the others' references: the pruned kernel
    leaves most pairs uncomputed (inf) yet, per candidate, finds the same pairs closer than D and the
    same closest distance over the other UAVs as the numpy version that computes them all; what it
    computes is exact, and its own UAV's pair is never computed."""
    from planner import cooperation as co

    rng = np.random.default_rng(4)
    F, M, n, D = 8, 40, 9, 500.0
    base = np.linspace(0.0, 1.0, n)[:, None] * np.array([20000.0, 0.0, 300.0])
    offsets = np.arange(F)[:, None] * np.array([0.0, 5000.0, 0.0])  # lanes 5 km apart
    ref = base[None] + offsets[:, None] + rng.normal(0.0, 1.0, (F, n, 3)) * np.array([300.0, 300.0, 30.0])
    cand = ref[:, None] + rng.normal(0.0, 1.0, (F, M, n, 3)) * np.array([300.0, 2500.0, 30.0])
    cand[2, :5] = ref[3][None] + np.array([0.0, 200.0, 0.0])  # some candidates fly next to UAV 4's path
    e, late = co.min_separation_common(cand, ref, 0.8, use_compiled=True, within_m=D)
    e0, late0 = co.min_separation_common(cand, ref, 0.8, use_compiled=False)
    other = ~np.eye(F, dtype=bool)[:, None, :]
    assert np.isinf(e[~np.broadcast_to(other, e.shape)]).all()  # own pairs left out
    computed = np.isfinite(e) | np.isfinite(late)
    assert computed[np.broadcast_to(other, e.shape)].mean() < 0.5  # most pairs pruned
    np.testing.assert_allclose(e[computed], e0[computed], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(late[computed], late0[computed], rtol=1e-9, atol=1e-6)
    for a, b in ((e, e0), (late, late0)):
        np.testing.assert_array_equal(np.where(other, a < D, False), np.where(other, b < D, False))
    closest = np.where(other, np.minimum(e, late), np.inf).min(-1)
    closest0 = np.where(other, np.minimum(e0, late0), np.inf).min(-1)
    np.testing.assert_allclose(closest, closest0, rtol=1e-9, atol=1e-6)
    assert (closest[2, :5] < D).all()


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_compiled_decoding_gives_the_numpy_decodings_bits(toml):
    """Same operations in the same order: the same bits, inside the search box and far outside it
    (waypoints beyond the terrain grid take its edge, as TerrainGrid.lookup clamps), any leading shape."""
    from planner.plan import build_problems

    s = load_scenario(toml)
    _, encodings = build_problems(s)
    rng = np.random.default_rng(5)
    for e in encodings[:3]:
        assert e.floor_grid is not None
        X = e.random_positions(rng, 240)
        X[::4] = rng.uniform(e.lower - 3000.0, e.upper + 3000.0, (60, e.n_dim))
        for shape in ((240, e.n_dim), (4, 60, e.n_dim), (e.n_dim,)):
            x = X.reshape(shape) if len(shape) > 1 else X[0]
            a, b = e.decode(x, use_compiled=True), e.decode(x, use_compiled=False)
            assert a.shape == b.shape == (*shape[:-1], e.n_wp, 3)
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("skew_s", [0.0, 2.0, 2.3])
def test_run_out_kernel_equals_the_numpy_reference(skew_s):
    """Pairs flying apart, crossing and parallel (no closing speed), broadcast shapes as the planner
    passes them, and the pruned call; equal to 1e-9 (the same bits with numpy 2.x's einsum order)."""
    from planner import cooperation as co

    rng = np.random.default_rng(2)
    ta, tb = rng.uniform(0, 3000, (500, 3)), rng.uniform(0, 3000, (6, 3))
    va, vb = rng.normal(0, 40, (500, 3)), rng.normal(0, 40, (6, 3))
    va[:6] = vb  # parallel pairs on the diagonal below
    args = (ta[:, None], va[:, None], tb[None], vb[None], 10.0, skew_s)
    a = co.run_out_separation_m(*args, use_compiled=True)
    b = co.run_out_separation_m(*args, use_compiled=False)
    assert a.shape == b.shape == (500, 6)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    pa = co.run_out_separation_m(*args, within_m=800.0, use_compiled=True)
    pb = co.run_out_separation_m(*args, within_m=800.0, use_compiled=False)
    np.testing.assert_array_equal(np.isinf(pa), np.isinf(pb))
    np.testing.assert_allclose(pa[np.isfinite(pb)], pb[np.isfinite(pb)], rtol=1e-9, atol=1e-9)
    assert np.isinf(pb).any() and np.isfinite(pb).any()


def test_kernel_violations_are_the_problems_in_its_order():
    from planner import kernels
    from planner.problem import VIOLATION_SCALES

    assert len(VIOLATION_SCALES) == kernels.N_VIOLATIONS
