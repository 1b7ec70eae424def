"""Exact WGS84 conversion between the project's local frame and geodetic coordinates.

Local frame: x east, y north, z above `origin.base_altitude_msl_m`, metres, anchored at `origin`.

Definition (exact, no flat-earth approximation):

- x, y are the east and north coordinates, in the ENU tangent plane at the origin taken at the base
  altitude, of the ECEF position of the point *moved to the base altitude* (same lat/lon, height =
  base altitude). The up coordinate of that position is not used: it is the drop of the curved
  constant-altitude surface below the plane (about 31 m at 20 km).
- z = geodetic height - base altitude, so a constant z is a constant altitude, not a plane.

We treat MSL as the WGS84 ellipsoidal height: no geoid model is applied (the scenario's base altitude
is taken as an ellipsoidal height). Both directions are vectorized over the rows of an (n, 3) array.

The inverse (x, y -> lat, lon) solves the two ENU equations for (lat, lon) by Newton's method with
the analytic Jacobian (the meridian and prime-vertical radii of curvature); it converges
quadratically from the spherical first guess (round trip ~4e-9 m after 2 iterations over ±100 km).
"""

from __future__ import annotations

import math

import numpy as np

from planner.world.scenario import Origin

# WGS84 defining constants (NIMA TR8350.2).
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)

# Fixed iteration count (no early exit), so each row's result is independent of the batch it is in.
# Measured: the round-trip residual reaches its floating-point floor (~4e-9 m) after 2 iterations
# within ±100 km of the origin.
_NEWTON_ITERATIONS = 5


def _as_rows(a: np.ndarray, what: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{what}: expected an array of shape (n, 3), got {np.shape(a)}")
    return arr


def _dot(v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Row-wise dot product written out, so each row's result does not depend on the batch size."""
    return v[..., 0] * u[0] + v[..., 1] * u[1] + v[..., 2] * u[2]


def _ecef_m(lat_rad: np.ndarray, lon_rad: np.ndarray, h_m: float | np.ndarray) -> np.ndarray:
    """Geodetic -> ECEF, shape (..., 3)."""
    sl, cl = np.sin(lat_rad), np.cos(lat_rad)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    x = (n + h_m) * cl * np.cos(lon_rad)
    y = (n + h_m) * cl * np.sin(lon_rad)
    z = (n * (1.0 - WGS84_E2) + h_m) * sl
    return np.stack([x, y, z], axis=-1)


class _Frame:
    """The ENU tangent frame at the origin, at the base altitude."""

    def __init__(self, origin: Origin) -> None:
        self.h0 = float(origin.base_altitude_msl_m)
        self.lat0 = np.radians(origin.lat_deg)
        self.lon0 = np.radians(origin.lon_deg)
        self.o = _ecef_m(self.lat0, self.lon0, self.h0)
        sl, cl = np.sin(self.lat0), np.cos(self.lat0)
        so, co = np.sin(self.lon0), np.cos(self.lon0)
        self.east = np.array([-so, co, 0.0])
        self.north = np.array([-sl * co, -sl * so, cl])
        self.scalars: tuple[float, ...] | None = None  # h0, o, east, north as floats (geodetic_to_local_en)

    def en(self, lat_rad: np.ndarray, lon_rad: np.ndarray) -> np.ndarray:
        """(lat, lon) at the base altitude -> (east, north), shape (n, 2)."""
        d = _ecef_m(lat_rad, lon_rad, self.h0) - self.o
        return np.stack([_dot(d, self.east), _dot(d, self.north)], axis=-1)


_FRAMES: dict[tuple[str, str, str], _Frame] = {}


def _frame(origin: Origin) -> _Frame:
    """The origin's frame, made once per origin (the flight loop converts a few points every second,
    where making the frame was half the cost). Keyed by the floats' exact bits; its arrays are read-only."""
    key = (float(origin.lat_deg).hex(), float(origin.lon_deg).hex(), float(origin.base_altitude_msl_m).hex())
    f = _FRAMES.get(key)
    if f is None:
        f = _Frame(origin)
        for a in (f.o, f.east, f.north):
            a.flags.writeable = False
        if len(_FRAMES) >= 64:  # a long-lived process planning many scenarios: keep it small
            _FRAMES.clear()
        _FRAMES[key] = f
    return f


def geodetic_to_local(origin: Origin, lla: np.ndarray) -> np.ndarray:
    """(n, 3) [lat_deg, lon_deg, alt_msl_m] -> (n, 3) local [x_m, y_m, z_m]."""
    lla = _as_rows(lla, "geodetic_to_local")
    f = _frame(origin)
    en = f.en(np.radians(lla[:, 0]), np.radians(lla[:, 1]))
    return np.column_stack([en, lla[:, 2] - f.h0])


def geodetic_to_local_en(origin: Origin, lat_deg: float, lon_deg: float) -> tuple[float, float]:
    """(east, north) of one point in plain floats: geodetic_to_local's x, y, the same operations in the
    same order (for the flight loop, which converts a few points every simulated second, where the
    array version's overhead was most of the cost). Equal bit for bit where numpy's sin and cos are
    the C library's (tests/planner/world/test_geodesy.py checks it)."""
    f = _frame(origin)
    c = f.scalars
    if c is None:
        c = f.scalars = (f.h0, *(float(v) for v in f.o), *(float(v) for v in f.east), *(float(v) for v in f.north))
    h0, o0, o1, o2, e0, e1, e2, n0, n1, n2 = c
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    sl, cl = math.sin(lat), math.cos(lat)
    n = WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * sl * sl)
    d0 = (n + h0) * cl * math.cos(lon) - o0
    d1 = (n + h0) * cl * math.sin(lon) - o1
    d2 = (n * (1.0 - WGS84_E2) + h0) * sl - o2
    return d0 * e0 + d1 * e1 + d2 * e2, d0 * n0 + d1 * n1 + d2 * n2


def local_to_geodetic(origin: Origin, xyz_m: np.ndarray) -> np.ndarray:
    """(n, 3) local [x_m, y_m, z_m] -> (n, 3) [lat_deg, lon_deg, alt_msl_m]; longitude in [-180, 180)."""
    xyz = _as_rows(xyz_m, "local_to_geodetic")
    f = _frame(origin)
    target = xyz[:, :2]
    sl0 = np.sin(f.lat0)
    n0 = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sl0 * sl0)
    m0 = n0 * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * sl0 * sl0)
    # Spherical first guess with the local radii of curvature.
    lat = f.lat0 + target[:, 1] / (m0 + f.h0)
    lon = f.lon0 + target[:, 0] / ((n0 + f.h0) * np.cos(f.lat0))
    for _ in range(_NEWTON_ITERATIONS):
        sl, cl = np.sin(lat), np.cos(lat)
        so, co = np.sin(lon), np.cos(lon)
        w2 = 1.0 - WGS84_E2 * sl * sl
        n = WGS84_A_M / np.sqrt(w2)
        m = n * (1.0 - WGS84_E2) / w2
        # d(ECEF)/d(lat) = (M + h) * local north; d(ECEF)/d(lon) = (N + h) cos(lat) * local east.
        d_lat = (m + f.h0)[:, None] * np.stack([-sl * co, -sl * so, cl], axis=-1)
        d_lon = ((n + f.h0) * cl)[:, None] * np.stack([-so, co, np.zeros_like(so)], axis=-1)
        j11, j12 = _dot(d_lat, f.east), _dot(d_lon, f.east)
        j21, j22 = _dot(d_lat, f.north), _dot(d_lon, f.north)
        r = target - f.en(lat, lon)
        det = j11 * j22 - j12 * j21
        step_lat = (j22 * r[:, 0] - j12 * r[:, 1]) / det
        step_lon = (j11 * r[:, 1] - j21 * r[:, 0]) / det
        lat = lat + step_lat
        lon = lon + step_lon
    lon_deg = (np.degrees(lon) + 180.0) % 360.0 - 180.0
    return np.column_stack([np.degrees(lat), lon_deg, xyz[:, 2] + f.h0])


