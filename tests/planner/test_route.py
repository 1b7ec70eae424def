"""The route stage: a grid route per UAV that goes round what blocks it and seeds the flocks."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from planner.flocks import IndependentFlocks
from planner.plan import build_problems, plan_scenario, seed_generator
from planner.route import _Grid, route_corners, route_position
from planner.world.scenario import load_scenario
from tests.cli.test_plan_cli import ROOT


@pytest.fixture(scope="module")
def narrow():
    scenario = load_scenario(ROOT / "scenarios" / "narrow_passage.toml")
    return scenario, *build_problems(scenario)


def _length(wp: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(wp, axis=0), axis=1).sum())


def test_the_route_is_in_the_box_deterministic_and_keeps_out_of_the_wind_zones(narrow):
    _scenario, problems, encodings = narrow
    for p, e in zip(problems, encodings, strict=True):
        pos = route_position(p, e)
        assert pos.shape == (e.n_dim,) and np.all(pos >= e.lower) and np.all(pos <= e.upper)
        assert np.array_equal(pos, route_position(p, e))  # no randomness
        wp = e.decode(pos)
        for c, r in zip(p.zone_centres_m, p.zone_radii_m, strict=True):  # waypoints outside each zone's cylinder
            assert np.all(np.hypot(wp[:, 0] - c[0], wp[:, 1] - c[1]) > r)


def test_the_pulled_route_joins_its_corners_only_through_free_cells(narrow):
    """Steps 1-3: every straight piece of the pulled route crosses no blocked cell, and the route is
    no longer than the grid's cell-by-cell path would be (string pulling only shortens)."""
    _, problems, encodings = narrow
    for p, e in zip(problems, encodings, strict=True):
        grid = _Grid(p, e, 250.0)
        assert grid.blocked.any() and not grid.blocked.all()  # the ridge and the zones block a part
        corners = route_corners(p, e, 250.0)
        assert np.allclose(corners[0], e.start_m[:2]) and np.allclose(corners[-1], e.target_m[:2])
        for a, b in itertools.pairwise(corners):
            assert grid.segment_free(a, b)
        straight = float(np.hypot(*(e.target_m[:2] - e.start_m[:2])))
        assert straight <= _length(np.column_stack([corners, np.zeros(len(corners))])) < 1.5 * straight
    blocked = np.argwhere(grid.blocked)[len(np.argwhere(grid.blocked)) // 2]
    centre = grid.point(blocked[0] * grid.ny + blocked[1])
    assert not grid.segment_free(centre - np.array([1.0, 0.0]), centre + np.array([1.0, 0.0]))


def test_no_route_when_everything_is_blocked(narrow):
    _scenario, problems, encodings = narrow
    p, e = problems[0], encodings[0]
    low = type(e)(**{**e.__dict__, "z_max_m": -1e6})  # a ceiling under every floor
    assert route_position(p, low) is None


def test_seeded_flocks_start_from_the_route(narrow):
    _, problems, encodings = narrow
    flocks = IndependentFlocks(problems, encodings)
    seeds = [route_position(p, e) for p, e in zip(problems, encodings, strict=True)]
    flocks.seed_positions = seeds
    X = flocks.initial(seed_generator(1), 20)
    for f, s in enumerate(seeds):
        assert np.array_equal(X[f, 0], s)
        near = np.abs(X[f, 1:4] - s) / (flocks.upper[f] - flocks.lower[f])
        assert np.all(near < 0.25)  # drawn around the route


def test_route_seeded_cm_pio_plans_shorter_than_cm_pio_on_narrow_passage(narrow):
    """The measured gain of the route stage, kept as a check (3 seeds, a small flock): the seeded
    variant's summed length is shorter on every seed (the corridor is found at once)."""
    scenario, _, _ = narrow
    from dataclasses import replace

    small = replace(
        scenario,
        algorithm=replace(scenario.algorithm, population=20, map_compass_iterations=30, landmark_iterations=15),
    )
    for seed in (1, 2, 3):
        plain = sum(u.length_m for u in plan_scenario(small, "cm-pio", seed).uavs)
        seeded = plan_scenario(small, "route+cm-pio", seed)
        assert seeded.algorithm == "route+cm-pio"
        assert sum(u.length_m for u in seeded.uavs) < plain, seed
