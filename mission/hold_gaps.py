"""How close two UAVs' start phases come, for many pairs of hold options at once (mission/hold.py `place_holds`).

    gaps = HoldGaps(requests, options, tracks, ends, reach, keys, need_m, step_m, swing_m, prune)
    gaps.measure(i, j, a, b)   # int arrays of equal length: UAVs i, j with option indices a, b into keys

The distance of a pair of options is the smallest of: their hold circles' ring gap (as a separation
equivalent, `separation_equivalent_m`), each one's entry (climb-out, swing onto the circle) against the
other's hold (`entry_gap_m`), and second by second over the last FINAL_S before the route start
(`hold._final_track_m`). With `prune` (many UAVs) a pair whose footprints' bounding disks (`reach`) are
need_m apart counts as that far apart, and a pair already closer than need_m without the final tracks
keeps that distance (the tracks only break ties).

All on arrays: the hold search asks for a column of options at a time (one UAV's options against a
neighbour's choice), and numpy does in one pass what took a Python call per pair (the 24-UAV phase stage
spent most of its time there; same holds for every bundled scenario and the 96-UAV grid).
"""

from __future__ import annotations

import numpy as np

from mission.circles import signed_ring_gaps_m
from planner import compiled


def reach_arrays(reach: list[dict], keys: list[tuple]) -> tuple[np.ndarray, np.ndarray]:
    """The reach disks (hold._reaches_m) of every UAV's options in `keys` order: centres (n, K, 2), radii (n, K)."""
    n, m = len(reach), len(keys)
    centres = np.array([[reach[i][k][0] for k in keys] for i in range(n)], dtype=float).reshape(n, m, 2)
    return centres, np.array([[reach[i][k][1] for k in keys] for i in range(n)], dtype=float).reshape(n, m)


class HoldGaps:
    def __init__(self, requests, options, tracks, ends, reach, keys, need_m, step_m, swing_m, prune):
        self.keys = list(keys)
        n = len(requests)
        self.need_m, self.step_m, self.swing_m, self.prune = need_m, step_m, swing_m, prune
        self.start_m = np.array([np.asarray(r.start_m, dtype=float)[:2] for r in requests]).reshape(n, 2)
        self.centre_m = np.zeros((n, len(self.keys), 3))
        self.radius_m = np.zeros((n, len(self.keys)))
        self.end_m = np.zeros((n, len(self.keys), 2))
        self.reach_centre_m, self.reach_m = reach_arrays(reach, self.keys)
        width = next((len(tracks[i][k]) for i in range(n) for k in self.keys), 0)
        self.track_m = np.zeros((n, len(self.keys), width, 3))
        for i in range(n):
            for a, k in enumerate(self.keys):
                self.set_option(i, a, options[i][k], tracks[i][k], ends[i][k])

    def set_option(self, i: int, a: int, hold, track_m: np.ndarray, end_m: np.ndarray) -> None:
        """UAV i's option a is (now) `hold`, with its final track and climb-out end."""
        self.centre_m[i, a] = hold.circle.centre_m
        self.radius_m[i, a] = hold.circle.radius_m
        self.end_m[i, a] = np.asarray(end_m, dtype=float)[:2]
        self.track_m[i, a] = track_m

    def separation(self, horizontal_m: np.ndarray, vertical_m: np.ndarray) -> np.ndarray:
        return separation_equivalent_m(horizontal_m, vertical_m, self.need_m, self.step_m)

    def measure(
        self, i: np.ndarray, j: np.ndarray, a: np.ndarray, b: np.ndarray, use_compiled: bool | None = None
    ) -> np.ndarray:
        """The distances of UAV i[m] with option a[m] and UAV j[m] with option b[m], m = 0 .. len - 1;
        compiled when `use_compiled` (default: when the planner's kernels are loaded, `compiled.loaded()`)."""
        i, j, a, b = (np.asarray(v, dtype=np.intp) for v in (i, j, a, b))
        if compiled.loaded() if use_compiled is None else use_compiled:
            from mission.compiled_gaps import pair_gaps

            return pair_gaps(
                i, j, a, b, self.start_m, self.end_m, self.centre_m, self.radius_m, self.reach_centre_m,
                self.reach_m, self.track_m, self.need_m, self.step_m, self.swing_m, self.prune,
            )  # fmt: skip
        ci, cj = self.reach_centre_m[i, a], self.reach_centre_m[j, b]
        gap = np.hypot(ci[:, 0] - cj[:, 0], ci[:, 1] - cj[:, 1]) - self.reach_m[i, a] - self.reach_m[j, b]
        out = gap.copy()
        todo = np.flatnonzero(gap < self.need_m) if self.prune else np.arange(len(i))
        if not todo.size:
            return out
        i, j, a, b = i[todo], j[todo], a[todo], b[todo]
        hi, hj = self.centre_m[i, a], self.centre_m[j, b]
        ri, rj = self.radius_m[i, a], self.radius_m[j, b]
        dz = np.abs(hi[:, 2] - hj[:, 2])
        ring = np.maximum(signed_ring_gaps_m(hi[:, 0], hi[:, 1], ri, hj[:, 0], hj[:, 1], rj), 0.0)  # ring_gap_m
        m = len(i)
        both = self._entry(
            np.concatenate([i, j]), np.concatenate([a, b]), np.concatenate([j, i]), np.concatenate([b, a])
        )
        cheap = np.minimum(np.minimum(self.separation(ring, dz), both[:m]), both[m:])  # i's entry, then j's
        out[todo] = cheap
        exact = np.flatnonzero(cheap >= self.need_m) if self.prune else np.arange(len(i))
        if exact.size:
            ti, tj = self.track_m[i[exact], a[exact]], self.track_m[j[exact], b[exact]]
            dx, dy = ti[..., 0] - tj[..., 0], ti[..., 1] - tj[..., 1]
            final = self.separation(np.sqrt(dx * dx + dy * dy), ti[..., 2] - tj[..., 2]).min(axis=1)
            out[todo[exact]] = np.minimum(cheap[exact], final)
        return out

    def _entry(self, i: np.ndarray, a: np.ndarray, j: np.ndarray, b: np.ndarray) -> np.ndarray:
        """entry_gap_m of UAV i's option a (own) against UAV j's option b (other)."""
        return entry_gap_m(
            self.start_m[i], self.end_m[i, a], self.centre_m[i, a, 2], self.centre_m[j, b], self.radius_m[j, b],
            i > j, self.need_m, self.step_m, self.swing_m,
        )  # fmt: skip


