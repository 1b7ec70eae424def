"""Eq 6-8 against values worked by hand, and the grid envelope never under-estimating."""

import math

import numpy as np
import pytest

from planner.world.scenario import Peak, Space, Terrain
from planner.world.terrain import TerrainGrid, datum_height_m, peak_height_m, terrain_height_m


def terrain(**kw) -> Terrain:
    base = dict(
        a=10.0,
        b=0.2,
        c=0.1,
        d=0.6,
        e=1.0,
        f=1.0,
        g=0.1,
        datum_unit_m=1000.0,
        datum_scale_m=100.0,
        datum_offset_m=0.0,
        z0_m=0.0,
        peaks=(),
    )
    base.update(kw)
    return Terrain(**base)


def test_eq6_by_hand_at_origin_and_a_point():
    t = terrain()
    # x = y = 0 (km): sin(10) + 0 + 0.1 cos 0 + 1 cos 0 + 1 sin 0 + 0.1 cos 0 = sin(10) + 1.2
    assert datum_height_m(t, np.array(0.0), np.array(0.0)) == pytest.approx(100 * (math.sin(10) + 1.2))
    # x = 3 km, y = 4 km: r = 5
    x, y, r = 3.0, 4.0, 5.0
    want = (
        math.sin(y + 10) + 0.2 * math.sin(x) + 0.1 * math.cos(0.6 * r) + math.cos(x) + math.sin(r) + 0.1 * math.cos(y)
    )
    assert datum_height_m(t, np.array(3000.0), np.array(4000.0)) == pytest.approx(100 * want)


def test_eq7_peak_height_at_centre_and_one_scale_away():
    t = terrain(z0_m=20.0, peaks=(Peak(x_m=5000, y_m=4000, height_m=800, x_scale_m=2000, y_scale_m=1000),))
    assert peak_height_m(t, np.array(5000.0), np.array(4000.0)) == pytest.approx(820.0)
    assert peak_height_m(t, np.array(7000.0), np.array(4000.0)) == pytest.approx(20 + 800 / math.e)
    assert peak_height_m(t, np.array(5000.0), np.array(5000.0)) == pytest.approx(20 + 800 / math.e)


def test_eq8_is_the_max_of_datum_and_peaks():
    t = terrain(peaks=(Peak(x_m=5000, y_m=4000, height_m=800, x_scale_m=2000, y_scale_m=2000),))
    x = np.array([0.0, 5000.0, 19000.0])
    y = np.array([0.0, 4000.0, 19000.0])
    want = np.maximum(datum_height_m(t, x, y), peak_height_m(t, x, y))
    np.testing.assert_allclose(terrain_height_m(t, x, y), want)
    assert terrain_height_m(t, x, y)[1] == pytest.approx(800.0, abs=1e-6)


def test_grid_envelope_bounds_terrain_between_nodes(paper):
    grid = TerrainGrid.build(paper.terrain, paper.space)
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 20000, 200_000)
    y = rng.uniform(0, 20000, 200_000)
    true = terrain_height_m(paper.terrain, x, y)
    assert (grid.lookup(x, y) >= true).all()
    assert (grid.lookup(x, y, coarse=True) >= grid.lookup(x, y)).all()
    # and it is not uselessly loose
    assert float(np.median(grid.lookup(x, y) - true)) < 80.0
    assert grid.margin_m < 40.0


def test_flat_terrain_grid_is_flat():
    t = terrain(a=0, b=0, c=0, d=0, e=0, f=0, g=0, datum_scale_m=0.0)
    grid = TerrainGrid.build(t, Space(5000, 5000, 1000))
    assert np.allclose(grid.upper_m, 0.0)


def test_the_grid_built_in_bands_is_the_whole_grid_built_at_once(paper, monkeypatch):
    import planner.world.terrain as terrain

    t, space = paper.terrain, paper.space
    whole = TerrainGrid.build(t, space)
    # the envelope by its definition: node heights of the whole grid, 3x3 max with edges repeated
    xs = np.arange(int(np.ceil(space.x_max_m / 50.0)) + 1) * 50.0
    ys = np.arange(int(np.ceil(space.y_max_m / 50.0)) + 1) * 50.0
    gx, gy = np.meshgrid(xs, ys)
    padded = np.pad(terrain_height_m(t, gx, gy), 1, mode="edge")
    ny, nx = gx.shape
    block = np.max([padded[j : j + ny, i : i + nx] for j in range(3) for i in range(3)], axis=0)
    np.testing.assert_array_equal(whole.upper_m, block + whole.margin_m)
    monkeypatch.setattr(terrain, "BUILD_BAND_NODES", 1000)  # bands of 2 rows and a last short one
    terrain._build_grid.cache_clear()  # built again, not the cached envelope
    terrain.slope_bound.cache_clear()
    banded = TerrainGrid.build(t, space)
    assert banded is not whole
    np.testing.assert_array_equal(banded.upper_m, whole.upper_m)
    np.testing.assert_array_equal(banded.coarse_upper_m, whole.coarse_upper_m)


