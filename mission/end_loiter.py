"""Where each UAV loiters after its target, kept apart from the others.

Each circle is tangent to the UAV's last leg at the target: centre = target ± R_e · right(u_last),
clockwise (+) or counter-clockwise (−), whichever side lies farther from the circles already placed
(u_last: horizontal unit vector of the last leg; R_e like the hold radius at the last leg's TAS).

- "stacked": UAV i loiters at target altitude + offset_i, offsets 0, +s, -s, +2s, -2s, ... (s =
  loiter_stack_m) taken in UAV order; a level is skipped for a UAV when its circle there would break
  the ceiling or the terrain clearance (and a level already taken is never reused).
- "spread": the target altitude; a centre is pushed out along right(u_last) (or mirrored to the left,
  counter-clockwise) in 50 m steps until the circle keeps late separation d + 50 m horizontally from
  the circles already placed and clears the terrain.

In "stacked" mode the turning directions, and which UAV takes which of the levels the stack assigned,
are then chosen together (`entry_directions`): the first ENTRY_S after the common arrival is flown for
every combination (directions up to MAX_DIRECTION_UAVS UAVs, levels up to MAX_LEVEL_UAVS; beyond that
one UAV's direction at a time, from the greedy choice), each UAV along its circle at the last leg's TAS,
its altitude moving from the target's towards its level at ENTRY_CLIMB_MPS, arrivals up to ENTRY_SKEW_S
apart. The combination wins whose worst pair tolerates the largest arrival skew (`skew_tolerance_s`:
d kept in the first ENTRY_S with arrivals up to that many seconds apart, 0.25 s steps up to 3 s),
then the one with the largest smallest 3D distance at skews up to 1 s, then the fewest changes from
the greedy choice; right after the static clashes comes the number of pairs that break d even arriving
at the same instant (tolerated skew < 0). Beyond MAX_DIRECTION_UAVS, such a pair's two levels are also
tried swapped (either direction each, where clear): in the 96-UAV grid G0208, whose only clear circle
at its level 450 m down lay under G0209's ring, was flown 99.93 m from G0209 in JSBSim (d = 100 m); the
export refuses a pair no choice mends. The skew comes first because it is what the flights vary: ArduPlane SITL flies
the mission files alone 0.1-1.9 s apart, and a choice that is best at 1 s may break d at 1.5 s.
A pair that converges after arriving then gets levels on opposite sides, so its
vertical spacing builds twice as fast (ArduPlane SITL, plateau_3uav: UAV1 and UAV3 99 m apart 7 s after
arriving when UAV1 kept the target altitude). Without it, two UAVs that arrive
side by side may each turn towards the other's side and cross before the stack's spacing is reached
(JSBSim, plateau_3uav_paper: 69 m apart 5 s after arriving, d = 100 m).

Every pair is then checked: horizontally at least d + 50 m apart (circles sampled every 10 m) or
vertically at least d + 50 m apart; otherwise a problem sentence (the caller refuses or warns).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from mission.circles import (
    Circle,
    clearance_problem,
    ring_gap_m,
    signed_ring_gaps_m,
    tangent_circle,
    zone_problem,
)
from planner.world.scenario import Profile, Terrain
from planner.world.terrain import terrain_height_m

SEPARATION_MARGIN_M = 50.0  # on top of the late separation d
SPREAD_STEP_M = 50.0
MAX_SPREAD_STEPS = 400  # 20 km: beyond that the targets are too crowded to spread
MAX_STACK_LEVELS = 200
ENTRY_S = 60.0  # the first minute after the arrival, while the stack's spacing builds up
ENTRY_STEP_S = 1.0
ENTRY_SKEW_S = (-1.0, 0.0, 1.0)  # arrivals up to 1 s apart (the target; SITL, files alone: 0.1-1.9 s)
ENTRY_CLIMB_MPS = 5.0  # climb or descent towards the level, below what the autopilot flies (6-7 m/s)
MAX_DIRECTION_UAVS = 10  # every combination of directions up to this many UAVs (2^10 = 1024)
MAX_LEVEL_UAVS = 5  # and of which UAV takes which level up to this many (5! x 2^5 = 3840)
JOIN_TURN_FRACTION = 0.8  # turn radius joining a pushed-out circle / its radius (1 / END_LOITER_RADIUS_FACTOR)
JOIN_STEP_S = 0.25  # integration step of that join
TOLERANCE_STEP_S = 0.25  # skew_tolerance_s: resolution (15 m of track at 60 m/s) ...
TOLERANCE_MAX_S = 3.0  # ... and the largest skew looked at (the limit for the spread)
GAP_ROUNDING_M = 1e-6  # np.hypot and math.hypot differ by 2e-12 m at most over 10 km: gaps this close to a
# threshold are looked at again one by one, so that the vectorized checks decide as the scalar rule does
PUSH_BLOCK_STEPS = 8  # pushed-out candidates checked against the placed circles this many steps at a time


@dataclass(frozen=True)
class EndRequest:
    name: str
    target_m: np.ndarray  # (3,)
    heading: np.ndarray  # (2,) horizontal unit vector of the last leg
    radius_m: float
    profile: Profile


def stack_offsets_m(stack_m: float, n: int) -> list[float]:
    """0, +s, -s, +2s, -2s, ... (n values)."""
    out = [0.0]
    k = 1
    while len(out) < n:
        out.extend([k * stack_m, -k * stack_m])
        k += 1
    return out[:n]


def _pair_problem(a: Circle, b: Circle, sep_m: float, name_a: str, name_b: str) -> str:
    dz = abs(a.centre_m[2] - b.centre_m[2])
    if dz >= sep_m:
        return ""
    horizontal = ring_gap_m(a, b)
    if horizontal >= sep_m:
        return ""
    return (f"end loiters of {name_a} and {name_b} come {horizontal:.0f} m close horizontally and "
            f"{dz:.0f} m vertically; one of them must be at least late_separation_m + "
            f"{SEPARATION_MARGIN_M:g} = {sep_m:g} m")  # fmt: skip


@dataclass(frozen=True)
class Keepout:
    """What an end loiter must clear besides the terrain and the ceiling: the scenario's wind zones (eq 9
    spheres) with margins.wind_zone_m."""

    zones: tuple = ()
    margin_m: float = 0.0
    # The terrain under each circle looked at, by (centre x, centre y, radius): the levels of one circle
    # share it (a UAV's candidates are the same two circles at up to MAX_STACK_LEVELS levels). Filled by
    # place_end_loiters on its own copy, for one terrain.
    ground_m: dict = field(default_factory=dict, compare=False, repr=False)
    # The highest of those heights, by the same key: all `clear` needs of them.
    top_m: dict = field(default_factory=dict, compare=False, repr=False)

    def _ground(self, circle: Circle, terrain: Terrain, pts: np.ndarray | None = None) -> np.ndarray:
        """The terrain heights under `circle.samples_m()` (`pts`, where the caller has them), looked at once
        per (centre x, centre y, radius)."""
        key = (circle.centre_m[0], circle.centre_m[1], circle.radius_m)
        if key not in self.ground_m:
            pts = circle.samples_m() if pts is None else pts
            self.ground_m[key] = terrain_height_m(terrain, pts[:, 0], pts[:, 1])
        return self.ground_m[key]

    def clear(self, circle: Circle, profile: Profile, terrain: Terrain, from_z_m: float | None = None) -> bool:
        """`not problem(...)`, without sampling the circle again at each level or writing the sentence. The
        circle's points all lie at its altitude z, so the clearance margin z - ground - min_clearance_m
        is smallest under the highest ground (a subtraction is monotonic, also when rounded): one
        comparison per level."""
        z = circle.centre_m[2]
        if z > profile.ceiling_m + 1e-6:
            return False
        if zone_problem(circle, self.zones, self.margin_m, from_z_m=from_z_m):
            return False
        return not (z - self._top(circle, terrain)) - profile.min_clearance_m < 0.0

    def _top(self, circle: Circle, terrain: Terrain) -> float:
        """The highest terrain under `circle.samples_m()`, looked at once per (centre x, centre y, radius)."""
        key = (circle.centre_m[0], circle.centre_m[1], circle.radius_m)
        if key not in self.top_m:
            self.top_m[key] = float(np.max(self._ground(circle, terrain)))
        return self.top_m[key]

    def clear_levels(
        self, base: Circle, offsets_m: list[float], profile: Profile, terrain: Terrain, from_z_m: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(len(offsets_m),) `clear(...)` and bool(zone_problem(...)) of `base` at each level base's altitude
        + offset, all levels at once (the wind zones level by level, where there are any)."""
        x, y, z0 = base.centre_m
        z = z0 + np.asarray(offsets_m, dtype=float)
        in_zone = np.zeros(len(z), dtype=bool)
        if self.zones:
            for k, zk in enumerate(z.tolist()):
                c = Circle((x, y, zk), base.radius_m, base.direction)
                in_zone[k] = bool(zone_problem(c, self.zones, self.margin_m, from_z_m=from_z_m))
        top = self._top(base, terrain)
        ok = ~(z > profile.ceiling_m + 1e-6) & ~in_zone & ~((z - top) - profile.min_clearance_m < 0.0)
        return ok, in_zone

    def problem(self, circle: Circle, profile: Profile, terrain: Terrain, from_z_m: float | None = None) -> str:
        """'' or why not; `from_z_m`: the target's altitude, from which the UAV climbs or descends to the
        circle's level on the circle (JSBSim, converging_5uav: a loiter stacked 600 m up, clear of a
        wind zone at its level, climbed through it for 12 s)."""
        if circle.centre_m[2] > profile.ceiling_m + 1e-6:  # the cheap checks first: most levels fail here
            top, ceiling = circle.centre_m[2], profile.ceiling_m
            return f"z = {top:.0f} m is above the ceiling of profile {profile.name!r} ({ceiling:g} m)"
        why = zone_problem(circle, self.zones, self.margin_m, from_z_m=from_z_m)
        if why:
            return why
        pts = circle.samples_m()
        return clearance_problem(pts, terrain, profile, self._ground(circle, terrain, pts))


