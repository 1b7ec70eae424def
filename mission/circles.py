"""Horizontal loiter circles (the hold and the end loiter): geometry, sampling, clearance and distance.

Local frame x east, y north, z up. A circle is flown at one altitude `centre_m[2]`, clockwise ("cw",
seen from above) or counter-clockwise ("ccw"). right(u) = (u_y, -u_x) is the horizontal unit vector
to the right of the heading u; a clockwise circle whose centre is r·right(u) from a point P passes P
heading exactly along u (a counter-clockwise one with the centre at -r·right(u) does too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from planner.world.scenario import Profile, Terrain
from planner.world.terrain import height_bound_m, terrain_height_m

SAMPLE_STEP_M = 10.0  # circles and run-ins are checked at points this far apart
DIRECTIONS = ("cw", "ccw")


@dataclass(frozen=True)
class Circle:
    centre_m: tuple[float, float, float]
    radius_m: float  # intended (= flown) radius
    direction: str  # "cw" or "ccw"

    def samples_m(self, step_m: float = SAMPLE_STEP_M) -> np.ndarray:
        """(n, 3) points on the circle at most `step_m` apart along it."""
        a = sample_angles_rad(self.radius_m, step_m)
        n = len(a)
        cx, cy, cz = self.centre_m
        return np.column_stack([cx + self.radius_m * np.cos(a), cy + self.radius_m * np.sin(a), np.full(n, cz)])


def sample_angles_rad(radius_m: float, step_m: float = SAMPLE_STEP_M) -> np.ndarray:
    """The angles of Circle.samples_m: at least 8, at most `step_m` apart along a ring of `radius_m`."""
    n = max(8, math.ceil(2.0 * math.pi * radius_m / step_m))
    return np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)


def right_of(u: np.ndarray) -> np.ndarray:
    """Horizontal unit vector to the right of the horizontal unit heading u (x east, y north)."""
    return np.array([u[1], -u[0]])


def tangent_circle(
    point_m: np.ndarray, u: np.ndarray, radius_m: float, direction: str, offset_m: float = 0.0
) -> Circle:
    """The circle through `point_m` (pushed `offset_m` further out) that passes it heading along u."""
    side = 1.0 if direction == "cw" else -1.0
    c = np.asarray(point_m[:2], dtype=float) + side * (radius_m + offset_m) * right_of(u)
    return Circle((float(c[0]), float(c[1]), float(point_m[2])), float(radius_m), direction)


def segment_samples_m(a_m: np.ndarray, b_m: np.ndarray, step_m: float = SAMPLE_STEP_M) -> np.ndarray:
    """(n, 3) points from a to b inclusive, at most `step_m` apart."""
    a, b = np.asarray(a_m, dtype=float), np.asarray(b_m, dtype=float)
    n = max(2, math.ceil(float(np.linalg.norm(b - a)) / step_m) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)


def clearance_problem(
    points_m: np.ndarray, terrain: Terrain, profile: Profile, ground_m: np.ndarray | None = None
) -> str:
    """'' if every point keeps min_clearance_m above the terrain and stays under the ceiling, else why not.
    `ground_m`: the terrain heights under the points, where the caller has them already; without them,
    points all above the terrain's bound over their box (`height_bound_m`) are not looked at one by one."""
    lo, hi = points_m[:, :2].min(axis=0), points_m[:, :2].max(axis=0)
    if ground_m is not None or below_bound(float(points_m[:, 2].min()), lo, hi, terrain, profile):
        ground = terrain_height_m(terrain, points_m[:, 0], points_m[:, 1]) if ground_m is None else ground_m
        margin = points_m[:, 2] - ground - profile.min_clearance_m
        k = int(np.argmin(margin))
        if margin[k] < 0.0:
            return (
                f"({points_m[k, 0]:.0f}, {points_m[k, 1]:.0f}) at z = {points_m[k, 2]:.0f} m is below the "
                f"terrain ({ground[k]:.0f} m) + min_clearance_m {profile.min_clearance_m:g}"
            )
    if float(points_m[:, 2].max()) > profile.ceiling_m + 1e-6:
        top = float(points_m[:, 2].max())
        return f"z = {top:.0f} m is above the ceiling of profile {profile.name!r} ({profile.ceiling_m:g} m)"
    return ""


def below_bound(z_min_m: float, lo_m: np.ndarray, hi_m: np.ndarray, terrain: Terrain, profile: Profile) -> bool:
    """Whether points whose lowest is at z_min_m, within the (x, y) box lo_m ... hi_m, come lower than
    min_clearance_m above the terrain's bound over the box (`height_bound_m`): only then does a
    clearance check look at the terrain under them one by one."""
    return z_min_m - profile.min_clearance_m < height_bound_m(
        terrain, float(lo_m[0]), float(hi_m[0]), float(lo_m[1]), float(hi_m[1])
    )