def test_the_slope_bound_in_bands_is_the_slope_bound_of_the_whole_grid(paper, monkeypatch):
    import planner.world.terrain as terrain

    t, space = paper.terrain, paper.space
    xs = np.arange(0.0, space.x_max_m + 25.0, 25.0)
    gx, gy = np.meshgrid(xs, np.arange(0.0, space.y_max_m + 25.0, 25.0))
    dzdy, dzdx = np.gradient(terrain_height_m(t, gx, gy), 25.0)
    grad = float(np.sqrt(dzdx**2 + dzdy**2).max())
    bound = terrain.slope_bound(t, space)
    for band_nodes in (xs.size, 3 * xs.size + 7, 1 << 30):  # one row per band, ragged bands, one band
        monkeypatch.setattr(terrain, "BUILD_BAND_NODES", band_nodes)
        terrain.slope_bound.cache_clear()  # computed again in these bands, not the cached value
        assert terrain.slope_bound(t, space) == bound
    assert bound > 1.1 * grad  # the whole-grid gradient, plus the curvature allowance


def test_the_envelope_is_built_once_per_terrain_and_space_and_is_read_only(paper):
    """The envelope and its slope bound are cached (equal frozen scenarios share them); nothing can
    change a shared envelope, and another terrain or space gets its own."""
    import dataclasses

    import planner.world.terrain as terrain

    terrain._build_grid.cache_clear()
    terrain.slope_bound.cache_clear()
    t, space = paper.terrain, paper.space
    first = TerrainGrid.build(t, space)
    again = TerrainGrid.build(dataclasses.replace(t), dataclasses.replace(space))  # equal, not the same objects
    assert again is first
    assert terrain._build_grid.cache_info().hits == 1 and terrain.slope_bound.cache_info().currsize == 1
    with pytest.raises(ValueError):
        first.upper_m[0, 0] = 0.0
    with pytest.raises(ValueError):
        first.coarse_upper_m[0, 0] = 0.0
    higher = TerrainGrid.build(dataclasses.replace(t, z0_m=t.z0_m + 100.0), space)
    assert higher is not first and higher.upper_m.min() >= first.upper_m.min()
    smaller = TerrainGrid.build(t, dataclasses.replace(space, x_max_m=space.x_max_m / 2))
    assert smaller.upper_m.shape[1] < first.upper_m.shape[1]


@pytest.mark.parametrize("shape", [(1, 1), (2, 5), (7, 3), (50, 41)])
@pytest.mark.parametrize("size", [1, 3, 19])
def test_maximum_filter_is_scipys_nearest_mode(shape, size):
    from scipy.ndimage import maximum_filter as scipy_max

    from planner.world.terrain import maximum_filter

    a = np.random.default_rng(size).normal(size=shape)
    assert np.array_equal(maximum_filter(a, size), scipy_max(a, size=size, mode="nearest"))


def test_the_height_bound_over_a_box_is_never_below_the_terrain_in_it_and_tight_at_a_peak():
    from planner.world.terrain import height_bound_m

    peaks = (Peak(2000.0, 3000.0, 700.0, 400.0, 900.0), Peak(-1500.0, 500.0, 300.0, 1200.0, 600.0))
    t = terrain(z0_m=10.0, peaks=peaks, datum_offset_m=-50.0)
    rng = np.random.default_rng(4)
    for _ in range(200):
        x0, y0 = rng.uniform(-6000, 6000, 2)
        w, h = rng.uniform(10, 4000, 2)
        xs, ys = np.meshgrid(np.linspace(x0, x0 + w, 40), np.linspace(y0, y0 + h, 40))
        assert float(terrain_height_m(t, xs, ys).max()) <= height_bound_m(t, x0, x0 + w, y0, y0 + h)
    top = height_bound_m(t, 1990.0, 2010.0, 2990.0, 3010.0)  # a box round the tall peak's summit
    assert 0.0 <= top - float(terrain_height_m(t, 2000.0, 3000.0)) < 5.0
    assert height_bound_m(terrain(dem=object()), 0.0, 1.0, 0.0, 1.0) == math.inf  # a raster: no bound here


def test_a_clearance_check_says_the_same_with_and_without_the_bound():
    from mission.circles import clearance_problem
    from tests.mission.plans import golden_world

    _, profile = golden_world()
    t = terrain(peaks=(Peak(0.0, 0.0, 800.0, 600.0, 900.0),), datum_offset_m=100.0)
    rng = np.random.default_rng(8)
    said = set()
    for _ in range(300):
        centre, z = rng.uniform(-4000, 4000, 2), rng.uniform(150, 1300)
        pts = np.column_stack([centre + rng.uniform(-800, 800, (60, 2)), np.full(60, z)])
        exact = clearance_problem(pts, t, profile, ground_m=terrain_height_m(t, pts[:, 0], pts[:, 1]))
        assert clearance_problem(pts, t, profile) == exact
        said.add(exact.split(" ")[-1] if exact else "")
    assert len(said) >= 3, said  # clear, below the terrain and above the ceiling all occur