def _sides(req: EndRequest, placed: list[Circle]) -> list[Circle]:
    """The two tangent circles (turning right or left out of the last leg), the one farther,
    horizontally, from the circles already placed first: the stack's vertical spacing is only reached
    some 20-30 s after the arrival, and until then the UAVs, which arrive together, must not turn into
    each other's circles (measured in ArduPlane SITL on plateau_3uav: both turning right, 75 m apart 10 s
    after arrival). Ring distances in closed form (`ring_gap_m`)."""
    out = []
    for direction in ("cw", "ccw"):
        c = tangent_circle(req.target_m, req.heading, req.radius_m, direction)
        out.append((_nearest_apart_m(c, placed), c))
    return [out[1][1], out[0][1]] if out[1][0] > out[0][0] + 1e-9 else [out[0][1], out[1][1]]


def _nearest_apart_m(c: Circle, placed: list[Circle]) -> float:
    """min(_apart_m(c, o) for o in placed) (inf without any), every ring at once (`signed_ring_gaps_m`, which
    `_apart_m` is for one pair); those within rounding of the smallest are looked at again one by one, so
    the value is the scalar rule's to the bit."""
    if not placed:
        return math.inf
    xy = np.array([o.centre_m[:2] for o in placed])
    r = np.array([o.radius_m for o in placed])
    apart = signed_ring_gaps_m(c.centre_m[0], c.centre_m[1], c.radius_m, xy[:, 0], xy[:, 1], r)
    near = np.flatnonzero(apart <= apart.min() + 2.0 * GAP_ROUNDING_M)
    return min(_apart_m(c, placed[k]) for k in near)


