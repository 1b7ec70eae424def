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
hold may lie outside the planning box (x < 0): nothing but the terrain and the other holds matter there.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from mission.circles import (
    DIRECTIONS,
    Circle,
    circle_distance_m,
    clearance_problem,
    segment_samples_m,
    tangent_circle,
)
from mission.timing import turn_radius_m
from planner.scenario import Profile, Terrain
from planner.terrain import terrain_height_m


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


def _hold(req: HoldRequest, run_in_m: float, direction: str) -> Hold:
    gate = np.asarray(req.start_m, dtype=float).copy()
    gate[:2] -= run_in_m * req.heading
    return Hold(tangent_circle(gate, req.heading, req.radius_m, direction), tuple(float(c) for c in gate), run_in_m)


# A hold that comes too close to a neighbour's may sit further back: its run-in is then this many
# times mission.run_in_m (neighbouring starts of the bundled scenarios are 2 km apart, about one
# hold circle sized for the fastest phase-lock speed).
# A quarter or half of it brings a hold nearer its start, where the neighbours' first legs, extended
# backwards, are still apart (crossing_6uav's converge 2-3 km behind the starts).
RUN_IN_MULTIPLES = (1, 0.5, 2, 0.25, 3)
MAX_JOINT_COMBINATIONS = 50_000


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


def place_holds(
    requests: list[HoldRequest],
    run_in_m: float,
    early_separation_m: float,
    terrain: Terrain,
    margin_m: float = 0.0,
) -> tuple[list[Hold], list[tuple[list[str], str]]]:
    """Holds in request order and the problems found: (names of the UAVs concerned, sentence).

    Two UAVs' start phases must be D + `margin_m` apart (the scenario's margins.separation_m, as for the
    planned routes: ArduPlane flies a hold circle tens of metres wide of the planned one; crossing_6uav's
    holds 554 m apart as planned came 462 m apart in SITL).

    Each UAV may hold on either side of its first leg and with a run-in of 1, 1/2, 2, 1/4 or 3 times
    `run_in_m` (preferred in that order).
    Two UAVs' start phases are apart by the smallest of their hold circles' distance, the smallest
    distance, second by second, over the last FINAL_S before the route start (see `_final_track_m`), and
    each one's climb-out from its launch site to its hold against the other's hold (`climb_out_gap_m`).
    The chosen combination has the fewest holds in the terrain or above the ceiling, then the fewest
    pairs closer than D, then the run-ins nearest `run_in_m`, then the largest smallest distance: UAV
    by UAV first; when that leaves a problem, all combinations (up to MAX_JOINT_COMBINATIONS) or else
    one UAV at a time while that improves."""
    keys = [(d, m) for m in RUN_IN_MULTIPLES for d in DIRECTIONS]
    options = [{k: _hold(req, run_in_m * k[1], k[0]) for k in keys} for req in requests]
    pts = [{k: h.circle.samples_m() for k, h in o.items()} for o in options]
    n = len(requests)
    bad = [{k: bool(_clearance(requests[i], options[i][k], pts[i][k], terrain)) for k in keys} for i in range(n)]
    dist: dict[tuple, float] = {}

    tracks = [{k: _final_track_m(requests[i], o[k]) for k in keys} for i, o in enumerate(options)]

    def d(i: int, j: int, a: tuple, b: tuple) -> float:
        key = (i, j, a, b)
        if key not in dist:
            hi, hj = options[i][a].circle, options[j][b].circle
            dist[key] = min(
                circle_distance_m(hi, hj),
                float(np.min(np.linalg.norm(tracks[i][a] - tracks[j][b], axis=1))),
                climb_out_gap_m(requests[i].start_m, hi, hj),
                climb_out_gap_m(requests[j].start_m, hj, hi),
            )
        return dist[key]

    def score(combo: tuple) -> tuple:
        pairs = [d(i, j, combo[i], combo[j]) for i in range(len(combo)) for j in range(i + 1, len(combo))]
        return (
            -sum(bad[i][k] for i, k in enumerate(combo)),
            -sum(p < early_separation_m + margin_m for p in pairs),
            -sum(abs(math.log2(k[1])) for k in combo),
            min(pairs, default=math.inf),
        )

    def greedy(order: list[tuple]) -> list[tuple]:
        out: list[tuple] = []
        for _ in range(n):  # max keeps the first of equals: `order` breaks the ties
            out.append(max(order, key=lambda k: (sc := score((*out, k)))[:2] + sc[3:]))
        return out

    def descend(combo: list[tuple]) -> list[tuple]:
        """One UAV at a time to its best option given the others, while that helps."""
        combo = list(combo)
        for _ in range(8):
            before = score(tuple(combo))
            for i in range(n):
                combo[i] = max(keys, key=lambda k, i=i: score((*combo[:i], k, *combo[i + 1 :])))
            if score(tuple(combo)) <= before:
                break
        return combo

    chosen: list[tuple] = []
    for i in range(n):  # UAV by UAV first; more only when that leaves a problem
        chosen.append(max(keys, key=lambda k, i=i: score((*chosen, k))))
    if score(tuple(chosen))[:2] != (0, 0):
        if len(keys) ** n <= MAX_JOINT_COMBINATIONS:
            chosen = list(max(itertools.product(keys, repeat=n), key=score))
        else:  # too many combinations: start UAV by UAV from three preferences, then improve locally
            starts = [chosen, greedy(sorted(keys, key=lambda k: k[1])), greedy(sorted(keys, key=lambda k: -k[1]))]
            chosen = max((descend(c) for c in starts), key=lambda c: score(tuple(c)))
    holds = [_raised_for_transit(requests[i], options[i][k], terrain) for i, k in enumerate(chosen)]
    for i, h in enumerate(holds):
        options[i][chosen[i]] = h
        pts[i][chosen[i]] = h.circle.samples_m()
    return holds, _problems(requests, options, pts, chosen, early_separation_m, terrain, margin_m)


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
    need = (
        float(np.max(terrain_height_m(terrain, way[:, 0], way[:, 1])))
        + req.profile.min_clearance_m
        + HOLD_ALTITUDE_MARGIN_M
    )
    if need <= c.centre_m[2]:
        return hold
    z = float(math.ceil(need))
    circle = Circle((c.centre_m[0], c.centre_m[1], z), c.radius_m, c.direction)
    return Hold(circle, (hold.gate_m[0], hold.gate_m[1], z), hold.run_in_m)


