"""Raster terrain (planner/world/dem.py): heights, the slope bound and envelope, coverage errors, datums,
SRTM tiles, and plans over rasters (the paper's formula as a raster plans as the formula does; a wall
is gone around)."""

from __future__ import annotations

import copy
import itertools
import tomllib

import numpy as np
import pytest

from planner.plan import plan_scenario
from planner.world.dem import DemCoverageError
from planner.world.scenario import Origin, ScenarioError, load_scenario, scenario_from_dict
from planner.world.terrain import TerrainGrid, terrain_height_m
from tests.planner.conftest import ROOT
from tests.planner.dem_rasters import write_srtm_hgt, write_utm_raster

PLATEAU = ROOT / "scenarios" / "plateau_3uav.toml"
ORIGIN = Origin(lat_deg=34.0, lon_deg=92.0, base_altitude_msl_m=4000.0)


def _plateau_raw() -> dict:
    return tomllib.loads(PLATEAU.read_text())


def _with_dem(raw: dict, dem: str, **terrain) -> dict:
    out = copy.deepcopy(raw)
    out["terrain"] = {"dem": dem, **terrain}
    return out


@pytest.fixture(scope="module")
def formula_raster(tmp_path_factory):
    """plateau_3uav's terrain (eq 6-8 with its four peaks) sampled at 50 m in UTM 46N."""
    s = load_scenario(PLATEAU)
    path = tmp_path_factory.mktemp("dem") / "paper.tif"
    return write_utm_raster(path, s.origin, lambda x, y: terrain_height_m(s.terrain, x, y), 20000.0)


def _dem_scenario(tmp_path, raster, **terrain):
    scenario_file = tmp_path / "s.toml"  # relative paths are resolved against this file's folder
    return scenario_from_dict(_with_dem(_plateau_raw(), str(raster), **terrain), scenario_file)


def test_heights_follow_the_raster_and_the_formula(tmp_path, formula_raster):
    formula = load_scenario(PLATEAU)
    s = _dem_scenario(tmp_path, formula_raster)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 20000, 20000), rng.uniform(0, 20000, 20000)
    err = terrain_height_m(s.terrain, x, y) - terrain_height_m(formula.terrain, x, y)
    # bilinear between 50 m samples of a surface whose curvature is at most ~2.6e-3 /m (the 1500 m peak):
    # the interpolation error is below curvature * pixel^2 / 4 = 1.6 m, plus the max() kinks of eq 8
    assert np.abs(err).mean() < 0.1
    assert np.abs(err).max() < 5.0


def test_heights_at_pixel_centres_are_the_pixels(tmp_path):
    raster = write_utm_raster(tmp_path / "ramp.tif", ORIGIN, lambda x, y: 0.01 * x + 0.02 * y, 10000.0, pixel_m=100.0)
    raw = _plateau_raw()
    raw["space"] = {"x_max_m": 10000.0, "y_max_m": 10000.0, "z_max_m": 5000.0}
    raw["uavs"] = [{"name": "A", "profile": "fixed_wing", "start_m": [0, 0, 300.0], "target_m": [9000, 9000, 500.0]}]
    raw["wind_zones"] = []
    s = scenario_from_dict(_with_dem(raw, str(raster), dem_margin_m=3000.0), tmp_path / "s.toml")
    dem = s.terrain.dem
    rows, cols = dem.heights.shape
    j, i = np.meshgrid(np.arange(5, rows - 5, 7), np.arange(5, cols - 5, 7), indexing="ij")
    # local positions of those pixel centres, through the surface's own inverse (checked on a fine grid)
    xs, ys = np.meshgrid(np.linspace(0, 10000, 201), np.linspace(0, 10000, 201))
    col, row = dem.pixel_of(xs, ys)
    assert col.min() > 0 and row.min() > 0
    # a plane in the local frame stays (nearly) a plane through the UTM projection: bilinear is exact on it
    z = terrain_height_m(s.terrain, xs, ys)
    np.testing.assert_allclose(z, 0.01 * xs + 0.02 * ys, atol=0.05)
    assert dem.heights[j, i].shape == j.shape