def circle_distance_m(a: Circle, b: Circle) -> float:
    """Exact smallest distance between two horizontal circles (parallel planes): the horizontal gap
    between the rings (outside each other, one inside the other, or 0 where they cross), combined with
    the height difference."""
    d = math.hypot(a.centre_m[0] - b.centre_m[0], a.centre_m[1] - b.centre_m[1])
    gap = max(d - a.radius_m - b.radius_m, abs(a.radius_m - b.radius_m) - d, 0.0)
    return math.hypot(gap, a.centre_m[2] - b.centre_m[2])


def min_distance_m(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two sets of points (n, k) and (m, k), in chunks to bound the memory."""
    best = math.inf
    for i in range(0, len(a), 512):
        d = np.linalg.norm(a[i : i + 512, None, :] - b[None, :, :], axis=2)
        best = min(best, float(d.min()))
    return best


def zone_problem(circle: Circle, zones, margin_m: float, extra_m: float = 0.0, from_z_m: float | None = None) -> str:
    """'' if the circle (and a band `extra_m` outside it, e.g. the swing of a hold's entry) keeps every wind
    zone's sphere (eq 9) plus `margin_m` away, else why not. Closed form: at the circle's altitude z the
    sphere of radius R + margin cuts a disk of radius sqrt((R + margin)² - (z - z_c)²); the ring's (or
    band's) nearest point to the disk's centre is |c - r| away (0 inside the band). `from_z_m`: the ring
    is also flown at every altitude between this one and its own (an end loiter climbing or descending
    to its level on the circle): the widest cut of that range counts."""
    cx, cy, z_own = circle.centre_m
    lo, hi = (z_own, z_own) if from_z_m is None else (min(z_own, from_z_m), max(z_own, from_z_m))
    for k, zone in enumerate(zones):
        reach = zone.radius_m + margin_m
        z = min(max(zone.z_m, lo), hi)  # the altitude of the range nearest the zone's centre
        dz = z - zone.z_m
        if abs(dz) >= reach:
            continue
        disk = math.sqrt(reach * reach - dz * dz)
        c = math.hypot(zone.x_m - cx, zone.y_m - cy)
        gap = annulus_gap_m(c, circle.radius_m, circle.radius_m + extra_m, 0.0)
        if gap < disk:
            return (
                f"it passes {gap:.0f} m from the centre of wind zone {k} (at its altitude the zone and "
                f"margins.wind_zone_m = {margin_m:g} m reach {disk:.0f} m)"
            )
    return ""


def annulus_gap_m(centre_distance_m: float, inner_m: float, outer_m: float, ring_m: float) -> float:
    """Horizontal distance between an annulus inner_m <= rho <= outer_m around one centre and a ring of radius
    ring_m (0: a point) around another centre_distance_m away; 0 where they touch. The ring's points lie
    at distances |c - r| ... c + r from the annulus' centre."""
    lo, hi = abs(centre_distance_m - ring_m), centre_distance_m + ring_m
    if centre_distance_m < ring_m:  # the annulus' centre inside the ring: the ring's points are ring - c ... ring + c
        lo = ring_m - centre_distance_m
    if hi < inner_m:
        return inner_m - hi
    if lo > outer_m:
        return lo - outer_m
    return 0.0


def ring_gap_m(a: Circle, b: Circle) -> float:
    """Exact smallest horizontal distance between two circles' rings (0 where they cross)."""
    d = math.hypot(a.centre_m[0] - b.centre_m[0], a.centre_m[1] - b.centre_m[1])
    return max(d - a.radius_m - b.radius_m, abs(a.radius_m - b.radius_m) - d, 0.0)


def signed_ring_gaps_m(
    ax_m: np.ndarray, ay_m: np.ndarray, ar_m: np.ndarray, bx_m: np.ndarray, by_m: np.ndarray, br_m: np.ndarray
) -> np.ndarray:
    """Horizontal gaps between rings a and b, element by element (numpy broadcasting of centres x, y and
    radii): the gap outside each other (d - r_a - r_b) or one inside the other (|r_a - r_b| - d), negative
    where they cross (the less they cross, the nearer to 0). `ring_gap_m(a, b)` is max(this, 0) for one
    pair, to within rounding: np.hypot and math.hypot may differ in the last bit, so a caller that compares
    with a threshold looks again, with `ring_gap_m`, at values that close to it."""
    d = np.hypot(ax_m - bx_m, ay_m - by_m)
    return np.maximum(d - ar_m - br_m, np.abs(ar_m - br_m) - d)
