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

from dataclasses import dataclass

import numpy as np

from mission.circles import Circle, clearance_problem, min_distance_m, tangent_circle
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
    for i in range(len(circles)):
        for j in range(i + 1, len(circles)):
            why = _pair_problem(circles[i], circles[j], sep, requests[i].name, requests[j].name)
            if why:
                problems.append(([requests[i].name, requests[j].name], why))
    return circles, problems

