"""What the fly-by timing of a waypoint polyline needs that does not depend on the airspeeds.

`mission.timing.fly_by_path` is evaluated at many speeds for one route (the speed solver, the rounded
EAS search); the legs' lengths, grades, headings and turns, and the track directions along every arc
(the wind triangle's nodes), are worked out once here and handed to it. The expressions are the ones
fly_by_path always used, so the times are the same bit for bit.

Arrays: `waypoints_m` (n_wp, 3) local [x, y, z]; per-leg arrays (n_leg,); per-waypoint arrays (n_wp,).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

MIN_HORIZONTAL_LEG_M = 1.0  # shorter legs have no defined heading
ARC_NODES = 16  # midpoint-rule nodes per half arc for the time of a turn in wind (error < 1e-5 relative)


@dataclass(frozen=True)
class PolylineGeometry:
    """The speed-independent geometry of a polyline (see the module docstring)."""

    waypoints_m: np.ndarray  # (n_wp, 3)
    delta_m: np.ndarray  # (n_leg, 3) leg vectors
    horizontal_m: np.ndarray  # (n_leg,) horizontal leg lengths
    geometric_slope: np.ndarray  # (n_leg,) 3D length per horizontal metre along the planned grade
    heading_rad: np.ndarray  # (n_leg,) track direction, from north towards east
    turn_rad: np.ndarray  # (n_wp,) horizontal heading change at each waypoint (0 at both ends)
    track: np.ndarray  # (n_leg, 2) unit track (east, north)

    @property
    def polyline_length_m(self) -> float:
        """3D length of the polyline."""
        return float(np.sum(self.horizontal_m * self.geometric_slope))

    @cached_property
    def arc_tracks(self) -> tuple[np.ndarray, np.ndarray]:
        """Unit tracks (n_wp - 2, ARC_NODES, 2) at the midpoint nodes of the first and the second half
        of the arc at every interior waypoint (needs n_wp >= 3): from leg k-1's heading to the middle of
        the turn, and from there to leg k's."""
        heading = self.heading_rad
        signed = (np.diff(heading) + math.pi) % (2 * math.pi) - math.pi  # (n_wp - 2,) at waypoints 1..n-2
        frac = (np.arange(ARC_NODES) + 0.5) / ARC_NODES  # midpoints
        halves = []
        for half in (0, 1):
            chi = heading[:-1, None] + signed[:, None] * 0.5 * (half + frac[None, :])  # (n_wp - 2, nodes)
            halves.append(np.stack([np.sin(chi), np.cos(chi)], axis=-1))
        return halves[0], halves[1]


def polyline_geometry(waypoints_m: np.ndarray | PolylineGeometry) -> PolylineGeometry:
    """The geometry of `waypoints_m` (n_wp, 3) (a geometry is returned as it is); ValueError for a leg
    shorter than MIN_HORIZONTAL_LEG_M horizontally (a fixed wing cannot fly it)."""
    if isinstance(waypoints_m, PolylineGeometry):
        return waypoints_m
    p = np.asarray(waypoints_m, dtype=float)
    d = np.diff(p, axis=0)  # (n_leg, 3)
    h = np.hypot(d[:, 0], d[:, 1])  # horizontal leg lengths
    if np.any(h < MIN_HORIZONTAL_LEG_M):
        k = int(np.argmax(h < MIN_HORIZONTAL_LEG_M))
        raise ValueError(
            f"leg {k} (waypoint {k} to {k + 1}) is {h[k]:.3g} m long horizontally; "
            f"a fixed wing needs at least {MIN_HORIZONTAL_LEG_M:g} m"
        )
    geometric_slope = np.sqrt(1.0 + (d[:, 2] / h) ** 2)
    heading = np.arctan2(d[:, 0], d[:, 1])
    turn = np.zeros(len(p))
    turn[1:-1] = np.abs((np.diff(heading) + math.pi) % (2 * math.pi) - math.pi)
    track = np.stack([np.sin(heading), np.cos(heading)], axis=-1)
    for a in (d, h, geometric_slope, heading, turn, track):
        a.setflags(write=False)  # shared by every speed the route is timed at
    return PolylineGeometry(p, d, h, geometric_slope, heading, turn, track)
