"""The timed start: where each UAV holds before its release, and whether the holds are safe.

Geometry (local frame, x east, y north): u is the horizontal unit vector of the first leg (route start
S to the first waypoint), right(u) = (u_y, -u_x). The gate G = S - run_in_m · u at S's altitude. A
clockwise hold has its centre at H = G + R_h · right(u), a counter-clockwise one at G - R_h · right(u);
either way the circling aircraft passes G heading exactly along u, so once released there it flies
straight G -> S -> first leg. R_h = ceil(hold_radius_factor · V² / (g · tan(max_bank))) at the fastest
speed of the phase lock's band (hold_speed_band_tas_mps), not at the first
leg's TAS V.

Side and run-in (`place_holds`): each UAV may hold on either side of its first leg, with a run-in of
1, 1/2, 2, 1/4 or 3 times run_in_m; the combination with the fewest problems is chosen (UAV by UAV, then
all combinations or one UAV at a time). Measured on the bundled scenarios: the side alone puts a hold of
plateau_3uav into a hill and two of crossing_6uav 39 m apart; crossing_6uav's first legs, extended
backwards, converge 2-3 km behind the starts, so some of its holds sit a quarter run-in from their start.

Checks (each problem is a sentence; the caller refuses or, with allow_infeasible, warns): every pair
of start phases at least the scenario's early separation D apart (see `place_holds`); every
hold circle and run-in G -> S at least min_clearance_m above the terrain and under the ceiling. The
hold may lie outside the planning box (x < 0); with a `[launch_area]` in the scenario the takeoff, climb-out,
swing, hold and run-in must stay inside it or the flight space (`Stacking.areas`), else only the terrain,
the wind zones and the other holds matter there.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mission.circles import (
    DIRECTIONS,
    Circle,
    below_bound,
    clearance_problem,
    sample_angles_rad,
    segment_samples_m,
    tangent_circle,
    zone_problem,
)
from mission.hold_gaps import HoldGaps, reach_arrays
from mission.timing import turn_radius_m
from planner.world.scenario import Profile, ScenarioError, Terrain
from planner.world.terrain import terrain_height_m


@dataclass(frozen=True)
class HoldRequest:
    name: str
    start_m: np.ndarray  # (3,) route start S
    heading: np.ndarray  # (2,) horizontal unit vector of the first leg
    radius_m: float  # intended hold radius R_h
    profile: Profile
    speed_mps: float = 50.0  # TAS of the hold's last lap and the run-in (the first leg's)


@dataclass(frozen=True)
class Hold:
    circle: Circle
    gate_m: tuple[float, float, float]
    run_in_m: float


# The ground station shifts a UAV's phase on its hold with airspeed (flightsim.groundstation.release) within this
# fraction of the first leg's TAS (and the profile's limits): +-20 % moves the gate passage by half a
# lap within about 2.5 laps.
HOLD_SPEED_BAND = 0.2


def hold_speed_band_tas_mps(first_leg_tas_mps: float, profile: Profile) -> tuple[float, float]:
    """(lowest, highest) TAS the phase lock may command in the hold."""
    v = float(first_leg_tas_mps)
    return max(profile.min_mps, (1 - HOLD_SPEED_BAND) * v), min(profile.max_mps, (1 + HOLD_SPEED_BAND) * v)


def loiter_radius_m(tas_mps: float, max_bank_deg: float, factor: float, wind_mps: float = 0.0) -> float:
    """Intended radius of a hold or end loiter: ceil(factor · minimum turn radius), whole metres, the
    minimum radius at the highest ground speed on the circle, TAS + wind speed. L1 keeps a circle fixed
    over the ground, so on its downwind side the turn needs (V + w)² / r of lateral acceleration; a
    circle sized for the TAS alone cannot be held there within the bank limit (JSBSim and ArduPlane SITL,
    crosswind_75km, 12 m/s: holds sized for 60 m/s drifted 80-320 m outwards and one lock never released;
    layered_plateau, 15 m/s: the end loiters drifted 160-190 m out). Still air: the TAS alone."""
    return float(math.ceil(factor * float(turn_radius_m(tas_mps + wind_mps, max_bank_deg))))


def first_leg_heading(waypoints_m: np.ndarray) -> np.ndarray:
    d = np.asarray(waypoints_m[1], dtype=float)[:2] - np.asarray(waypoints_m[0], dtype=float)[:2]
    return d / np.linalg.norm(d)


def _hold(req: HoldRequest, run_in_m: float, direction: str, raised_m: float = 0.0) -> Hold:
    gate = np.asarray(req.start_m, dtype=float).copy()
    gate[:2] -= run_in_m * req.heading
    gate[2] += raised_m
    return Hold(tangent_circle(gate, req.heading, req.radius_m, direction), tuple(float(c) for c in gate), run_in_m)


# A hold that comes too close to a neighbour's may sit further back: its run-in is then this many
# times mission.run_in_m (neighbouring starts of the bundled scenarios are 2 km apart, about one
# hold circle sized for the fastest phase-lock speed).
# A quarter or half of it brings a hold nearer its start, where the neighbours' first legs, extended
# backwards, are still apart (crossing_6uav's converge 2-3 km behind the starts).
RUN_IN_MULTIPLES = (1, 0.5, 2, 0.25, 3, 4, 6)
MAX_JOINT_COMBINATIONS = 50_000
# Up to this many UAVs every pair's distance is computed exactly (it breaks ties between placements);
# beyond, a pair whose footprints' bounding disks are D + margin apart counts as that far apart.
EXACT_UAVS = 8
REPAIR_SEED = 29
REPAIR_STEPS_PER_UAV = 12
REPAIR_NOISE = 0.3  # how often a repair step takes any of the options with the fewest problems


def climb_out_gap_m(start_m: np.ndarray, own: Circle, other: Circle) -> float:
    """Horizontal distance between a UAV's climb-out and another UAV's hold ring. The launch site is below
    S and the runway points at the own hold (mission.build), so the climb-out is taken as the straight
    line from S to where it meets the own hold circle; launches come one at a time, so the other UAV may
    already be on its hold. 0 where the line crosses the other ring."""
    a = np.asarray(start_m, dtype=float)[:2]
    c = np.asarray(own.centre_m, dtype=float)[:2]
    run = float(np.linalg.norm(c - a))
    b = a if run <= own.radius_m else c - (c - a) * (own.radius_m / run)
    o = np.asarray(other.centre_m, dtype=float)[:2]
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip((o - a) @ ab / (ab @ ab), 0.0, 1.0))
    nearest = float(np.linalg.norm(a + t * ab - o))
    farthest = max(float(np.linalg.norm(a - o)), float(np.linalg.norm(b - o)))
    r = other.radius_m
    return 0.0 if nearest <= r <= farthest else (nearest - r if r < nearest else r - farthest)


@dataclass(frozen=True)
class Stacking:
    """The room a hold may take besides its side and run-in, and what its footprint includes.

    - `levels`: how many altitude levels above the route start a hold may take (0: S's altitude only);
      level k is k · `step_m` above it, and its run-in descends to S no steeper than `max_dive_deg` (it
      is lengthened to k · step_m / tan(max_dive_deg) where the chosen run-in is shorter).
    - `step_m`: the vertical separation of two levels: two holds at least this far apart in height are
      separated however they lie horizontally (docs/phases.md: d + margins.separation_m).
    - `swing_m`: how far outside its circle the entry into a hold swings (the takeoff's climb-out ends
      where it reaches the hold altitude, then the loiter captures the circle: 480 m with TKOFF_OPTIONS
      governing the climb's throttle, 700 m at full throttle, ArduPlane SITL); `climb_deg`: the
      climb-out's angle (the takeoff's 15 deg pitch flies 11 deg: 360 m over 1.8 km, SITL; 90: the
      climb-out is taken as ending where its line meets the circle, the model before the entry was).
    - `zones`, `zone_margin_m`: wind-zone spheres every hold circle, entry and run-in must clear.
    - `areas`: boxes (x_min, x_max, y_min, y_max) of the local frame: the flight space and the scenario's
      launch_area. Where given, every point of the takeoff and climb-out, the swing onto the circle, the
      hold circle and the run-in lies inside one of them; () (no launch_area stated): not checked.
    """

    levels: int = 0
    step_m: float = 150.0
    swing_m: float = 0.0
    climb_deg: float = 90.0
    max_dive_deg: float = 6.0
    zones: tuple = ()
    zone_margin_m: float = 0.0
    areas: tuple[tuple[float, float, float, float], ...] = ()


def outside_m(xy: np.ndarray, areas) -> float:
    """How far the farthest of the points xy (n, 2) lies outside every box of `areas` (0: all inside one)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    gaps = []
    for x0, x1, y0, y1 in areas:
        dx = np.maximum(np.maximum(x0 - xy[:, 0], xy[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - xy[:, 1], xy[:, 1] - y1), 0.0)
        gaps.append(np.hypot(dx, dy))
    return float(np.max(np.min(gaps, axis=0))) if gaps and xy.size else 0.0


OUTSIDE_AREAS = "outside the flight space and the launch area"


def _area_text(areas) -> str:
    return " or ".join(f"x in [{a[0]:g}, {a[1]:g}], y in [{a[2]:g}, {a[3]:g}]" for a in areas)


def climb_out_end_m(
    req: HoldRequest, hold: Hold, terrain: Terrain, climb_deg: float, ground_m: float | None = None
) -> np.ndarray:
    """(2,) where the takeoff hands over to the loiter: the climb-out runs straight from the launch site
    (under S) towards the hold centre (the runway points there, mission.build) until it reaches the hold
    altitude at `climb_deg`, at least to the circle; a climb-out that ends inside the circle crosses it
    and is handed over where it leaves it on the far side (docs/validation.md, ArduPlane SITL: "a takeoff that ends
    inside the circle crosses it radially and swings out by about a turn radius"). `ground_m`: the
    terrain height under the launch site (`launch_ground_m`), where the caller has it already."""
    return climb_out_ends_m(req, [hold], terrain, climb_deg, ground_m)[0]


def climb_out_ends_m(
    req: HoldRequest, holds: list[Hold], terrain: Terrain, climb_deg: float, ground_m: float | None = None
) -> np.ndarray:
    """(m, 2) climb_out_end_m of each of one UAV's options, in one array pass. The distance from the launch
    site to a centre is np.linalg.norm's of one vector, x.dot(x): a stacked matmul of row by column
    computes it with the same dot for each option."""
    a = np.asarray(req.start_m, dtype=float)[:2]
    c = np.array([h.circle.centre_m[:2] for h in holds], dtype=float).reshape(-1, 2)
    r = np.array([h.circle.radius_m for h in holds], dtype=float)
    d = c - a
    run = np.sqrt(d[:, None, :] @ d[:, :, None])[:, 0, 0]
    moved = run >= 1e-9  # else the launch site itself
    if not moved.any():
        return np.tile(a, (len(holds), 1))
    ground = launch_ground_m(req, terrain) if ground_m is None else ground_m
    z = np.array([h.circle.centre_m[2] for h in holds], dtype=float)
    climb = np.maximum(z - ground, 0.0) / math.tan(math.radians(climb_deg))
    along = np.maximum(climb, np.where(run > r, run - r, 0.0))
    if climb_deg < 90.0:  # ends inside the circle: out through its far side
        along = np.where(np.abs(along - run) < r, run + r, along)
    return np.where(moved[:, None], a + d * (along / np.where(moved, run, 1.0))[:, None], a)


def launch_ground_m(req: HoldRequest, terrain: Terrain) -> float:
    """The terrain height under the launch site (below the route start S)."""
    a = np.asarray(req.start_m, dtype=float)[:2]
    return float(terrain_height_m(terrain, a[:1], a[1:2])[0])


def place_holds(
    requests: list[HoldRequest],
    run_in_m: float,
    early_separation_m: float,
    terrain: Terrain,
    margin_m: float = 0.0,
    stacking: Stacking = Stacking(),
) -> tuple[list[Hold], list[tuple[list[str], str]]]:
    """Holds in request order and the problems found: (names of the UAVs concerned, sentence).

    Two UAVs' start phases must be D + `margin_m` apart (the scenario's margins.separation_m, as for the
    planned routes: ArduPlane flies a hold circle tens of metres wide of the planned one; crossing_6uav's
    holds 554 m apart as planned came 462 m apart in SITL), or, at different levels, `stacking.step_m`
    apart in height (mission/hold_gaps.py `separation_equivalent_m`).

    Each UAV may hold on either side of its first leg, with a run-in of 1, 1/2, 2, 1/4 or 3 times
    `run_in_m` (4 and 6 times for crowded launches; preferred in that order), and at one of
    `stacking.levels` levels above S.
    Two UAVs' start phases are apart by the smallest of their hold circles' distance, the smallest
    distance, second by second, over the last FINAL_S before the route start (see `_final_track_m`), and
    each one's entry (`hold_gaps.entry_gap_m`: climb-out, swing onto the circle) against the other's hold.
    The chosen combination has the fewest holds in the terrain, a wind zone or above the ceiling, then
    the fewest pairs closer than D, then the fewest levels, then the run-ins nearest `run_in_m`, then
    the largest smallest distance: UAV by UAV first; when that leaves a problem, all combinations at S's
    altitude (up to MAX_JOINT_COMBINATIONS) or else one UAV at a time while that improves."""
    st = stacking
    need = early_separation_m + margin_m
    step = st.step_m if st.levels else math.inf  # without levels, heights count only in the 3D distance
    flat = [(d, m, 0) for m in RUN_IN_MULTIPLES for d in DIRECTIONS]
    keys, seen = list(flat), set()
    for lv in range(1, st.levels + 1):  # a level's run-in is at least its descent: shorter multiples coincide
        for m in RUN_IN_MULTIPLES:
            length = max(run_in_m * m, lv * st.step_m / math.tan(math.radians(st.max_dive_deg)))
            if (lv, length) not in seen:
                seen.add((lv, length))
                keys.extend((d, m, lv) for d in DIRECTIONS)
    n = len(requests)
    options = [{k: _hold(req, _run_in_for(req, run_in_m, k, st), k[0], k[2] * st.step_m) for k in keys}
               for req in requests]  # fmt: skip
    bad = [dict(zip(keys, _blocked(requests[i], [options[i][k] for k in keys], terrain, st), strict=True))
           for i in range(n)]  # fmt: skip
    # One array pass per UAV over all its options (the same values as the one-option functions).
    tracks, ends, reach = [], [], []
    for req, o in zip(requests, options, strict=True):
        holds_i = [o[k] for k in keys]
        track_i = _final_tracks_m(req, holds_i)
        end_i = climb_out_ends_m(req, holds_i, terrain, st.climb_deg, launch_ground_m(req, terrain))
        tracks.append(dict(zip(keys, track_i, strict=True)))
        ends.append(dict(zip(keys, end_i, strict=True)))
        reach.append(dict(zip(keys, _reaches_m(req, holds_i, end_i, track_i, st.swing_m), strict=True)))
    dist: dict[tuple, float] = {}
    prune = n > EXACT_UAVS
    near, close = _neighbours(reach, need)
    index = {k: a for a, k in enumerate(keys)}
    bad_at = [np.array([bad[i][k] for k in keys], dtype=int) for i in range(n)]
    gaps = HoldGaps(requests, options, tracks, ends, reach, keys, need, step, st.swing_m, prune)

    def fill(wanted) -> None:
        """Measures the pairs (i, j, a, b) (i < j) not measured yet, in one pass (mission/hold_gaps.py)."""
        missing = [w for w in dict.fromkeys(wanted) if w not in dist]
        if missing:
            i, j, a, b = zip(*missing, strict=True)
            got = gaps.measure(i, j, [index[k] for k in a], [index[k] for k in b])
            dist.update(zip(missing, got.tolist(), strict=True))

    def distances(wanted: list[tuple]) -> np.ndarray:
        """The distances of the pairs (i, j, a, b) (i < j), in order, measuring the ones not measured yet."""
        fill(wanted)
        return np.array([dist[w] for w in wanted])

    def d(i: int, j: int, a: tuple, b: tuple) -> float:
        key = (i, j, a, b)
        if key not in dist:
            fill([key])
        return dist[key]

    def oriented(i: int, j: int, a: tuple, b: tuple) -> tuple:
        """The key of pair(i, j, a, b) in `dist`."""
        return (i, j, a, b) if i < j else (j, i, b, a)

    def all_pairs(combo) -> list[tuple]:
        return [(a, b, combo[a], combo[b]) for a in range(len(combo)) for b in range(a + 1, len(combo))]

    def score(combo: tuple) -> tuple:
        fill(all_pairs(combo))
        pairs = [d(i, j, combo[i], combo[j]) for i in range(len(combo)) for j in range(i + 1, len(combo))]
        return (
            -sum(bad[i][k] for i, k in enumerate(combo)),
            -sum(p < need for p in pairs),
            -sum(k[2] for k in combo),
            -sum(abs(math.log2(k[1])) for k in combo),
            min(pairs, default=math.inf),
        )

    def added(prefix: tuple, base: tuple, k: tuple) -> tuple:
        """score((*prefix, k)) from score(prefix) = base: only the new UAV's pairs are new."""
        i = len(prefix)
        pairs = [d(j, i, prefix[j], k) for j in range(i)]
        return (
            base[0] - bad[i][k],
            base[1] - sum(p < need for p in pairs),
            base[2] - k[2],
            base[3] - abs(math.log2(k[1])),
            min(base[4], min(pairs, default=math.inf)),
        )

    def greedy(order: list[tuple], rank: str = "distance") -> list[tuple]:
        """UAV by UAV (plan order), each the option that keeps the fewest problems with the ones placed,
        ties broken by `rank`: "all" (the whole score), "distance" (the largest smallest distance) or
        "first" (the first in `order`)."""
        out: list[tuple] = []
        base = score(())
        cut = {"all": slice(None), "first": slice(0, 2)}.get(rank)
        for _ in range(n):  # max keeps the first of equals: `order` breaks the ties
            fill((j, len(out), out[j], k) for k in order for j in range(len(out)))
            if cut is None:
                k = max(order, key=lambda k: (sc := added(tuple(out), base, k))[:2] + sc[4:])
            else:
                k = max(order, key=lambda k: added(tuple(out), base, k)[cut])
            base = added(tuple(out), base, k)
            out.append(k)
        return out

    def pair(i: int, j: int, a: tuple, b: tuple) -> float:
        return d(*oriented(i, j, a, b))

    def table(combo: list[tuple]) -> np.ndarray:
        """n x n distances of combo's pairs (inf on the diagonal)."""
        out = np.full((n, n), np.inf)
        fill(all_pairs(combo))
        for a in range(n):
            for b in range(a + 1, n):
                out[a, b] = out[b, a] = d(a, b, combo[a], combo[b])
        return out

    def far_nearest(i: int, combo: list[tuple], choices: list[tuple]) -> dict[tuple, float]:
        """For each k of choices, the smallest distance of UAV i with option k to the others with their
        options in combo that are out of its reach (not in near[i][k]): one pass over them all, the
        values `pair` gives without keeping them (96 UAVs: 50 options x ~90 others per UAV and descent).
        The distances are finite or inf, never NaN, so the smallest does not depend on their order."""
        k_at = np.array([index[k] for k in choices], dtype=np.intp)
        far = ~close[i][k_at]  # (choices, n)
        far[:, i] = False
        rows, j = np.nonzero(far)
        out = dict.fromkeys(choices, math.inf)
        if not j.size:
            return out
        a, b = k_at[rows], np.array([index[combo[o]] for o in range(n)], dtype=np.intp)[j]
        first = j > i  # stored the way `oriented` says: the lower UAV first
        got = gaps.measure(np.where(first, i, j), np.where(first, j, i), np.where(first, a, b), np.where(first, b, a))
        smallest = np.full(len(choices), np.inf)
        np.minimum.at(smallest, rows, got)
        return dict(zip(choices, smallest.tolist(), strict=True))

    def replaced(
        combo: list[tuple], i: int, pairs: np.ndarray, to_others: dict[tuple, float]
    ) -> Callable[[tuple], tuple]:
        """k -> score of combo with UAV i's option replaced by k, in O(n) per k (only i's pairs change);
        `pairs`: table(combo), `to_others`: far_nearest(i, combo, ...). The UAVs out of reach of k are need
        apart: they count only for the smallest distance, and not even there when a pair closer than need
        is left."""
        keep = np.ones(n, dtype=bool)
        keep[i] = False
        rest = pairs[np.ix_(keep, keep)]
        others = [j for j in range(n) if j != i]
        base = (
            -sum(bad[j][combo[j]] for j in others),
            -(int(np.count_nonzero(rest < need)) // 2),
            -sum(combo[j][2] for j in others),
            -sum(abs(math.log2(combo[j][1])) for j in others),
            float(rest.min()) if n > 1 else math.inf,
        )

        def of(k: tuple) -> tuple:
            row = [pair(i, j, k, combo[j]) for j in near[i][k]]
            smallest = min(base[4], min(row, default=math.inf))
            if smallest >= need:  # the far pairs may hold the smallest distance
                smallest = min(smallest, to_others[k])  # the near ones are in `row`
            return (
                base[0] - bad[i][k],
                base[1] - sum(p < need for p in row),
                base[2] - k[2],
                base[3] - abs(math.log2(k[1])),
                smallest,
            )

        return of

    def descend(combo: list[tuple], choices: list[tuple]) -> list[tuple]:
        """One UAV at a time to its best option given the others, while that helps."""
        combo = list(combo)
        for _ in range(8 if n <= EXACT_UAVS else 1):
            before = score(tuple(combo))
            pairs = table(combo)
            for i in range(n):
                fill(oriented(i, j, k, combo[j]) for k in choices for j in near[i][k])
                combo[i] = max(choices, key=replaced(combo, i, pairs, far_nearest(i, combo, choices)))
                fill(oriented(i, j, combo[i], combo[j]) for j in range(n) if j != i)
                for j in range(n):
                    if j != i:
                        pairs[i, j] = pairs[j, i] = pair(i, j, combo[i], combo[j])
            if score(tuple(combo)) <= before:
                break
        return combo

    def repair(combo: list[tuple], choices: list[tuple], steps_per_uav: int = REPAIR_STEPS_PER_UAV) -> list[tuple]:
        """Min-conflicts local search over every option (levels included): a UAV with a problem, drawn
        at random (a fixed seed: the same holds every time), takes the option with the fewest problems
        given the others, then the lowest level, then the run-in nearest run_in_m; among equals one at
        random. Stops when no UAV has a problem or after `steps_per_uav` steps per UAV."""
        rng = np.random.default_rng(REPAIR_SEED)
        combo = list(combo)
        ordered = sorted(choices, key=lambda k: (k[2], abs(math.log2(k[1]))))  # the preference, stable

        def conflicts(i: int, k: tuple) -> int:  # the UAVs out of reach of option k are never closer
            return bad[i][k] + sum(pair(i, j, k, combo[j]) < need for j in near[i][k])

        in_choices = np.array([index[k] for k in choices])
        in_order = np.array([index[k] for k in ordered])
        within = [np.flatnonzero(close[i][in_choices].any(axis=0)) for i in range(n)]
        columns: dict[tuple[int, int, tuple], np.ndarray] = {}

        def counted(i: int, at: np.ndarray) -> np.ndarray:
            """conflicts(i, k) for the options keys[at], given the others: one column per neighbour and
            option of its, kept while the neighbour keeps that option (the steps revisit the same ones)."""
            total = bad_at[i][at].astype(int)
            for j in within[i]:
                col = columns.get((i, j, combo[j]))
                if col is None:  # pair(i, j, a, combo[j]) < need for every choice a within reach of j
                    col = np.zeros(len(keys), dtype=int)
                    at_j = in_choices[close[i][in_choices, j]]
                    col[at_j] = distances([oriented(i, j, keys[a], combo[j]) for a in at_j]) < need
                    columns[(i, j, combo[j])] = col
                total += col[at]
            return total

        fill(oriented(i, j, combo[i], combo[j]) for i in range(n) for j in near[i][combo[i]])
        count = [conflicts(i, combo[i]) for i in range(n)]  # kept up to date as options change
        for _ in range(steps_per_uav * n):
            troubled = [i for i in range(n) if count[i]]
            if not troubled:
                break
            i = troubled[int(rng.integers(len(troubled)))]
            if rng.random() < REPAIR_NOISE:  # any of the options with the fewest problems
                ranked = counted(i, in_choices)
                ties = [choices[a] for a in np.flatnonzero(ranked == ranked.min())]
                k_new = ties[int(rng.integers(len(ties)))]
            else:  # the preferred option with the fewest problems (the first of them in preference order)
                k_new = ordered[int(np.argmin(counted(i, in_order)))]
            old, combo[i] = combo[i], k_new
            moved = sorted(set(near[i][old]) | set(near[i][k_new]))
            fill(oriented(j, i, combo[j], k) for j in moved for k in (old, k_new))
            for j in moved:  # only i's pairs within reach change
                count[j] += (pair(j, i, combo[j], k_new) < need) - (pair(j, i, combo[j], old) < need)
            count[i] = conflicts(i, k_new)
        return combo

    chosen = greedy(flat, "all")  # UAV by UAV first; more only when that leaves a problem
    if score(tuple(chosen))[:2] != (0, 0) and n > EXACT_UAVS:  # many UAVs: repair, further back, then levels
        chosen = repair(chosen, flat, REPAIR_STEPS_PER_UAV // 3)
        if score(tuple(chosen))[:2] != (0, 0) and st.levels:
            chosen = descend(repair(chosen, keys), keys)
    elif score(tuple(chosen))[:2] != (0, 0):
        if len(flat) ** n <= MAX_JOINT_COMBINATIONS:
            fill((i, j, a, b) for i in range(n) for j in range(i + 1, n) for a in flat for b in flat)
            chosen = list(max(itertools.product(flat, repeat=n), key=score))
        else:  # too many combinations: start UAV by UAV from three preferences, then improve locally
            starts = [chosen, greedy(sorted(flat, key=lambda k: k[1])), greedy(sorted(flat, key=lambda k: -k[1]))]
            chosen = max((descend(c, flat) for c in starts), key=lambda c: score(tuple(c)))
            if score(tuple(chosen))[:2] != (0, 0):  # holds further back before any level
                repaired = descend(repair(chosen, flat), flat)
                if score(tuple(repaired)) > score(tuple(chosen)):
                    chosen = repaired
    if score(tuple(chosen))[:2] != (0, 0) and st.levels and n <= EXACT_UAVS:  # no room at S's altitude: levels
        # Top level first in launch (plan) order: a UAV launched later then climbs to a lower level and
        # never through an occupied one.
        top_down = sorted(keys, key=lambda k: (-k[2], abs(math.log2(k[1]))))
        starts = [greedy(keys, "all"), greedy(top_down, "first")]
        stacked = max((descend(repair(c, keys), keys) for c in starts), key=lambda c: score(tuple(c)))
        if score(tuple(stacked)) > score(tuple(chosen)):
            chosen = stacked
    holds = [_raised_for_transit(requests[i], options[i][k], terrain) for i, k in enumerate(chosen)]
    for i, h in enumerate(holds):
        if h is not options[i][chosen[i]]:  # raised: its distances are measured again
            options[i][chosen[i]] = h
            tracks[i][chosen[i]] = _final_track_m(requests[i], h)
            ends[i][chosen[i]] = climb_out_end_m(requests[i], h, terrain, st.climb_deg)
            gaps.set_option(i, index[chosen[i]], h, tracks[i][chosen[i]], ends[i][chosen[i]])
            dist.clear()
    problems: list[tuple[list[str], str]] = []
    fill(all_pairs(chosen))
    for i, req in enumerate(requests):
        problems.extend(
            ([req.name], why) for why in _clearance(req, holds[i], holds[i].circle.samples_m(), terrain, st)
        )
    needed = (
        f"cooperation.early_separation_m + margins.separation_m = {early_separation_m:g} + {margin_m:g} m"
        if margin_m
        else f"cooperation.early_separation_m = {early_separation_m:g} m"
    )
    if st.levels:
        needed += f" (or {st.step_m:g} m in height)"
    for i in range(n):
        for j in range(i + 1, n):
            gap = d(i, j, chosen[i], chosen[j])
            if gap < need:
                a, b = requests[i].name, requests[j].name
                problems.append(([a, b], f"hold circles and run-ins of {a} and {b} (their entries included) come "
                                 f"{gap:.0f} m close, less than {needed}"))  # fmt: skip
    return holds, problems


def _reaches_m(
    req: HoldRequest, holds: list[Hold], ends_m: np.ndarray, tracks_m: np.ndarray, swing_m: float
) -> list[tuple[tuple[float, float], float]]:
    """For each of one UAV's options, a disk (centre, radius) holding its whole footprint: circle, run-in,
    final track, climb-out and swing (for the spatial pruning of place_holds); `ends_m` (m, 2), `tracks_m`
    (m, n, 3), in one array pass. The distances to the points are np.linalg.norm's over the last axis
    (the same sum of two squares); the one to the climb-out's end is np.linalg.norm's of one vector,
    x.dot(x), which a stacked matmul of row by column computes with the same dot for each option."""
    c = np.array([h.circle.centre_m[:2] for h in holds], dtype=float).reshape(-1, 2)
    ends_m = np.asarray(ends_m, dtype=float).reshape(-1, 2)
    start = np.broadcast_to(np.asarray(req.start_m, dtype=float)[:2], (len(holds), 1, 2))
    pts = np.concatenate([np.asarray(tracks_m)[:, :, :2], start, ends_m[:, None, :]], axis=1)
    far = np.max(np.linalg.norm(pts - c[:, None, :], axis=2), axis=1)
    e = ends_m - c
    to_end = np.sqrt(e[:, None, :] @ e[:, :, None])[:, 0, 0]
    return [
        ((float(x), float(y)), max(h.circle.radius_m, float(f), float(t) + swing_m))
        for h, (x, y), f, t in zip(holds, c.tolist(), far, to_end, strict=True)
    ]


def _neighbours(reach: list[dict], need_m: float) -> tuple[list[dict[tuple, list[int]]], list[np.ndarray]]:
    """For each UAV and each of its options, the other UAVs that may come closer than need_m with some option of
    theirs, compared in one go per UAV (every distance place_holds measures is at least the gap between the two
    options' reach disks, so the UAVs left out are need_m apart whatever they choose): as lists per option,
    and as one (options x UAVs) boolean table per UAV, options in `reach`'s order. Every UAV has the same
    options (as place_holds makes them)."""
    n = len(reach)
    keys = list(reach[0]) if n else []
    centre, radius = reach_arrays(reach, keys)  # (n, options, 2), (n, options)
    # A disk round each UAV's option disks: two UAVs whose disks are need_m + 1 m apart (a metre for the
    # rounding) have no pair of options within need_m + 1e-6 m, and their options are not compared.
    hub = [c.mean(axis=0) if len(c) else np.zeros(2) for c in centre]
    hub_r = np.array([float(np.max(np.hypot(*(c - h).T) + r)) if len(c) else 0.0
                      for c, h, r in zip(centre, hub, radius, strict=True)])  # fmt: skip
    hubs = np.array(hub).reshape(n, 2)
    out, tables = [], []
    for i in range(n):
        close = np.zeros((len(keys), n), dtype=bool)
        maybe = np.flatnonzero(np.hypot(*(hubs - hubs[i]).T) - hub_r - hub_r[i] < need_m + 1.0)
        maybe = maybe[maybe != i]
        # An option a of i and a UAV j are compared only when a's disk comes within need_m + 1 m of j's hub
        # disk (which holds all of j's option disks: the gap of a and any option of j is at least that).
        hd = centre[i][:, None, :] - hubs[maybe][None, :, :]
        lower = np.hypot(hd[..., 0], hd[..., 1]) - hub_r[maybe][None, :] - radius[i][:, None]
        rows, at = np.nonzero(lower < need_m + 1.0)
        j = maybe[at]
        d = centre[i][rows][:, None, :] - centre[j]  # (pairs, options of j, 2)
        gap = np.hypot(d[..., 0], d[..., 1]) - radius[i][rows][:, None]
        close[rows, j] = (gap - radius[j] < need_m + 1e-6).any(axis=1)
        out.append({k: np.flatnonzero(close[a]).tolist() for a, k in enumerate(keys)})
        tables.append(close)
    return out, tables


def _run_in_for(req: HoldRequest, run_in_m: float, key: tuple, st: Stacking) -> float:
    """The run-in of an option: the multiple of run_in_m, lengthened so that a raised level descends to S no
    steeper than max_dive_deg."""
    return max(run_in_m * key[1], key[2] * st.step_m / math.tan(math.radians(st.max_dive_deg)))


CLIMB_OUT_CORRIDOR_M = 2000.0
# A raised hold keeps this much above terrain + min_clearance_m: ArduPlane held the hold altitude within
# about 20 m in SITL (a hold raised to exactly the clearance flew 1.6 m below it).
HOLD_ALTITUDE_MARGIN_M = 30.0


def _raised_for_transit(req: HoldRequest, hold: Hold, terrain: Terrain) -> Hold:
    """The hold raised, if need be, so that the climb-out's way to it keeps min_clearance_m: the takeoff
    item climbs to the hold altitude and ArduPlane then flies straight to the hold, over whatever lies
    between the launch site (under S) and the circle (measured in SITL on plateau_3uav_paper: 3.8 m above
    a hill south of the start at S's altitude). The run-in then descends from the hold to S."""
    c = hold.circle
    # Where the aircraft goes between its launch and the circle is up to the runway heading and the
    # turns (in SITL it passed 1.4 km south of the line from the launch site to the hold centre): take
    # a corridor CLIMB_OUT_CORRIDOR_M wide on either side of that line, and the circle itself.
    line = segment_samples_m(
        np.array([req.start_m[0], req.start_m[1], 0.0]), np.array([c.centre_m[0], c.centre_m[1], 0.0]), 100.0
    )
    ring = np.linspace(-CLIMB_OUT_CORRIDOR_M, CLIMB_OUT_CORRIDOR_M, 13)
    gx, gy = np.meshgrid(ring, ring)
    disk = np.hypot(gx, gy) <= CLIMB_OUT_CORRIDOR_M
    corridor = (line[:, None, :2] + np.column_stack([gx[disk], gy[disk]])[None, :, :]).reshape(-1, 2)
    way = np.vstack([corridor, c.samples_m()[:, :2], segment_samples_m(np.array(hold.gate_m), req.start_m)[:, :2]])
    try:
        ground = float(np.max(terrain_height_m(terrain, way[:, 0], way[:, 1])))
    except ScenarioError:  # the corridor reaches beyond the DEM's window: where there is data
        ground = float(np.max(terrain_height_m(terrain, *_within(terrain, way).T)))
    need = ground + req.profile.min_clearance_m + HOLD_ALTITUDE_MARGIN_M
    if need <= c.centre_m[2]:
        return hold
    z = float(math.ceil(need))
    circle = Circle((c.centre_m[0], c.centre_m[1], z), c.radius_m, c.direction)
    return Hold(circle, (hold.gate_m[0], hold.gate_m[1], z), hold.run_in_m)


def _within(terrain: Terrain, xy: np.ndarray) -> np.ndarray:
    """The points of xy (n, 2) where the terrain has data (each looked up alone: a DEM raises outside)."""
    keep = []
    for p in xy:
        try:
            terrain_height_m(terrain, p[:1], p[1:2])
            keep.append(p)
        except ScenarioError:
            pass
    return np.array(keep).reshape(-1, 2)


# The last FINAL_S seconds before the route start are flown at the first leg's speed (flightsim.groundstation.release
# plans the end of the phase lock so), which puts every UAV at a known point at each moment: on its
# hold circle, then on its run-in. Their distances are checked at each second of that time.
FINAL_S = 90.0


def _final_track_m(req: HoldRequest, hold: Hold, step_s: float = 1.0) -> np.ndarray:
    """(n, 3) positions at t = -FINAL_S ... 0 s (route start at t = 0): the run-in back from S, and
    before the gate the hold circle flown backwards at the same speed."""
    return _final_tracks_m(req, [hold], step_s)[0]


def _final_tracks_m(req: HoldRequest, holds: list[Hold], step_s: float = 1.0) -> np.ndarray:
    """(m, n, 3): _final_track_m of each of one UAV's options, in one array pass (the same operations in the
    same order on each element; the gate's bearing with math.atan2 per option, as before)."""
    t = np.arange(-FINAL_S, 0.0 + 1e-9, step_s)
    back_m = -t * req.speed_mps  # distance still to fly to S
    u = np.asarray(req.heading, dtype=float)
    s = np.asarray(req.start_m, dtype=float)

    def column(values) -> np.ndarray:
        return np.array(values, dtype=float).reshape(-1, 1)

    run_in = column([h.run_in_m for h in holds])
    cx, cy, cz = (column([h.circle.centre_m[j] for h in holds]) for j in range(3))
    radius = column([h.circle.radius_m for h in holds])
    g_bearing = column([math.atan2(h.gate_m[0] - h.circle.centre_m[0], h.gate_m[1] - h.circle.centre_m[1])
                        for h in holds])  # fmt: skip
    sign = column([1.0 if h.circle.direction == "cw" else -1.0 for h in holds])  # cw: the bearing grows
    gate_z = column([h.gate_m[2] for h in holds])
    on_run = back_m <= run_in  # (m, n)
    run_xy = s[:2] - back_m[:, None] * u  # (n, 2) on the run-in, whatever its length
    b = g_bearing - sign * (back_m - run_in) / radius
    out = np.empty((len(holds), t.size, 3))
    out[..., 0] = np.where(on_run, run_xy[:, 0], cx + radius * np.sin(b))
    out[..., 1] = np.where(on_run, run_xy[:, 1], cy + radius * np.cos(b))
    # on the circle at the hold's altitude, then down (or up) the run-in to S
    out[..., 2] = np.where(on_run, s[2] + (gate_z - s[2]) * back_m / np.maximum(run_in, 1e-9), cz)
    return out


def _blocked(req: HoldRequest, holds: list[Hold], terrain: Terrain, st: Stacking) -> list[bool]:
    """bool(_clearance(req, hold, hold.circle.samples_m(), ...)) for each of one UAV's hold options, with
    the terrain under all their circles and run-ins looked up in one call: the same tests (wind zones, the
    ceiling, the terrain where the points are not all above its bound, the launch area), without the
    sentences. The hold search asks this of every option (24 UAVs: 1224 options, as many terrain calls
    one by one). A point outside the terrain data: each option on its own, as _clearance says."""
    try:
        return _blocked_within(req, holds, terrain, st)
    except ScenarioError:
        return [bool(_clearance(req, h, h.circle.samples_m(), terrain, st)) for h in holds]


def _blocked_within(req: HoldRequest, holds: list[Hold], terrain: Terrain, st: Stacking) -> list[bool]:
    prof, start = req.profile, np.asarray(req.start_m, dtype=float)
    out = [False] * len(holds)
    looked, owner = [], []
    for m, hold in enumerate(holds):
        gate = np.array(hold.gate_m)
        # The boxes and tops of the circle's and the run-in's samples, from their extreme points: a sum
        # rounds monotonically, so the samples' min and max are the extreme terms' sums (`_circle_box_m`);
        # the run-in's samples run linearly from the gate to gate + (S - gate).
        end = gate + (start - gate)
        c_lo, c_hi = _circle_box_m(hold.circle)
        r_lo, r_hi = np.minimum(gate, end), np.maximum(gate, end)
        out[m] = (
            max(hold.circle.centre_m[2], float(r_hi[2])) > prof.ceiling_m + 1e-6
            or bool(zone_problem(hold.circle, st.zones, st.zone_margin_m, st.swing_m))
            or bool(_segment_zone_problem(gate, req.start_m, st))
        )
        if st.areas and not out[m]:
            out[m] = bool(_area_problems(req, hold, segment_samples_m(gate, req.start_m), terrain, st))
        if out[m]:
            continue
        for lo, hi, z_m, points in (
            (c_lo, c_hi, hold.circle.centre_m[2], hold.circle.samples_m),
            (r_lo, r_hi, float(r_lo[2]), lambda g=gate: segment_samples_m(g, req.start_m)),
        ):
            if below_bound(z_m, lo, hi, terrain, prof):  # the samples' lowest point and box
                looked.append(points())
                owner.append(m)
    if looked:
        every = np.concatenate(looked)
        margin = every[:, 2] - terrain_height_m(terrain, every[:, 0], every[:, 1]) - prof.min_clearance_m
        starts = np.cumsum([0] + [len(p) for p in looked[:-1]])
        for m, low in zip(owner, np.minimum.reduceat(margin, starts).tolist(), strict=True):
            out[m] = out[m] or low < 0.0
    return out


@functools.lru_cache(maxsize=64)
def _ring_extent_m(radius_m: float) -> tuple[float, float, float, float]:
    """min and max of radius·cos and radius·sin over Circle.samples_m's angles."""
    a = sample_angles_rad(radius_m)
    c, s = radius_m * np.cos(a), radius_m * np.sin(a)
    return float(c.min()), float(c.max()), float(s.min()), float(s.max())


def _circle_box_m(circle: Circle) -> tuple[np.ndarray, np.ndarray]:
    """The (x, y) box of circle.samples_m(), without the samples."""
    cmin, cmax, smin, smax = _ring_extent_m(circle.radius_m)
    cx, cy, _ = circle.centre_m
    return np.array([cx + cmin, cy + smin]), np.array([cx + cmax, cy + smax])


def _clearance(req: HoldRequest, hold: Hold, pts: np.ndarray, terrain: Terrain, st: Stacking = Stacking()) -> list[str]:
    try:
        return _clearance_within(req, hold, pts, terrain, st)
    except ScenarioError as err:  # a hold far back, beyond the DEM's window: not an option
        return [f"{req.name}: hold circle: outside the terrain data ({err})"]


def _clearance_within(req: HoldRequest, hold: Hold, pts: np.ndarray, terrain: Terrain, st: Stacking) -> list[str]:
    out = []
    why = zone_problem(hold.circle, st.zones, st.zone_margin_m, st.swing_m) or clearance_problem(
        pts, terrain, req.profile
    )
    if why:
        out.append(f"{req.name}: hold circle{' and its entry' if st.swing_m else ''}: {why}")
    run_in = segment_samples_m(np.array(hold.gate_m), req.start_m)
    why = _segment_zone_problem(np.array(hold.gate_m), req.start_m, st) or clearance_problem(
        run_in, terrain, req.profile
    )
    if why:
        out.append(f"{req.name}: run-in from the gate to the route start: {why}")
    if st.areas:
        out.extend(_area_problems(req, hold, run_in, terrain, st))
    return out


def _area_problems(req: HoldRequest, hold: Hold, run_in: np.ndarray, terrain: Terrain, st: Stacking) -> list[str]:
    """The start phases that leave the flight space and the launch area, each named."""
    end = climb_out_end_m(req, hold, terrain, st.climb_deg)
    s = np.asarray(req.start_m, dtype=float)[:2]
    climb = s + np.linspace(0.0, 1.0, 21)[:, None] * (end - s)[None, :]
    ring = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)
    swing = end + st.swing_m * np.column_stack([np.cos(ring), np.sin(ring)])
    out = []
    where = f"{OUTSIDE_AREAS} ({_area_text(st.areas)})"
    for phase, pts in (
        ("takeoff and climb-out" + (", swing onto the hold" if st.swing_m else ""), np.vstack([climb, swing])),
        ("hold circle", hold.circle.samples_m()[:, :2]),
        ("run-in from the gate to the route start", run_in[:, :2]),
    ):
        gap = outside_m(pts, st.areas)
        if gap > 0.0:
            out.append(f"{req.name}: {phase}: reaches {gap:.0f} m {where}")
    return out


def _segment_zone_problem(a: np.ndarray, b: np.ndarray, st: Stacking) -> str:
    """'' if the straight segment a -> b (3D) keeps every wind zone's sphere plus its margin away."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ab = b - a
    for k, zone in enumerate(st.zones):
        c = zone.centre_m
        t = 0.0 if not ab.any() else float(np.clip((c - a) @ ab / (ab @ ab), 0.0, 1.0))
        gap = float(np.linalg.norm(a + t * ab - c))
        if gap < zone.radius_m + st.zone_margin_m:
            return (f"it passes {gap:.0f} m from the centre of wind zone {k} (radius {zone.radius_m:g} m + "
                    f"margins.wind_zone_m {st.zone_margin_m:g} m)")  # fmt: skip
    return ""