# The last FINAL_S seconds before the route start are flown at the first leg's speed (flightsim.groundstation.release
# plans the end of the phase lock so), which puts every UAV at a known point at each moment: on its
# hold circle, then on its run-in. Their distances are checked at each second of that time.
FINAL_S = 90.0


def _final_track_m(req: HoldRequest, hold: Hold, step_s: float = 1.0) -> np.ndarray:
    """(n, 3) positions at t = -FINAL_S ... 0 s (route start at t = 0): the run-in back from S, and
    before the gate the hold circle flown backwards at the same speed."""
    t = np.arange(-FINAL_S, 0.0 + 1e-9, step_s)
    back_m = -t * req.speed_mps  # distance still to fly to S
    u = np.asarray(req.heading, dtype=float)
    s = np.asarray(req.start_m, dtype=float)
    out = np.empty((t.size, 3))
    on_run = back_m <= hold.run_in_m
    out[on_run, :2] = s[:2] - back_m[on_run, None] * u
    c = hold.circle
    g_bearing = math.atan2(hold.gate_m[0] - c.centre_m[0], hold.gate_m[1] - c.centre_m[1])
    sign = 1.0 if c.direction == "cw" else -1.0  # cw: the bearing grows along the flight
    b = g_bearing - sign * (back_m[~on_run] - hold.run_in_m) / c.radius_m
    out[~on_run, 0] = c.centre_m[0] + c.radius_m * np.sin(b)
    out[~on_run, 1] = c.centre_m[1] + c.radius_m * np.cos(b)
    out[:, 2] = s[2]
    return out


def _clearance(req: HoldRequest, hold: Hold, pts: np.ndarray, terrain: Terrain) -> list[str]:
    out = []
    why = clearance_problem(pts, terrain, req.profile)
    if why:
        out.append(f"{req.name}: hold circle: {why}")
    why = clearance_problem(segment_samples_m(np.array(hold.gate_m), req.start_m), terrain, req.profile)
    if why:
        out.append(f"{req.name}: run-in from the gate to the route start: {why}")
    return out


def _problems(
    requests: list[HoldRequest],
    options: list[dict[tuple, Hold]],
    pts: list[dict[tuple, np.ndarray]],
    sides: list[tuple],
    early_separation_m: float,
    terrain: Terrain,
    margin_m: float = 0.0,
) -> list[tuple[list[str], str]]:
    problems: list[tuple[list[str], str]] = []
    need = early_separation_m + margin_m
    needed = (
        f"cooperation.early_separation_m + margins.separation_m = {early_separation_m:g} + {margin_m:g} m"
        if margin_m
        else f"cooperation.early_separation_m = {early_separation_m:g} m"
    )
    for i, req in enumerate(requests):
        problems.extend(([req.name], why) for why in _clearance(req, options[i][sides[i]], pts[i][sides[i]], terrain))
    for i in range(len(requests)):
        for j in range(i + 1, len(requests)):
            a_, b_ = options[i][sides[i]], options[j][sides[j]]
            dist = min(
                circle_distance_m(a_.circle, b_.circle),
                float(
                    np.min(np.linalg.norm(_final_track_m(requests[i], a_) - _final_track_m(requests[j], b_), axis=1))
                ),
            )
            if dist < need:
                a, b = requests[i].name, requests[j].name
                problems.append(([a, b], f"hold circles and run-ins of {a} and {b} come {dist:.0f} m close, less than "
                                 f"{needed}"))  # fmt: skip
    return problems