def _gaps_below(a: tuple, b: tuple, sep_m: float, exact) -> np.ndarray:
    """ring_gap_m(a_k, b_k) < sep_m for each pair k of rings a = (x, y, r) and b (arrays that broadcast
    together), decided as the scalar rule decides: gaps within GAP_ROUNDING_M of sep_m are looked at again
    with `exact(k)` (k: the pair's index into the broadcast shape, a tuple), which returns ring_gap_m."""
    gap = np.maximum(signed_ring_gaps_m(*a, *b), 0.0)
    below = gap < sep_m
    for k in zip(*np.nonzero(np.abs(gap - sep_m) <= GAP_ROUNDING_M), strict=True):
        below[k] = exact(tuple(int(v) for v in k)) < sep_m
    return below


def _far_from(cands: list[Circle], placed: list[Circle], sep_m: float) -> np.ndarray:
    """(n_cands,) for each candidate: every placed circle's ring is at least sep_m away horizontally
    (`ring_gap_m`) or its altitude sep_m away, all pairs at once, decided as the scalar rule decides."""
    if not placed:
        return np.ones(len(cands), dtype=bool)
    a = np.array([c.centre_m for c in cands])
    ar = np.array([c.radius_m for c in cands])
    b = np.array([o.centre_m for o in placed])
    br = np.array([o.radius_m for o in placed])
    below = _gaps_below(
        (a[:, :1], a[:, 1:2], ar[:, None]),
        (b[None, :, 0], b[None, :, 1], br[None, :]),
        sep_m,
        lambda k: ring_gap_m(cands[k[0]], placed[k[1]]),
    )
    return (~below | (np.abs(a[:, 2:3] - b[None, :, 2]) >= sep_m)).all(axis=1)


def _apart_m(a: Circle, b: Circle) -> float:
    """How far apart two rings are horizontally: their gap, or, where they cross, how little they cross (a
    negative number: the closer their points of crossing are to touching, the nearer to 0)."""
    gap = ring_gap_m(a, b)
    if gap > 0.0:
        return gap
    d = math.hypot(a.centre_m[0] - b.centre_m[0], a.centre_m[1] - b.centre_m[1])
    return max(d - a.radius_m - b.radius_m, abs(a.radius_m - b.radius_m) - d)