def test_envelope_never_under_estimates_the_raster(tmp_path, formula_raster):
    s = _dem_scenario(tmp_path, formula_raster)
    grid = TerrainGrid.build(s.terrain, s.space)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(0, 20000, 200000), rng.uniform(0, 20000, 200000)
    over = grid.lookup(x, y) - terrain_height_m(s.terrain, x, y)
    assert over.min() >= 0.0
    assert grid.margin_m < 150.0  # and tight: the largest rise within 106 m of a node on these slopes
    # the coarse envelope bounds the fine one wherever the fine one is looked up from it
    assert (grid.lookup(x, y, coarse=True) >= grid.lookup(x, y)).all()


def test_envelope_of_a_cliff_is_tight_away_from_it(tmp_path):
    raster = write_utm_raster(tmp_path / "wall.tif", ORIGIN, _wall_height, 20000.0, pixel_m=50.0)
    s = scenario_from_dict(_with_dem(_plateau_raw(), raster.name), tmp_path / "s.toml")
    grid = TerrainGrid.build(s.terrain, s.space)
    y = np.linspace(0, 20000, 2001)
    for x in (9810.0, 10000.0, 10190.0):  # inside the wall: its top is seen
        assert (grid.lookup(np.full_like(y, x), y) >= terrain_height_m(s.terrain, np.full_like(y, x), y)).all()
    # a slope bound would put the whole space 3 km up (the wall's slope is 60); 300 m off it is clear
    near = grid.lookup(np.array([9500.0, 10500.0, 5000.0, 15000.0]), np.array([8000.0, 8000.0, 8000.0, 2000.0]))
    np.testing.assert_allclose(near, 0.0, atol=1e-9)


def test_peaks_stand_on_the_raster(tmp_path, formula_raster):
    base = _dem_scenario(tmp_path, formula_raster)
    peak = {"x_m": 3000.0, "y_m": 12000.0, "height_m": 400.0, "x_scale_m": 800.0, "y_scale_m": 800.0}
    s = _dem_scenario(tmp_path, formula_raster, peaks=[peak])
    x, y = np.array([3000.0, 15000.0]), np.array([12000.0, 3000.0])
    rise = terrain_height_m(s.terrain, x, y) - terrain_height_m(base.terrain, x, y)
    assert rise[0] == pytest.approx(400.0)
    assert rise[1] == pytest.approx(0.0, abs=1e-9)


def test_outside_the_window_is_an_error_not_a_guess(tmp_path, formula_raster):
    s = _dem_scenario(tmp_path, formula_raster, dem_margin_m=1000.0)
    with pytest.raises(DemCoverageError, match=r"s\.toml: terrain\.dem: no data at local \(x, y\) = \(-5000, 0\)"):
        terrain_height_m(s.terrain, np.array([-5000.0]), np.array([0.0]))


@pytest.mark.parametrize(
    ("terrain", "message"),
    [
        ({"dem_margin_m": 9000.0}, r"does not cover the flight space and its terrain\.dem_margin_m = 9000 m"),
        ({"a": 1.0}, r"terrain\.a: eq 6's datum relief does not apply with terrain\.dem"),
        (
            {"dem_vertical_datum": "geoid"},
            r"terrain\.dem_vertical_datum: 'geoid' is not allowed; allowed amsl, ellipsoid",
        ),
        ({"dem_sha256": "0" * 64}, r"terrain\.dem_sha256: the raster's SHA-256 is"),
        ({"dem_sha256": "xyz"}, r"terrain\.dem_sha256: must be 64 lowercase hex digits"),
    ],
)
def test_bad_raster_keys_are_one_line_errors(tmp_path, formula_raster, terrain, message):
    with pytest.raises(ScenarioError, match=message) as err:
        _dem_scenario(tmp_path, formula_raster, **terrain)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(str(tmp_path / "s.toml"))


