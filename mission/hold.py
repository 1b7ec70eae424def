"""The timed start: where each UAV holds before its release, and whether the holds are safe.

Geometry (local frame, x east, y north): u is the horizontal unit vector of the first leg (route start
S to the first waypoint), right(u) = (u_y, -u_x). The gate G = S - run_in_m · u at S's altitude. A
clockwise hold has its centre at H = G + R_h · right(u), a counter-clockwise one at G - R_h · right(u);
either way the circling aircraft passes G heading exactly along u, so once released there it flies
straight G -> S -> first leg. R_h = ceil(hold_radius_factor · V² / (g · tan(max_bank))) at the first
leg's TAS V.

Side rule: UAV by UAV (plan order), the side whose circle keeps the largest smallest 3D distance to the
hold circles already placed (clockwise when both are equal, e.g. for the first UAV). When that greedy
choice leaves a problem and there are at most `MAX_JOINT_UAVS` UAVs, every combination of sides is
tried and the best kept: fewest circles in the terrain or above the ceiling, then the largest smallest
pairwise distance (measured on the bundled scenarios: the greedy rule puts a hold into the hill south
of plateau_3uav's UAV1, and two holds of crossing_6uav 39 m apart, which the joint choice resolves).

Checks (each problem is a sentence; the caller refuses or, with allow_infeasible, warns): every pair
of hold circles (sampled every 10 m) at least the scenario's early separation D apart in 3D; every
hold circle and run-in G -> S at least min_clearance_m above the terrain and under the ceiling. The
hold may lie outside the planning box (x < 0): nothing but the terrain and the other holds matter there.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from mission.circles import DIRECTIONS, Circle, clearance_problem, min_distance_m, segment_samples_m, tangent_circle
from mission.timing import turn_radius_m
from planner.scenario import Profile, Terrain


@dataclass(frozen=True)
class HoldRequest:
    name: str
    start_m: np.ndarray  # (3,) route start S
    heading: np.ndarray  # (2,) horizontal unit vector of the first leg
    radius_m: float  # intended hold radius R_h
    profile: Profile


@dataclass(frozen=True)
class Hold:
    circle: Circle
    gate_m: tuple[float, float, float]
    run_in_m: float


# The ground station shifts a UAV's phase on its hold with airspeed (flightsim.release) within this
# fraction of the first leg's TAS (and the profile's limits): +-20 % moves the gate passage by half a
# lap within about 2.5 laps.
HOLD_SPEED_BAND = 0.2


def hold_speed_band_tas_mps(first_leg_tas_mps: float, profile: Profile) -> tuple[float, float]:
    """(lowest, highest) TAS the phase lock may command in the hold."""
    v = float(first_leg_tas_mps)
    return max(profile.min_mps, (1 - HOLD_SPEED_BAND) * v), min(profile.max_mps, (1 + HOLD_SPEED_BAND) * v)


def loiter_radius_m(tas_mps: float, max_bank_deg: float, factor: float) -> float:
    """Intended radius of a hold or end loiter: ceil(factor · minimum turn radius), whole metres."""
    return float(math.ceil(factor * float(turn_radius_m(tas_mps, max_bank_deg))))


def first_leg_heading(waypoints_m: np.ndarray) -> np.ndarray:
    d = np.asarray(waypoints_m[1], dtype=float)[:2] - np.asarray(waypoints_m[0], dtype=float)[:2]
    return d / np.linalg.norm(d)


def _hold(req: HoldRequest, run_in_m: float, direction: str) -> Hold:
    gate = np.asarray(req.start_m, dtype=float).copy()
    gate[:2] -= run_in_m * req.heading
    return Hold(tangent_circle(gate, req.heading, req.radius_m, direction), tuple(float(c) for c in gate), run_in_m)


MAX_JOINT_UAVS = 12  # 2^12 side combinations at most


def place_holds(
    requests: list[HoldRequest], run_in_m: float, early_separation_m: float, terrain: Terrain
) -> tuple[list[Hold], list[tuple[list[str], str]]]:
    """Holds in request order and the problems found: (names of the UAVs concerned, sentence)."""
    options = [{d: _hold(req, run_in_m, d) for d in DIRECTIONS} for req in requests]
    pts = [{d: h.circle.samples_m() for d, h in o.items()} for o in options]
    sides: list[str] = []
    for i in range(len(requests)):  # the greedy default rule
        def nearest(d: str, i: int = i) -> float:
            return min((min_distance_m(pts[i][d], pts[j][sides[j]]) for j in range(i)), default=math.inf)

        sides.append(max(DIRECTIONS, key=nearest))  # max keeps the first (cw) on a tie
    problems = _problems(requests, options, pts, sides, early_separation_m, terrain)
    if problems and len(requests) <= MAX_JOINT_UAVS:
        sides = _joint_sides(requests, options, pts, terrain)
        problems = _problems(requests, options, pts, sides, early_separation_m, terrain)
    return [options[i][d] for i, d in enumerate(sides)], problems


def _clearance(req: HoldRequest, hold: Hold, pts: np.ndarray, terrain: Terrain) -> list[str]:
    out = []
    why = clearance_problem(pts, terrain, req.profile)
    if why:
        out.append(f"{req.name}: hold circle: {why}")
    why = clearance_problem(segment_samples_m(np.array(hold.gate_m), req.start_m), terrain, req.profile)
    if why:
        out.append(f"{req.name}: run-in from the gate to the route start: {why}")
    return out


def _joint_sides(
    requests: list[HoldRequest], options: list[dict[str, Hold]], pts: list[dict[str, np.ndarray]], terrain: Terrain
) -> list[str]:
    n = len(requests)
    bad = [{d: bool(_clearance(requests[i], options[i][d], pts[i][d], terrain)) for d in DIRECTIONS}
           for i in range(n)]  # fmt: skip
    dist = {(i, j, a, b): min_distance_m(pts[i][a], pts[j][b])
            for i in range(n) for j in range(i + 1, n) for a in DIRECTIONS for b in DIRECTIONS}  # fmt: skip

    def score(combo: tuple[str, ...]) -> tuple[int, float]:
        n_bad = sum(bad[i][d] for i, d in enumerate(combo))
        closest = min((dist[i, j, combo[i], combo[j]] for i in range(n) for j in range(i + 1, n)), default=math.inf)
        return (-n_bad, closest)

    return list(max(itertools.product(DIRECTIONS, repeat=n), key=score))


def _problems(
    requests: list[HoldRequest],
    options: list[dict[str, Hold]],
    pts: list[dict[str, np.ndarray]],
    sides: list[str],
    early_separation_m: float,
    terrain: Terrain,
) -> list[tuple[list[str], str]]:
    problems: list[tuple[list[str], str]] = []
    for i, req in enumerate(requests):
        problems.extend(([req.name], why) for why in _clearance(req, options[i][sides[i]], pts[i][sides[i]], terrain))
    for i in range(len(requests)):
        for j in range(i + 1, len(requests)):
            dist = min_distance_m(pts[i][sides[i]], pts[j][sides[j]])
            if dist < early_separation_m:
                a, b = requests[i].name, requests[j].name
                problems.append(([a, b], f"hold circles of {a} and {b} come {dist:.0f} m close, less than "
                                 f"cooperation.early_separation_m = {early_separation_m:g} m"))  # fmt: skip
    return problems