def _entry_track_m(
    req: EndRequest, circle: Circle, speed_mps: float, skew_s: float = max(ENTRY_SKEW_S), step_s: float = ENTRY_STEP_S
) -> np.ndarray:
    """(n, 3) positions from skew_s before to ENTRY_S + skew_s after the arrival, every step_s: before
    the arrival back along the last leg; after it along the circle from the target when the circle is
    tangent there, else the way L1 joins a circle it is outside of (`_join_xy_m`); the altitude moving
    from the target's to the circle's at ENTRY_CLIMB_MPS."""
    t = np.arange(-skew_s, ENTRY_S + skew_s + 1e-9, step_s)
    cx, cy, cz = circle.centre_m
    sign = 1.0 if circle.direction == "cw" else -1.0
    off_m = math.hypot(req.target_m[0] - cx, req.target_m[1] - cy) - circle.radius_m
    if off_m > 1.0:  # a spread circle pushed out: the aircraft first flies to it
        xy = _join_xy_m(req, circle, speed_mps, np.maximum(t, 0.0))
        x, y = xy[:, 0], xy[:, 1]
    else:
        b0 = math.atan2(req.target_m[0] - cx, req.target_m[1] - cy)
        b = b0 + sign * speed_mps * np.maximum(t, 0.0) / circle.radius_m
        x, y = cx + circle.radius_m * np.sin(b), cy + circle.radius_m * np.cos(b)
    x = x + np.minimum(t, 0.0) * speed_mps * req.heading[0]
    y = y + np.minimum(t, 0.0) * speed_mps * req.heading[1]
    dz = cz - req.target_m[2]
    z = req.target_m[2] + np.sign(dz) * np.minimum(abs(dz), ENTRY_CLIMB_MPS * np.maximum(t, 0.0))
    return np.column_stack([x, y, z])


def _join_xy_m(req: EndRequest, circle: Circle, speed_mps: float, t_s: np.ndarray) -> np.ndarray:
    """Horizontal positions at times t_s (>= 0, increasing) after the target of an aircraft that joins a
    circle it is outside of: it turns (radius JOIN_TURN_FRACTION x the loiter radius: the loiter radius
    is 1.25 x the bank-limited one) towards the tangent line that meets the circle in its direction,
    flies it, and follows the circle from where it touches it. Without this, spread circles pushed away
    from their targets were modelled as entered at the target: on plateau_3uav_paper the model gave
    UAV2 and UAV3 836 m and JSBSim flew them 34 m apart 5 s after arriving."""
    cx, cy = circle.centre_m[0], circle.centre_m[1]
    r = circle.radius_m
    sign = 1.0 if circle.direction == "cw" else -1.0
    turn = speed_mps / (JOIN_TURN_FRACTION * r)  # rad/s at the bank limit
    px, py = float(req.target_m[0]), float(req.target_m[1])
    hx, hy = float(req.heading[0]), float(req.heading[1])
    out = np.empty((t_s.size, 2))
    now, on_circle, bearing = 0.0, False, 0.0
    for k, target_t in enumerate(t_s):
        while now < target_t - 1e-9:
            dt = min(JOIN_STEP_S, target_t - now)
            if on_circle:
                bearing += sign * speed_mps * dt / r
            else:
                ex, ey = cx - px, cy - py
                dist = math.hypot(ex, ey)
                if dist <= r + 1.0:
                    on_circle, bearing = True, math.atan2(px - cx, py - cy)
                    continue
                ex, ey = ex / dist, ey / dist
                a = sign * math.asin(min(1.0, r / dist))  # cw: the centre to the right of the tangent heading
                wx, wy = ex * math.cos(a) - ey * math.sin(a), ex * math.sin(a) + ey * math.cos(a)
                err = math.atan2(hx * wy - hy * wx, hx * wx + hy * wy)  # + = the wanted heading is to the left
                step = max(-turn * dt, min(turn * dt, err))
                c, s_ = math.cos(step), math.sin(step)
                hx, hy = hx * c - hy * s_, hx * s_ + hy * c
                px, py = px + hx * speed_mps * dt, py + hy * speed_mps * dt
            now += dt
        out[k] = (cx + r * math.sin(bearing), cy + r * math.cos(bearing)) if on_circle else (px, py)
    return out


