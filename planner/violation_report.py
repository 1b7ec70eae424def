"""Why a path is infeasible, in the user's units: per violated constraint of eq 1-5, 9 and the terrain
clearance, one sentence naming the UAV, where on the path, the amount in degrees or metres, the limit
and the scenario key that sets it (plan.json `reasons`, the CLI's infeasibility report).

The amounts are measured on the path itself, not read from the penalty terms: the terrain shortfall is
the largest (floor - altitude) over samples every TERRAIN_STEP_M along the legs, against the same
conservative floor the planner checks (planner.problem.PathProblem.floor_m); the climb and the dive are
reported separately. Waypoints are numbered from 0 (the start); leg k joins waypoints k-1 and k.
"""

from __future__ import annotations

import numpy as np

from planner.problem import PathProblem

TERRAIN_STEP_M = 25.0


def describe_violations(
    problem: PathProblem, wp: np.ndarray, name: str, violations: dict[str, np.ndarray] | None = None
) -> list[str]:
    """The sentences for path `wp`; `violations`: its PathProblem.violations, if already evaluated."""
    p = problem.profile
    wp = np.asarray(wp, dtype=float)
    v = {k: float(x) for k, x in (problem.violations(wp) if violations is None else violations).items()}
    leg, leg_len, horiz = problem.legs(wp)
    out: list[str] = []
    if v["length_m"] > 0:
        out.append(
            f"{name}: the path is {leg_len.sum() / 1000:.2f} km long; allowed {p.max_length_m / 1000:g} km "
            f"(profile {p.name}: max_length_m)"
        )
    if v["min_leg_m"] > 0:
        k = int(np.argmin(leg_len))
        out.append(
            f"{name}: leg {k + 1} is {leg_len[k]:.0f} m long; allowed at least {p.min_leg_m:g} m "
            f"(profile {p.name}: min_leg_m)"
        )
    if v["turn_rad"] > 0:
        a0, a1 = leg[:-1, :2], leg[1:, :2]
        cos = np.einsum("ij,ij->i", a0, a1) / np.maximum(horiz[:-1] * horiz[1:], 1e-9)
        turn = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        k = int(np.argmax(turn))
        out.append(
            f"{name}: it turns {turn[k]:.0f} deg at waypoint {k + 1}{_more(turn > p.max_turn_deg, 'turn')}; "
            f"allowed {p.max_turn_deg:g} deg (profile {p.name}: max_turn_deg)"
        )
    if v["climb_rad"] > 0:
        gamma = np.degrees(np.arctan2(leg[:, 2], horiz))
        k = int(np.argmax(gamma - p.max_climb_deg))
        if gamma[k] > p.max_climb_deg:
            more = _more(gamma > p.max_climb_deg, "leg")
            out.append(
                f"{name}: leg {k + 1} climbs at {_deg(gamma[k], p.max_climb_deg)} deg{more}; "
                f"allowed {p.max_climb_deg:g} deg (profile {p.name}: max_climb_deg)"
            )
        k = int(np.argmax(-gamma - p.max_dive_deg))
        if -gamma[k] > p.max_dive_deg:
            more = _more(-gamma > p.max_dive_deg, "leg")
            out.append(
                f"{name}: leg {k + 1} descends at {_deg(-gamma[k], p.max_dive_deg)} deg{more}; "
                f"allowed {p.max_dive_deg:g} deg (profile {p.name}: max_dive_deg)"
            )
    if v["ceiling_m"] > 0:
        k = int(np.argmax(wp[:, 2]))
        out.append(
            f"{name}: waypoint {k} is at {wp[k, 2]:.0f} m above the base altitude; the ceiling is "
            f"{p.ceiling_m:g} m (profile {p.name}: ceiling_m)"
        )
    if v["bounds_m"] > 0:
        sp = problem.space
        outside = (wp[:, 0] < 0) | (wp[:, 0] > sp.x_max_m) | (wp[:, 1] < 0) | (wp[:, 1] > sp.y_max_m) | (wp[:, 2] < 0)
        k = int(np.flatnonzero(outside)[0]) if outside.any() else 0
        out.append(
            f"{name}: waypoint {k} ({wp[k, 0]:.0f}, {wp[k, 1]:.0f}, {wp[k, 2]:.0f}) m lies outside the "
            f"flight space (x 0-{sp.x_max_m:g} m, y 0-{sp.y_max_m:g} m, z >= 0; [space])"
        )
    if v["terrain_m"] > 0:
        out.extend(_terrain(problem, wp, leg_len, name))
    if v["wind_zone_m"] > 0:
        dist = problem.zone_distances_m(wp)  # (n_leg, n_zone)
        short = problem.zone_keepout_m[None, :] - dist
        k, j = np.unravel_index(int(np.argmax(short)), short.shape)
        out.append(
            f"{name}: leg {k + 1} passes {dist[k, j]:.0f} m from the centre of wind zone {j + 1}; it must "
            f"keep {problem.zone_keepout_m[j]:.0f} m away (the zone's radius_m + margins.wind_zone_m)"
        )
    return out


def _deg(x: float, limit: float) -> str:
    """One decimal, or two where one would round onto the limit (6.04 against 6 shows 6.04)."""
    return f"{x:.1f}" if round(x, 1) > limit else f"{x:.2f}"


def _more(over: np.ndarray, what: str) -> str:
    """' (the worst of 3 turns over the limit)' where more than one is over, else ''."""
    n = int(np.count_nonzero(over))
    return f" (the worst of {n} {what}s over the limit)" if n > 1 else ""


def _terrain(problem: PathProblem, wp: np.ndarray, leg_len: np.ndarray, name: str) -> list[str]:
    p = problem.profile
    worst, at, leg_k, floor_at = 0.0, (0.0, 0.0), 0, 0.0
    for k in range(len(wp) - 1):
        n = max(2, int(np.ceil(leg_len[k] / TERRAIN_STEP_M)) + 1)
        s = np.linspace(0.0, 1.0, n)[:, None]
        pts = wp[k] + s * (wp[k + 1] - wp[k])
        floor = problem.floor_m(pts[:, 0], pts[:, 1])
        short = floor - pts[:, 2]
        i = int(np.argmax(short))
        if short[i] > worst:
            worst, at, leg_k, floor_at = float(short[i]), (float(pts[i, 0]), float(pts[i, 1])), k, float(floor[i])
    if worst <= 0:  # the penalty's own samples saw a shortfall the 25 m samples missed: say so plainly
        return [
            f"{name}: the path comes closer to the terrain than min_clearance_m = {p.min_clearance_m:g} m "
            f"(profile {p.name})"
        ]
    out = [
        f"{name}: leg {leg_k + 1} flies {worst:.0f} m lower than it must at ({at[0]:.0f}, {at[1]:.0f}) m: "
        f"the terrain there needs {floor_at:.0f} m ({p.min_clearance_m:g} m of clearance, profile {p.name}: "
        "min_clearance_m)"
    ]
    target_floor = float(problem.floor_m(wp[-1:, 0], wp[-1:, 1])[0])
    if target_floor > p.ceiling_m:
        out.append(
            f"{name}: its target is unreachable under the ceiling: clearing the terrain there needs "
            f"{target_floor:.0f} m, the ceiling is {p.ceiling_m:g} m; raise ceiling_m, lower "
            "min_clearance_m or move the target"
        )
    elif floor_at > p.ceiling_m:
        out.append(
            f"{name}: the terrain at ({at[0]:.0f}, {at[1]:.0f}) m needs {floor_at:.0f} m, above the ceiling "
            f"{p.ceiling_m:g} m: the path must go round it"
        )
    return out