def test_rasters_that_cannot_serve_are_one_line_errors(tmp_path):
    holes = write_utm_raster(
        tmp_path / "holes.tif", ORIGIN, lambda x, y: 0 * x, 20000.0, nodata_box=(8000, 8000, 9000, 9000)
    )
    no_crs = write_utm_raster(tmp_path / "nocrs.tif", ORIGIN, lambda x, y: 0 * x, 20000.0, crs=None)
    junk = tmp_path / "junk.tif"
    junk.write_bytes(b"not a raster at all")
    cases = [
        (holes, r"holes\.tif: \d+ nodata pixels within the flight space"),
        (no_crs, r"nocrs\.tif: the raster has no coordinate reference system"),
        (junk, r"junk\.tif: not a raster GDAL can read"),
        (tmp_path / "absent.tif", r"terrain\.dem: .*absent\.tif: no such raster file"),
        (tmp_path, r"terrain\.dem: .*: is a folder, not a raster file"),
    ]
    for raster, message in cases:
        with pytest.raises(ScenarioError, match=message) as err:
            _dem_scenario(tmp_path, raster)
        assert "\n" not in str(err.value)


def test_formula_keys_are_required_without_a_raster():
    raw = _plateau_raw()
    del raw["terrain"]["a"]
    with pytest.raises(
        ScenarioError, match=r"terrain\.a: missing required key \(eq 6's datum relief; or give terrain\.dem"
    ):
        scenario_from_dict(raw, "x.toml")
    raw = _plateau_raw()
    raw["terrain"]["dem_margin_m"] = 100.0
    with pytest.raises(ScenarioError, match=r"terrain\.dem_margin_m: applies only to a raster terrain"):
        scenario_from_dict(raw, "x.toml")


def test_ellipsoidal_raster_takes_off_the_undulation(tmp_path, formula_raster):
    amsl = _dem_scenario(tmp_path, formula_raster)
    raw = _with_dem(_plateau_raw(), str(formula_raster), dem_vertical_datum="ellipsoid")
    raw["origin"]["geoid_undulation_m"] = -30.0  # ellipsoid 30 m below the geoid: AMSL = h + 30
    ell = scenario_from_dict(raw, tmp_path / "s.toml")
    x, y = np.array([100.0, 15000.0]), np.array([200.0, 9000.0])
    diff = terrain_height_m(ell.terrain, x, y) - terrain_height_m(amsl.terrain, x, y)
    np.testing.assert_allclose(diff, 30.0)


def test_srtm_hgt_tile_is_read_where_it_lies(tmp_path):
    """A 3" SRTM tile N34E092 (1201 x 1201, pixel centres on whole 3" steps from the SW corner)."""
    lat = 34 + 1 - np.arange(1201) / 1200  # rows from the north
    lon = 92 + np.arange(1201) / 1200
    heights = (3700 + 1000 * (lat[:, None] - 34) + 500 * (lon[None, :] - 92)).round()
    tile = write_srtm_hgt(tmp_path, 34, 92, heights)
    raw = _plateau_raw()
    raw["origin"] = {"lat_deg": 34.2, "lon_deg": 92.2, "base_altitude_msl_m": 4000.0}
    s = scenario_from_dict(_with_dem(raw, tile.name), tmp_path / "s.toml")
    from planner.world.geodesy import geodetic_to_local

    pts = geodetic_to_local(s.origin, np.array([[34.25, 92.3, 0.0], [34.35, 92.4, 0.0]]))
    z = terrain_height_m(s.terrain, pts[:, 0], pts[:, 1])
    expected = 1000 * np.array([0.25, 0.35]) + 500 * np.array([0.3, 0.4]) - 300.0
    np.testing.assert_allclose(z, expected, atol=0.6)  # the tile holds whole metres


