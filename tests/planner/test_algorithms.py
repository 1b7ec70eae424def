"""PIO (eq 17-22) and CM-PIO (eq 25-31) update rules, and whole runs."""

import json

import numpy as np
import pytest

from planner import cauchy, pio
from planner.plan import plan_scenario
from planner.world.scenario import scenario_from_dict
from tests.planner.conftest import flat_dict, small_budget


class FixedRng:
    """Stands in for np.random.Generator with known draws."""

    def __init__(self, value: float) -> None:
        self.value = value

    def random(self, shape):
        return np.full(shape, self.value)


def test_eq17_18_map_compass_by_hand():
    X = np.array([[[0.0, 0.0]]])
    V = np.array([[[10.0, -10.0]]])
    Xg = np.array([[100.0, 50.0]])
    lo, hi = np.array([[-1e3, -1e3]]), np.array([[1e3, 1e3]])
    X1, V1 = pio.map_compass_update(X, V, Xg, Nc=2, R=0.3, v_limit=1e3, lower=lo, upper=hi, rng=FixedRng(0.5))
    want_v = np.array([10.0, -10.0]) * np.exp(-0.6) + 0.5 * np.array([100.0, 50.0])
    np.testing.assert_allclose(V1[0, 0], want_v)
    np.testing.assert_allclose(X1[0, 0], want_v)


def test_velocity_and_position_limits():
    X = np.zeros((1, 1, 2))
    V = np.zeros((1, 1, 2))
    Xg = np.array([[5000.0, -5000.0]])
    X1, V1 = pio.map_compass_update(
        X, V, Xg, 1, 0.3, 1200.0, np.array([[-1e4, -500.0]]), np.array([[1e4, 1e4]]), FixedRng(1.0)
    )
    np.testing.assert_allclose(V1[0, 0], [1200.0, -1200.0])  # Table 4 speed range
    np.testing.assert_allclose(X1[0, 0], [1200.0, -500.0])  # clipped into the box


def test_eq19_21_landmark_centre_weights_good_pigeons_more():
    X = np.array([[[0.0], [10.0], [100.0], [1000.0]]])
    obj = np.array([[1.0, 2.0, 50.0, 60.0]])
    out = pio.landmark_update(X, obj, n_keep=2, rng=FixedRng(1.0))  # rand = 1: every pigeon lands on the centre
    centre = (0.0 * 1 + 10.0 * 0.5) / (1 + 0.5)
    np.testing.assert_allclose(out[0, :, 0], [centre, centre])
    assert out.shape == (1, 2, 1)


def test_eq20_flock_halves_down_to_a_floor():
    n, seen = 50, []
    for _ in range(8):
        n = pio.landmark_keep(n, 2)
        seen.append(n)
    assert seen == [25, 13, 7, 4, 2, 2, 2, 2]


def test_eq26_c1_is_standard_cauchy():
    c1 = cauchy.cauchy_c1(np.random.default_rng(0), (200_000,))
    assert abs(np.median(c1)) < 0.01
    # P(|c1| > 10) = 1 - 2/pi * atan(10) = 0.0635 for a standard Cauchy (a normal would give ~0)
    assert np.mean(np.abs(c1) > 10) == pytest.approx(1 - 2 / np.pi * np.arctan(10), abs=0.003)
    assert np.mean(c1 > 0) == pytest.approx(0.5, abs=0.005)


def test_eq30_c2_is_nonnegative_bounded_half_cauchy():
    c2 = cauchy.cauchy_c2(np.random.default_rng(0), (200_000,), c2_max=1.0)
    assert c2.min() >= 0.0 and c2.max() <= 1.0
    # truncated half-Cauchy: P(c2 <= 0.5) = atan(0.5) / atan(1)
    assert np.mean(c2 <= 0.5) == pytest.approx(np.arctan(0.5) / np.arctan(1.0), abs=0.005)
    assert cauchy.cauchy_c2(np.random.default_rng(1), (10_000,), c2_max=3.0).max() <= 3.0


def test_eq27_28_mutation_and_greedy_choice():
    X0 = np.array([[[1.0, 1.0], [2.0, 2.0]]])
    Xg = np.array([[0.0, 0.0]])
    c1 = np.array([[2.0, -0.5]])
    X1 = cauchy.cauchy_map_compass(X0, Xg, c1, np.full((1, 2), -10.0), np.full((1, 2), 10.0))
    np.testing.assert_allclose(X1[0], [[3.0, 3.0], [1.0, 1.0]])
    X, obj = cauchy.keep_better(X0, np.array([[5.0, 5.0]]), X1, np.array([[6.0, 4.0]]))
    np.testing.assert_allclose(X[0], [[1.0, 1.0], [1.0, 1.0]])
    np.testing.assert_allclose(obj[0], [5.0, 4.0])


def test_eq31_landmark_moves_towards_gbest():
    X = np.array([[[10.0], [-10.0]]])
    out = cauchy.cauchy_landmark(X, np.array([[0.0]]), np.array([[0.25, 1.0]]))
    np.testing.assert_allclose(out[0, :, 0], [7.5, 0.0])


@pytest.mark.parametrize("algorithm", ["pio", "cm-pio"])
def test_same_seed_same_plan_different_seed_different_plan(paper_dict, algorithm):
    s = scenario_from_dict(small_budget(paper_dict))
    a = json.dumps(plan_scenario(s, algorithm, seed=5, cooperative=False).to_dict())
    b = json.dumps(plan_scenario(s, algorithm, seed=5, cooperative=False).to_dict())
    c = json.dumps(plan_scenario(s, algorithm, seed=6, cooperative=False).to_dict())
    assert a == b
    assert a != c


def test_cm_pio_finds_feasible_paths_on_the_paper_scenario(paper):
    r = plan_scenario(paper, "cm-pio", seed=1, cooperative=False)
    assert all(u.feasible for u in r.uavs)
    for u in r.uavs:
        direct = np.linalg.norm(u.waypoints_m[-1] - u.waypoints_m[0])
        assert direct <= u.length_m < 1.25 * direct
        hist = np.array(u.best_objective_per_iteration)
        assert (np.diff(hist) <= 1e-9).all()  # elitist: the best never gets worse
    assert r.evaluations > 0


def test_flat_world_gives_nearly_straight_paths():
    s = scenario_from_dict(flat_dict(population=50, map_compass_iterations=100, landmark_iterations=50))
    r = plan_scenario(s, "cm-pio", seed=0, cooperative=False)
    for u in r.uavs:
        assert u.feasible
        assert u.length_m < 9000.0 * 1.06  # measured 0.3-4.8 % over the straight line on seeds 0-2