def _entry_distance_m(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two entry tracks, their arrivals up to ENTRY_SKEW_S apart (only the
    instants both tracks cover)."""
    best = math.inf
    for skew in ENTRY_SKEW_S:
        k = round(skew / ENTRY_STEP_S)
        pa, pb = (a[k:], b[: len(b) - k]) if k >= 0 else (a[: len(a) + k], b[-k:])
        best = min(best, float(np.linalg.norm(pa - pb, axis=1).min()))
    return best


def _entry_distances_m(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`_entry_distance_m` of many pairs at once: tracks a and b (m, n, 3), one pair per row; (m,) distances,
    the same to the bit (the norms of the same differences, as rows of 3)."""
    best = np.full(len(a), math.inf)
    n = a.shape[1]
    for skew in ENTRY_SKEW_S:
        k = round(skew / ENTRY_STEP_S)
        diff = a[:, k:] - b[:, : n - k] if k >= 0 else a[:, : n + k] - b[:, -k:]
        norms = np.linalg.norm(diff.reshape(-1, 3), axis=1).reshape(len(a), -1)
        best = np.minimum(best, norms.min(axis=1))
    return best


def _shifted_distance_m(a: np.ndarray, b: np.ndarray, k: int) -> float:
    """Smallest distance between two tracks of one time step when b arrives k steps after a."""
    pa, pb = (a[k:], b[: len(b) - k]) if k >= 0 else (a[: len(a) + k], b[-k:])
    return float(np.linalg.norm(pa - pb, axis=1).min())


def skew_tolerance_s(
    requests: list[EndRequest], circles: list[Circle], speeds_mps: list[float], late_separation_m: float
) -> list[tuple[str, str, float, float]]:
    """Per pair of UAVs: how far apart in time they may arrive and still keep `late_separation_m` in the
    first ENTRY_S on their end loiters (the entry model above, in TOLERANCE_STEP_S steps up to
    TOLERANCE_MAX_S; -1 when not even simultaneous arrivals keep it), and the smallest distance at
    simultaneous arrival: [(name_a, name_b, tolerated_s, closest_m)]. Targets a few hundred metres
    apart (the paper's are 200 m) can make this a second or less, tighter than the mission files alone
    fly (ArduPlane SITL: arrivals 0.1-1.9 s apart)."""
    step = TOLERANCE_STEP_S
    tracks = [
        _entry_track_m(r, c, v, TOLERANCE_MAX_S, step) for r, c, v in zip(requests, circles, speeds_mps, strict=True)
    ]
    disks = [_bounding_disk_m(t) for t in tracks]  # pairs whose disks are d apart tolerate the most skew

    def tolerated(i: int, j: int) -> float:
        (ca, ra), (cb, rb) = disks[i], disks[j]
        if math.dist(ca, cb) - ra - rb >= late_separation_m + 1e-6:
            return TOLERANCE_MAX_S
        return _tolerated_skew_s(tracks[i], tracks[j], late_separation_m)

    pairs = list(itertools.combinations(range(len(tracks)), 2))
    closest = _closest_m(np.array(tracks), pairs)
    return [(requests[i].name, requests[j].name, tolerated(i, j), float(closest[k])) for k, (i, j) in enumerate(pairs)]


def _closest_m(tracks_m: np.ndarray, pairs: list[tuple[int, int]], chunk: int = 1024) -> np.ndarray:
    """`_shifted_distance_m(tracks_m[i], tracks_m[j], 0)` of each pair (i, j), tracks (n_uav, n, 3) of one
    length: the pairs' differences in chunks of `chunk` pairs, the norms as rows of 3 (the same to the bit)."""
    out = np.empty(len(pairs))
    ij = np.array(pairs, dtype=int).reshape(-1, 2)
    for lo in range(0, len(pairs), chunk):
        i, j = ij[lo : lo + chunk, 0], ij[lo : lo + chunk, 1]
        diff = tracks_m[i] - tracks_m[j]
        out[lo : lo + len(i)] = np.linalg.norm(diff.reshape(-1, 3), axis=1).reshape(len(i), -1).min(axis=1)
    return out


def _tolerated_skew_s(a: np.ndarray, b: np.ndarray, sep_m: float) -> float:
    """The largest s (TOLERANCE_STEP_S steps, tracks of that step) such that every skew in [-s, s] keeps
    sep_m; -1 when not even skew 0 does."""
    n_k, n = round(TOLERANCE_MAX_S / TOLERANCE_STEP_S) + 1, len(a)
    # Every shift's differences in one array (b later by k, then earlier by k), one norm for all; the
    # smallest of each shift's segment is `_shifted_distance_m`'s value to the bit.
    diffs = [a[k:] - b[: n - k] for k in range(n_k)] + [a[: n - k] - b[k:] for k in range(n_k)]
    starts = np.cumsum([0] + [len(d) for d in diffs[:-1]])
    closest = np.minimum.reduceat(np.linalg.norm(np.concatenate(diffs), axis=1), starts)
    broken = np.flatnonzero(np.minimum(closest[:n_k], closest[n_k:]) < sep_m)
    k = int(broken[0]) if broken.size else n_k  # the first skew that breaks sep_m
    return -1.0 if k == 0 else (k - 1) * TOLERANCE_STEP_S


def _bounding_disk_m(track_m: np.ndarray) -> tuple[tuple[float, float], float]:
    """(centre, radius) of a disk holding every point of a track (its bounding box's centre)."""
    lo, hi = track_m[:, :2].min(axis=0), track_m[:, :2].max(axis=0)
    c = 0.5 * (lo + hi)
    return (float(c[0]), float(c[1])), float(np.max(np.hypot(track_m[:, 0] - c[0], track_m[:, 1] - c[1])))


def _one_at_a_time(n: int, options: list[dict], greedy: tuple, row, swap_options=None) -> tuple:
    """From the greedy choice, each UAV's other direction in turn (its own level), kept when it improves
    (minus the clashing pairs, minus the pairs that cannot keep d even arriving together, the worst pair's
    tolerated skew, the smallest distance, minus the changes), until none does; then, for each pair that
    cannot keep d even arriving together, the two UAVs' levels swapped (either direction each), kept when
    that improves, and the directions again. `swap_options(i, j)` adds those swapped circles to
    `options` (where clear of the terrain, the ceiling and the wind zones). The pairs' values are kept in
    n x n tables: a trial changes only its UAVs' rows, and `row(i, o, combo)` gives one: UAV i flying option
    o against every other UAV flying its option of `combo`, (n,) tolerated skews, smallest distances and
    static clashes (inf, inf, False at i itself)."""
    tol, near = np.full((n, n), np.inf), np.full((n, n), np.inf)
    bad = np.zeros((n, n), dtype=bool)
    best = greedy
    for i in range(n):
        tol[i], near[i], bad[i] = row(i, best[i], best)
    changes = 0

    def scored(rows: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]], changed: int) -> tuple:
        """The score with the rows of the UAVs in `rows` replaced (each row holds its pairs with every UAV)."""
        t, e, b = tol.copy(), near.copy(), bad.copy()
        for i, (ti, ei, bi) in rows.items():
            t[i], t[:, i], e[i], e[:, i], b[i], b[:, i] = ti, ti, ei, ei, bi, bi
        return (
            -(int(b.sum()) // 2),
            -(int((t < 0.0).sum()) // 2),
            float(t.min()),
            float(e.min()),
            -changed,
        )

    def keep(combo: tuple, rows: dict, trial: tuple, changed: int) -> None:
        """`combo` becomes the best, with its changed rows, score and changes."""
        nonlocal best, current, changes
        best = combo
        for i, (ti, ei, bi) in rows.items():
            tol[i], tol[:, i], near[i], near[:, i], bad[i], bad[:, i] = ti, ti, ei, ei, bi, bi
        current, changes = trial, changed

    current = scored({}, changes)
    improved = True
    while improved:
        improved = False
        for i in range(n):
            for direction in ("cw", "ccw"):
                o = (direction, best[i][1])
                if o not in options[i]:
                    continue
                rows = {i: row(i, o, best)}
                changed = changes - (best[i] != greedy[i]) + (o != greedy[i])
                trial = scored(rows, changed)
                if trial > current:
                    keep((*best[:i], o, *best[i + 1 :]), rows, trial, changed)
                    improved = True
        if improved or swap_options is None:
            continue
        for i, j in zip(*np.nonzero(np.triu(tol < 0.0, 1)), strict=True):
            i, j = int(i), int(j)
            if tol[i, j] >= 0.0:  # mended by an earlier swap
                continue
            swap_options(i, j)
            li, lj = best[j][1], best[i][1]
            for di, dj in itertools.product(("cw", "ccw"), repeat=2):
                oi, oj = (di, li), (dj, lj)
                if oi not in options[i] or oj not in options[j]:
                    continue
                combo = list(best)
                combo[i], combo[j] = oi, oj
                combo = tuple(combo)
                rows = {i: row(i, oi, combo), j: row(j, oj, combo)}
                changed = sum(a != b for a, b in zip(combo, greedy, strict=True))
                trial = scored(rows, changed)
                if trial > current:
                    keep(combo, rows, trial, changed)
                    improved = True
                    break
    return best


def entry_directions(
    requests: list[EndRequest],
    circles: list[Circle],
    speeds_mps: list[float],
    terrain: Terrain,
    late_separation_m: float = 0.0,
    keepout: Keepout = Keepout(),
) -> list[Circle]:
    """The stacked circles with each UAV's turning direction, and which UAV takes which of the levels
    the stack assigned, chosen so that the first minute after the common arrival keeps the UAVs
    farthest apart (see the module docstring). A circle that breaks the terrain clearance, the ceiling or
    a wind zone's margin is not offered; each UAV's own circle (as placed, perhaps pushed out) always is."""
    n = len(requests)
    if n < 2:
        return circles
    levels = [c.centre_m[2] for c in circles]
    # Options per UAV: (direction, level index); the levels are permuted only up to MAX_LEVEL_UAVS UAVs.
    permute = n <= MAX_LEVEL_UAVS
    options: list[dict[tuple[str, int], tuple[Circle, np.ndarray, np.ndarray]]] = []

    def offer(i: int, k: int, opts: dict) -> None:
        """UAV i's circles at the level the stack gave UAV k, both directions, where clear."""
        req, c, v = requests[i], circles[i], speeds_mps[i]
        for direction in ("cw", "ccw"):
            if (direction, k) in opts:
                continue
            t = tangent_circle(req.target_m, req.heading, req.radius_m, direction)
            own = direction == c.direction and k == i
            cand = c if own else Circle((t.centre_m[0], t.centre_m[1], levels[k]), c.radius_m, direction)
            if own or keepout.clear(cand, req.profile, terrain, req.target_m[2]):
                opts[direction, k] = (
                    cand,
                    _entry_track_m(req, cand, v),
                    _entry_track_m(req, cand, v, TOLERANCE_MAX_S, TOLERANCE_STEP_S),
                )
                disks[i][direction, k] = _bounding_disk_m(opts[direction, k][2])

    disks: list[dict] = [{} for _ in range(n)]
    for i in range(n):
        opts: dict = {}
        for k in range(n) if permute else (i,):
            offer(i, k, opts)
        options.append(opts)
    cache: dict[tuple, tuple[float, float]] = {}
    sep = late_separation_m + SEPARATION_MARGIN_M
    # `disks`: a disk round each option's tolerance track (the longest): two tracks whose disks are sep_m apart
    # keep late_separation_m at every skew, so they tolerate TOLERANCE_MAX_S without being compared point by point.

    def tolerated(i: int, j: int, a: tuple[str, int], b: tuple[str, int]) -> float:
        """The skew the pair tolerates."""
        (ca, ra), (cb, rb) = disks[i][a], disks[j][b]
        if math.dist(ca, cb) - ra - rb >= late_separation_m + 1e-6:
            return TOLERANCE_MAX_S
        return _tolerated_skew_s(options[i][a][2], options[j][b][2], late_separation_m)

    def dist(i: int, j: int, a: tuple[str, int], b: tuple[str, int]) -> tuple[float, float]:
        """(the skew the pair tolerates, its smallest distance with arrivals up to 1 s apart)."""
        if (i, j, a, b) not in cache:
            cache[i, j, a, b] = (tolerated(i, j, a, b), _entry_distance_m(options[i][a][1], options[j][b][1]))
        return cache[i, j, a, b]

    def row(i: int, o: tuple[str, int], combo: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """UAV i flying o against every other UAV flying its option of `combo` (for `_one_at_a_time`): `dist`
        and `clash` of those n - 1 pairs, the entry distances not yet known in one batch
        (`_entry_distances_m`), the clashes of all the pairs at once (`_gaps_below`)."""
        others = [j for j in range(n) if j != i]
        pairs = [(i, j, o, combo[j]) if i < j else (j, i, combo[j], o) for j in others]
        todo = [p for p in pairs if p not in cache]
        if todo:
            ta = np.stack([options[p[0]][p[2]][1] for p in todo])
            tb = np.stack([options[p[1]][p[3]][1] for p in todo])
            for p, e in zip(todo, _entry_distances_m(ta, tb), strict=True):
                cache[p] = (tolerated(*p), float(e))
        t, e, b = np.full(n, np.inf), np.full(n, np.inf), np.zeros(n, dtype=bool)
        t[others] = [cache[p][0] for p in pairs]
        e[others] = [cache[p][1] for p in pairs]
        own = options[i][o][0]
        circ = [options[j][combo[j]][0] for j in others]
        x, y, z = np.array([c.centre_m for c in circ]).T
        r = np.array([c.radius_m for c in circ])

        def exact(k: tuple) -> float:  # in clash's order of the pair
            a, c = (own, circ[k[0]]) if i < others[k[0]] else (circ[k[0]], own)
            return ring_gap_m(a, c)

        below = _gaps_below((own.centre_m[0], own.centre_m[1], own.radius_m), (x, y, r), sep, exact)
        b[others] = (np.abs(own.centre_m[2] - z) < sep) & below
        return t, e, b

    def clash(i: int, j: int, a: tuple[str, int], b: tuple[str, int]) -> bool:
        """The two circles break the static check place_end_loiters ends with (d + margin, `_pair_problem`)."""
        ca, cb = options[i][a][0], options[j][b][0]
        return abs(ca.centre_m[2] - cb.centre_m[2]) < sep and ring_gap_m(ca, cb) < sep

    greedy = tuple((c.direction, i) for i, c in enumerate(circles))

    def score(combo: tuple) -> tuple[int, int, float, float, int]:
        """(minus the pairs that clash, minus the pairs that cannot keep d even arriving together, the skew
        the worst pair tolerates, the smallest distance, minus the changes): a combination that keeps the
        static check first (a UAV turned the other way takes the circle on its target's other side, where a
        neighbour's pushed-out circle may lie), then one where every pair keeps d on a perfect schedule."""
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        values = [dist(i, j, combo[i], combo[j]) for i, j in pairs]
        return (
            -sum(clash(i, j, combo[i], combo[j]) for i, j in pairs),
            -sum(p[0] < 0.0 for p in values),
            min(p[0] for p in values),
            min(p[1] for p in values),
            -sum(a != b for a, b in zip(combo, greedy, strict=True)),
        )

    def combos():
        for perm in itertools.permutations(range(n)) if permute else [tuple(range(n))]:
            for dirs in itertools.product(("cw", "ccw"), repeat=n):
                combo = tuple(zip(dirs, perm, strict=True))
                if all(o in options[i] for i, o in enumerate(combo)):
                    yield combo

    def swap_options(i: int, j: int) -> None:
        offer(i, j, options[i])
        offer(j, i, options[j])

    # Every combination up to MAX_DIRECTION_UAVS; beyond, one UAV's direction at a time while that improves,
    # and the levels of a pair that cannot keep d even arriving together swapped
    if n <= MAX_DIRECTION_UAVS:
        best = max(combos(), key=score)
    else:
        best = _one_at_a_time(n, options, greedy, row, None if permute else swap_options)
    return [options[i][o][0] for i, o in enumerate(best)]


def place_end_loiters(
    requests: list[EndRequest],
    mode: str,
    stack_m: float,
    late_separation_m: float,
    terrain: Terrain,
    speeds_mps: list[float] | None = None,
    keepout: Keepout = Keepout(),
) -> tuple[list[Circle], list[tuple[list[str], str]]]:
    """End-loiter circles in request order and the problems found: (names concerned, sentence).
    `speeds_mps`: each UAV's TAS on its last leg, for the choice of the stacked turning directions
    (None: the greedy choice is kept). `keepout`: the wind zones every circle must clear with their margin
    (besides the terrain and the ceiling). A circle is static, so a clear one stays clear for however long
    the UAV loiters after the last arrival.

    Candidates per UAV, first that is clear wins: "stacked": each free level, on the side farther from the
    circles already placed, then the other side; when a wind zone (or a hill) blocks both sides at every
    level, the circle is pushed out sideways in SPREAD_STEP_M steps, nearest first, as in "spread"; when
    every level is taken (more UAVs than levels under the ceiling), pushed out until d + margin from the
    circles less than that apart in height.
    "spread": the target altitude, pushed out until d + margin from every circle already placed."""
    sep = late_separation_m + SEPARATION_MARGIN_M
    keepout = Keepout(keepout.zones, keepout.margin_m)  # its terrain cache for this terrain alone
    circles: list[Circle] = []
    problems: list[tuple[list[str], str]] = []
    taken: set[int] = set()
    offsets = stack_offsets_m(stack_m, MAX_STACK_LEVELS)

    def pushed(req: EndRequest, levels: list[tuple[int, float]], far_from_placed: bool, k0: int):
        """The first clear candidate, pushed out k0, k0 + 1, ... steps, each step both directions, each
        direction every level of `levels`; `far_from_placed`: only those sep from every circle placed or sep
        apart in height, PUSH_BLOCK_STEPS steps' candidates checked against all placed circles at once."""
        if not levels:
            return None, None
        for first in range(k0, MAX_SPREAD_STEPS, PUSH_BLOCK_STEPS):
            cands = []
            for k in range(first, min(first + PUSH_BLOCK_STEPS, MAX_SPREAD_STEPS)):
                for direction in ("cw", "ccw"):
                    t = tangent_circle(req.target_m, req.heading, req.radius_m, direction, k * SPREAD_STEP_M)
                    for level, dz in levels:
                        c = Circle((t.centre_m[0], t.centre_m[1], t.centre_m[2] + dz), t.radius_m, direction)
                        cands.append((level, c))
            far = _far_from([c for _, c in cands], circles, sep) if far_from_placed else [True] * len(cands)
            for (level, c), ok in zip(cands, far, strict=True):
                if ok and keepout.clear(c, req.profile, terrain, req.target_m[2]):
                    return level, c
        return None, None

    for req in requests:
        sides = _sides(req, circles)
        chosen = None
        if mode == "stacked":
            level = None
            zoned: list[tuple[int, float]] = []  # levels a wind zone blocks (pushing out may clear them)
            clear: list[tuple[int, float]] = []  # levels clear of all but the other circles
            dzs = offsets[:1] if stack_m == 0.0 else offsets
            for base in sides:  # the farther side at any free level first (as before wind zones were cleared)
                ok, in_zone = keepout.clear_levels(base, dzs, req.profile, terrain, req.target_m[2])
                free = np.flatnonzero(ok & np.array([lv not in taken for lv in range(len(dzs))]))
                stop = int(free[0]) if free.size else len(dzs)  # the levels looked at before the one taken
                if free.size:
                    chosen, level = Circle((base.centre_m[0], base.centre_m[1], base.centre_m[2] + dzs[stop]),
                                           base.radius_m, base.direction), stop  # fmt: skip
                if base is sides[0]:
                    clear += [(lv, dzs[lv]) for lv in range(stop) if ok[lv]]
                    zoned += [(lv, dzs[lv]) for lv in range(stop) if not ok[lv] and in_zone[lv]]
                if chosen is not None:
                    break
            if chosen is None:  # pushed out sideways, at the lowest free levels a wind zone blocks
                level, chosen = pushed(req, [lz for lz in zoned if lz[0] not in taken][:8], False, 1)
            if chosen is None and stack_m > 0.0:  # every level taken (more UAVs than levels): apart from the
                level, chosen = pushed(req, sorted(clear + zoned)[:8], True, 0)  # circles near it in height
            if chosen is not None:
                taken.add(level)
        else:
            _, chosen = pushed(req, [(0, 0.0)], True, 0)
        if chosen is None:
            chosen = sides[0]
            why = keepout.problem(chosen, req.profile, terrain, req.target_m[2]) or "no free place"
            problems.append(([req.name], f"{req.name}: no {mode} end loiter found near the target ({why})"))
        circles.append(chosen)
    if mode == "stacked" and speeds_mps is not None:
        circles = entry_directions(requests, circles, speeds_mps, terrain, late_separation_m, keepout)
    for i in range(len(circles)):
        for j in range(i + 1, len(circles)):
            why = _pair_problem(circles[i], circles[j], sep, requests[i].name, requests[j].name)
            if why:
                problems.append(([requests[i].name, requests[j].name], why))
    return circles, problems