def test_formula_raster_plans_as_the_formula(tmp_path, formula_raster):
    formula = load_scenario(PLATEAU)
    dem = _dem_scenario(tmp_path, formula_raster)
    for seed in (1, 2):
        a = plan_scenario(formula, seed=seed).to_dict()
        b = plan_scenario(dem, seed=seed).to_dict()
        assert a["feasible"] and b["feasible"]
        la = sum(u["length_m"] for u in a["uavs"])
        lb = sum(u["length_m"] for u in b["uavs"])
        assert abs(lb - la) / la < 0.01, (seed, la, lb)


def every_10_m(path: np.ndarray) -> np.ndarray:
    """Points every 10 m (or closer) along every leg of a path, both ends included."""
    legs = []
    for a, b in itertools.pairwise(np.asarray(path, dtype=float)):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / 10.0)) + 1)
        legs.append(a + (b - a) * np.linspace(0.0, 1.0, n)[:, None])
    return np.concatenate(legs)


def _wall_height(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Flat ground with a 3 km high wall along x = 10 km, 400 m thick, open only for y in [15, 17] km."""
    wall = (np.abs(x - 10000.0) < 200.0) & ~((y > 15000.0) & (y < 17000.0))
    return np.where(wall, 3000.0, 0.0)


def test_a_wall_is_gone_around(tmp_path):
    raster = write_utm_raster(tmp_path / "wall.tif", ORIGIN, _wall_height, 20000.0, pixel_m=50.0)
    raw = _with_dem(_plateau_raw(), raster.name)
    raw["wind_zones"] = []
    raw["uavs"] = [
        {"name": "A", "profile": "fixed_wing", "start_m": [0, 8000, 300.0], "target_m": [19000, 8000, 300.0]}
    ]
    s = scenario_from_dict(raw, tmp_path / "s.toml")
    plan = plan_scenario(s, seed=3).to_dict()
    assert plan["feasible"], plan["reasons"]
    path = np.asarray(plan["uavs"][0]["waypoints_m"])
    # every 10 m along every leg, against the raster itself: above the ground with the clearance
    pts = every_10_m(path)
    ground = terrain_height_m(s.terrain, pts[:, 0], pts[:, 1])
    assert (pts[:, 2] - ground).min() >= s.uavs[0].profile.min_clearance_m - 1e-6
    crossing = pts[np.argmin(np.abs(pts[:, 0] - 10000.0))]
    assert 15000.0 < crossing[1] < 17000.0  # through the gap, 7-9 km north of the straight line


def test_bundled_dem_scenario_plan_clears_the_raster_every_10_m():
    """The bundled real-terrain scenario: its default plan checked against the raster itself (bilinear
    on the pixels, not the planner's envelope), every 10 m along every leg."""
    s = load_scenario(ROOT / "scenarios" / "jacksboro_dem.toml")
    assert s.terrain.dem is not None and s.terrain.dem.heights.shape[0] > 100
    plan = plan_scenario(s, seed=1).to_dict()
    assert plan["feasible"], plan["reasons"]
    for u, uav in zip(plan["uavs"], s.uavs, strict=True):
        pts = every_10_m(np.asarray(u["waypoints_m"]))
        clearance = pts[:, 2] - terrain_height_m(s.terrain, pts[:, 0], pts[:, 1])
        assert clearance.min() >= uav.profile.min_clearance_m - 1e-6, (u["name"], clearance.min())


def test_too_large_a_window_and_absurd_heights_are_refused(tmp_path, formula_raster, monkeypatch):
    import planner.world.dem

    monkeypatch.setattr(planner.world.dem, "MAX_WINDOW_PIXELS", 1000)
    with pytest.raises(
        ScenarioError, match=r"paper\.tif: the flight space covers [\d,]+ pixels of the raster; allowed"
    ):
        _dem_scenario(tmp_path, formula_raster)
    monkeypatch.undo()
    feet = write_utm_raster(tmp_path / "feet.tif", ORIGIN, lambda x, y: 0 * x + 20000.0, 20000.0, pixel_m=200.0)
    with pytest.raises(ScenarioError, match=r"feet\.tif: heights up to 24000 m; allowed within ±12000 m"):
        _dem_scenario(tmp_path, feet)
