"""Local frame <-> WGS84: round trip, analytic special cases, vectorization."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.world.geodesy import (
    WGS84_A_M,
    geodetic_to_local,
    geodetic_to_local_en,
    local_to_geodetic,
    true_to_local_en,
)
from planner.world.scenario import Origin

PAPER = Origin(lat_deg=34.0, lon_deg=92.0, base_altitude_msl_m=4000.0)

origins = st.builds(
    Origin,
    lat_deg=st.floats(-80.0, 80.0),
    lon_deg=st.floats(-180.0, 180.0),
    base_altitude_msl_m=st.floats(-400.0, 8000.0),
)
coord = st.floats(-30_000.0, 30_000.0)
height = st.floats(0.0, 6000.0)


@settings(max_examples=300, deadline=None)
@given(origins, st.lists(st.tuples(coord, coord, height), min_size=1, max_size=20))
def test_round_trip_below_1_cm(origin: Origin, pts: list) -> None:
    xyz = np.array(pts, dtype=float)
    back = geodetic_to_local(origin, local_to_geodetic(origin, xyz))
    assert np.max(np.linalg.norm(back - xyz, axis=1)) < 0.01


@settings(max_examples=200, deadline=None)
@given(origins, st.lists(st.tuples(coord, coord, height), min_size=1, max_size=5))
def test_one_point_in_floats_is_the_array_version_bit_for_bit(origin: Origin, pts: list) -> None:
    # The flight loop's fix (flightsim/simulate.py _LocalFix) uses the float version: same bytes.
    lla = local_to_geodetic(origin, np.array(pts, dtype=float))
    xyz = geodetic_to_local(origin, lla)
    for (lat, lon, _), (x, y, _) in zip(lla.tolist(), xyz.tolist(), strict=True):
        assert geodetic_to_local_en(origin, lat, lon) == (x, y)


def test_origin_maps_to_origin() -> None:
    lla = local_to_geodetic(PAPER, np.zeros((1, 3)))
    assert lla[0] == pytest.approx([34.0, 92.0, 4000.0], abs=1e-12)


def test_equator_east_is_exact_chord() -> None:
    # At the equator the base-altitude parallel is a circle of radius a + h: x = (a + h) sin(dlon).
    o = Origin(lat_deg=0.0, lon_deg=10.0, base_altitude_msl_m=1000.0)
    dlon = 0.2
    xyz = geodetic_to_local(o, np.array([[0.0, 10.0 + dlon, 1500.0]]))
    assert xyz[0, 0] == pytest.approx((WGS84_A_M + 1000.0) * math.sin(math.radians(dlon)), abs=1e-6)
    assert xyz[0, 1] == pytest.approx(0.0, abs=1e-6)
    assert xyz[0, 2] == pytest.approx(500.0, abs=1e-9)


def test_constant_z_is_constant_altitude_not_a_plane() -> None:
    lla = local_to_geodetic(PAPER, np.array([[20_000.0, 0.0, 300.0], [0.0, 20_000.0, 300.0]]))
    assert np.allclose(lla[:, 2], 4300.0)


def test_not_flat_earth() -> None:
    # 20 km north: a flat-earth conversion with the equatorial radius is off by about 100 m.
    lat = local_to_geodetic(PAPER, np.array([[0.0, 20_000.0, 0.0]]))[0, 0]
    flat = 34.0 + math.degrees(20_000.0 / WGS84_A_M)
    north_error_m = (lat - flat) * math.pi / 180 * 6.36e6
    assert 50.0 < abs(north_error_m) < 200.0


def test_vectorized_equals_row_by_row() -> None:
    rng = np.random.default_rng(4)
    xyz = rng.uniform([-30e3, -30e3, 0], [30e3, 30e3, 6e3], size=(50, 3))
    whole = local_to_geodetic(PAPER, xyz)
    rows = np.vstack([local_to_geodetic(PAPER, r[None, :]) for r in xyz])
    assert np.array_equal(whole, rows)


def test_bad_shape_is_a_mission_error() -> None:
    with pytest.raises(ValueError, match="shape"):
        local_to_geodetic(PAPER, np.zeros((4, 2)))


def _true_axes_by_differences(origin: Origin, xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (n, 2) in the local frame along which latitude and longitude grow (true north and
    east), by finite differences of the exact conversion."""
    lla = local_to_geodetic(origin, xyz)
    north = geodetic_to_local(origin, lla + np.array([1e-5, 0.0, 0.0]))[:, :2] - xyz[:, :2]
    east = geodetic_to_local(origin, lla + np.array([0.0, 1e-5, 0.0]))[:, :2] - xyz[:, :2]
    return (north / np.linalg.norm(north, axis=1)[:, None], east / np.linalg.norm(east, axis=1)[:, None])


@settings(max_examples=100, deadline=None)
@given(origins, st.lists(st.tuples(coord, coord, height), min_size=1, max_size=10))
def test_true_directions_in_local_components(origin: Origin, pts: list) -> None:
    xyz = np.array(pts, dtype=float)
    north, east = _true_axes_by_differences(origin, xyz)
    n = len(xyz)
    assert np.allclose(true_to_local_en(origin, xyz, np.tile([0.0, 1.0], (n, 1))), north, atol=1e-6)
    # east is taken perpendicular to north: the tangent plane is not conformal to 1e-4 within 30 km
    assert np.allclose(true_to_local_en(origin, xyz, np.tile([1.0, 0.0], (n, 1))), east, atol=1e-4)


def test_meridian_convergence_east_of_the_origin() -> None:
    """74 km east of the origin at 34 deg N, true north lies turned west of local y by about
    dlon * sin(lat) (0.45 deg): a 12 m/s wind from the south has 0.09 m/s towards local -x there."""
    xyz = np.array([[74_000.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 60_000.0, 0.0]])
    w = true_to_local_en(PAPER, xyz, np.tile([0.0, 12.0], (3, 1)))
    dlon = math.radians(local_to_geodetic(PAPER, xyz[:1])[0, 1] - PAPER.lon_deg)
    assert math.atan2(-w[0, 0], w[0, 1]) == pytest.approx(dlon * math.sin(math.radians(34.0)), rel=0.01)
    assert w[0, 0] == pytest.approx(-0.094, abs=0.001)
    assert np.allclose(w[1:], [[0.0, 12.0]] * 2, atol=1e-9)  # on the origin's meridian: no turn
    assert np.allclose(np.linalg.norm(w, axis=1), 12.0)