def separation_equivalent_m(horizontal_m, vertical_m, need_m: float, step_m: float):
    """A distance that is >= need_m exactly when two aircraft are separated: horizontally need_m apart,
    or vertically step_m apart (the 3D distance, or need_m · vertical / step_m, whichever is larger).
    Works on arrays."""
    h, v = np.asarray(horizontal_m, dtype=float), np.abs(np.asarray(vertical_m, dtype=float))
    return np.maximum(np.hypot(h, v), need_m * v / step_m)


def entry_gap_m(start_m, end_m, own_z_m, other_centre_m, other_radius_m, later, need_m, step_m, swing_m) -> np.ndarray:
    """How far UAVs' entries into their holds stay from other UAVs' holds (as `separation_equivalent_m`), on
    arrays of m entries: (m, 2) launch sites and climb-out ends, (m,) own hold altitudes, (m, 3) other hold
    centres, (m,) their radii and (m,) `later`. The entry: the climb-out from the launch site to `end_m`
    (hold.climb_out_end_m), then the swing onto the circle, a disk of radius `swing_m` round `end_m`. It
    counts only against a UAV launched before this one (`later`; the ground station launches in plan order,
    each when the one before is established on its hold): at about the same level (less than step_m apart)
    all of it, at a lower level the climb-out alone, which crosses it; a hold step_m or more above the own
    is never reached."""
    s, e = np.atleast_2d(np.asarray(start_m, dtype=float)), np.atleast_2d(np.asarray(end_m, dtype=float))
    oc = np.atleast_2d(np.asarray(other_centre_m, dtype=float))
    r = np.asarray(other_radius_m, dtype=float)
    dz = oc[:, 2] - np.asarray(own_z_m, dtype=float)
    climb = _segment_ring_gap_m(s, e, oc[:, :2], r)
    near = climb
    if (
        swing_m > 0.0
    ):  # the loiter captures the circle within about a turn: circles.annulus_gap_m(|e - oc|, 0, swing, r)
        lo = np.abs(np.hypot(e[:, 0] - oc[:, 0], e[:, 1] - oc[:, 1]) - r)
        near = np.minimum(climb, np.where(lo > swing_m, lo - swing_m, 0.0))
    out = np.where(
        np.abs(dz) < step_m, separation_equivalent_m(near, dz, need_m, step_m), np.where(dz < 0, climb, np.inf)
    )
    return np.where(later, out, np.inf)


def _segment_ring_gap_m(a: np.ndarray, b: np.ndarray, centre: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Horizontal distances between (m, 2) segments a -> b and rings (0 where a segment crosses its ring)."""
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    ll = dx * dx + dy * dy
    along = (centre[:, 0] - a[:, 0]) * dx + (centre[:, 1] - a[:, 1]) * dy
    with np.errstate(invalid="ignore", divide="ignore"):  # a zero-length segment: its start
        t = np.where(ll == 0.0, 0.0, np.clip(along / ll, 0.0, 1.0))
    nearest = np.hypot(a[:, 0] + t * dx - centre[:, 0], a[:, 1] + t * dy - centre[:, 1])
    farthest = np.maximum(
        np.hypot(a[:, 0] - centre[:, 0], a[:, 1] - centre[:, 1]),
        np.hypot(b[:, 0] - centre[:, 0], b[:, 1] - centre[:, 1]),
    )
    return np.where((nearest <= r) & (r <= farthest), 0.0, np.where(r < nearest, nearest - r, r - farthest))