def true_to_local_en(origin: Origin, xyz_m: np.ndarray, en: np.ndarray) -> np.ndarray:
    """Horizontal vectors given in true (east, north) components at local points -> the same vectors in
    local (x, y) components, (n, 2); `xyz_m` (n, 3), `en` (n, 2).

    The local axes are true east and north at the origin only: away from it the meridians converge, and
    true north at a point lies turned from local y by the meridian convergence, about Δlon · sin(lat)
    (0.45° 74 km east of the origin at 34° N). A wind forecast (degrees true) or any other vector read
    in true directions is turned by that angle here. The tangent plane's own scale (it shrinks lengths
    by less than (d/R)²/2, under 1e-4 within 90 km) is left out: the result has the length of `en`."""
    xyz = _as_rows(xyz_m, "true_to_local_en")
    v = np.asarray(en, dtype=float).reshape(-1, 2)
    f = _Frame(origin)
    lla = local_to_geodetic(origin, xyz)
    lat, lon = np.radians(lla[:, 0]), np.radians(lla[:, 1])
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    # true north at the point (ECEF unit vector) projected on the tangent plane's axes, then normalized
    north = np.stack([-sl * co, -sl * so, cl], axis=-1)
    nx, ny = _dot(north, f.east), _dot(north, f.north)
    norm = np.hypot(nx, ny)
    nx, ny = nx / norm, ny / norm
    # true east is true north turned 90° clockwise (x east, y north)
    return np.column_stack([v[:, 0] * ny + v[:, 1] * nx, -v[:, 0] * nx + v[:, 1] * ny])
