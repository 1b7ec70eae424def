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

Every pair is then checked: horizontally at least d + 50 m apart (circles sampled every 10 m) or
vertically at least d + 50 m apart; otherwise a problem sentence (the caller refuses or warns).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from mission.circles import Circle, clearance_problem, min_distance_m, tangent_circle
from mission.timing import G_MPS2
from planner.scenario import Profile, Terrain

SEPARATION_MARGIN_M = 50.0  # on top of the late separation d
SPREAD_STEP_M = 50.0
MAX_SPREAD_STEPS = 400  # 20 km: beyond that the targets are too crowded to spread
MAX_STACK_LEVELS = 200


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
    pa, pb = a.samples_m(), b.samples_m()
    horizontal = min_distance_m(pa[:, :2], pb[:, :2])
    if horizontal >= sep_m:
        return ""
    return (f"end loiters of {name_a} and {name_b} come {horizontal:.0f} m close horizontally and "
            f"{dz:.0f} m vertically; one of them must be at least late_separation_m + "
            f"{SEPARATION_MARGIN_M:g} = {sep_m:g} m")  # fmt: skip


def _widest_side(req: EndRequest, placed: list[Circle]) -> Circle:
    """The tangent circle (turning right or left out of the last leg) farthest, horizontally, from the
    circles already placed: the stack's vertical spacing is only reached some 20-30 s after the
    arrival, and until then the UAVs, which arrive together, must not turn into each other's circles
    (measured in ArduPlane SITL on plateau_3uav: both turning right, 75 m apart 10 s after arrival)."""
    best, best_d = None, -1.0
    for direction in ("cw", "ccw"):
        c = tangent_circle(req.target_m, req.heading, req.radius_m, direction)
        pts = c.samples_m()[:, :2]
        d = min((min_distance_m(pts, o.samples_m()[:, :2]) for o in placed), default=np.inf)
        if d > best_d + 1e-9:
            best, best_d = c, d
    return best


ENTRY_S = 60.0  # the first minute after the arrival, before a stack's vertical spacing is reached
ENTRY_OFFSETS_S = (-2.0, 0.0, 2.0)  # arrivals a few seconds apart (measured: up to 2 s in ArduPlane)
MAX_DIRECTION_UAVS = 10


def _entry_track_m(req: EndRequest, circle: Circle, step_s: float = 1.0) -> np.ndarray:
    """(n, 3) positions over ENTRY_S + 4 s after the arrival, entering the tangent circle at the target at
    the last leg's speed, at the target's altitude (no credit for the climb or descent to its level)."""
    v = math.sqrt(circle.radius_m * G_MPS2 * math.tan(math.radians(req.profile.max_bank_deg)) / 1.25)
    t = np.arange(-2.0, ENTRY_S + 2.0 + 1e-9, step_s)
    cx, cy = circle.centre_m[0], circle.centre_m[1]
    b0 = math.atan2(req.target_m[0] - cx, req.target_m[1] - cy)
    sign = 1.0 if circle.direction == "cw" else -1.0
    b = b0 + sign * v * t / circle.radius_m
    return np.column_stack([cx + circle.radius_m * np.sin(b), cy + circle.radius_m * np.cos(b),
                            np.full(t.size, float(req.target_m[2]))])


def _entry_distance_m(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest distance between two entry tracks with arrivals ENTRY_OFFSETS_S apart."""
    best = math.inf
    for off in ENTRY_OFFSETS_S:
        k = round(off)
        if k >= 0:
            d = np.linalg.norm(a[k:] - b[: len(b) - k], axis=1)
        else:
            d = np.linalg.norm(a[: len(a) + k] - b[-k:], axis=1)
        best = min(best, float(d.min()))
    return best


def _entry_directions(requests: list[EndRequest], circles: list[Circle]) -> list[Circle]:
    """Each UAV's turning direction into its stacked loiter (same level) chosen so the first minute
    after the common arrival keeps the UAVs apart: the largest smallest distance over all pairs (every
    combination up to MAX_DIRECTION_UAVS UAVs). Measured in ArduPlane SITL: plateau_3uav's UAV1 and UAV3,
    whose targets are 283 m apart, came 83 m apart 6.6 s after arriving."""
    n = len(requests)
    if n < 2 or n > MAX_DIRECTION_UAVS:
        return circles
    options = []
    for req, c in zip(requests, circles, strict=True):
        opts = {}
        for direction in ("cw", "ccw"):
            t = tangent_circle(req.target_m, req.heading, req.radius_m, direction)
            opts[direction] = (Circle((t.centre_m[0], t.centre_m[1], c.centre_m[2]), c.radius_m, direction),
                               _entry_track_m(req, t))
        options.append(opts)
    dist: dict[tuple, float] = {}

    def d(i: int, j: int, a: str, b: str) -> float:
        if (i, j, a, b) not in dist:
            dist[i, j, a, b] = _entry_distance_m(options[i][a][1], options[j][b][1])
        return dist[i, j, a, b]

    current = tuple(c.direction for c in circles)

    def score(combo: tuple[str, ...]) -> tuple[float, int]:
        closest = min(d(i, j, combo[i], combo[j]) for i in range(n) for j in range(i + 1, n))
        return (closest, -sum(a != b for a, b in zip(combo, current, strict=True)))

    best = max(itertools.product(("cw", "ccw"), repeat=n), key=score)
    return [options[i][dirn][0] for i, dirn in enumerate(best)]


def place_end_loiters(
    requests: list[EndRequest], mode: str, stack_m: float, late_separation_m: float, terrain: Terrain
) -> tuple[list[Circle], list[tuple[list[str], str]]]:
    """End-loiter circles in request order and the problems found: (names concerned, sentence)."""
    sep = late_separation_m + SEPARATION_MARGIN_M
    circles: list[Circle] = []
    problems: list[tuple[list[str], str]] = []
    taken: set[int] = set()
    offsets = stack_offsets_m(stack_m, MAX_STACK_LEVELS)
    for req in requests:
        base = _widest_side(req, circles)
        chosen = None
        if mode == "stacked":
            for level, dz in enumerate(offsets):
                if level in taken or (stack_m == 0.0 and level > 0):
                    continue
                c = Circle((base.centre_m[0], base.centre_m[1], base.centre_m[2] + dz), base.radius_m, base.direction)
                if not clearance_problem(c.samples_m(), terrain, req.profile):
                    chosen = c
                    taken.add(level)
                    break
        else:
            for k in range(MAX_SPREAD_STEPS):
                for direction in ("cw", "ccw"):
                    c = tangent_circle(req.target_m, req.heading, req.radius_m, direction, k * SPREAD_STEP_M)
                    pts = c.samples_m()
                    far = all(min_distance_m(pts[:, :2], o.samples_m()[:, :2]) >= sep for o in circles)
                    if far and not clearance_problem(pts, terrain, req.profile):
                        chosen = c
                        break
                if chosen is not None:
                    break
        if chosen is None:
            chosen = base
            why = clearance_problem(base.samples_m(), terrain, req.profile) or "no free place"
            problems.append(([req.name], f"{req.name}: no {mode} end loiter found near the target ({why})"))
        circles.append(chosen)
    if mode == "stacked":
        circles = _entry_directions(requests, circles)
    for i in range(len(circles)):
        for j in range(i + 1, len(circles)):
            why = _pair_problem(circles[i], circles[j], sep, requests[i].name, requests[j].name)
            if why:
                problems.append(([requests[i].name, requests[j].name], why))
    return circles, problems

