"""When ArduPlane counts a NAV_WAYPOINT as complete (ArduPlane commands_logic.cpp `verify_nav_wp`).

Complete when either
- the horizontal distance to the waypoint is within the acceptance distance: the item's param2 if
  > 0, else ArduPlane AP_L1_Control.cpp `turn_distance`: min(WP_RADIUS·eas2tas², L1 distance)
  scaled by min(|turn|, 90°)/90° (turn = the heading change to the next navigation item, 90° when
  there is none, ArduPlane `setup_turn_angle`); or
- the aircraft has passed the finish line: the line through the waypoint perpendicular to
  prev -> waypoint (Location.cpp `past_interval_finish_line`: the along-track proportion >= 1).
"""

from __future__ import annotations

import math


def default_acceptance_m(wp_radius_m: float, eas2tas: float, l1_dist_m: float, turn_deg: float) -> float:
    """ArduPlane's acceptance distance for a waypoint written with param2 = 0."""
    d90 = min(wp_radius_m * eas2tas * eas2tas, l1_dist_m)
    turn = abs(turn_deg)
    return d90 if turn >= 90.0 else d90 * turn / 90.0


def path_proportion(prev_xy: tuple[float, float], wp_xy: tuple[float, float], x: float, y: float) -> float:
    """How far along prev -> wp the aircraft is (1 at the waypoint's perpendicular line)."""
    lx, ly = wp_xy[0] - prev_xy[0], wp_xy[1] - prev_xy[1]
    d2 = lx * lx + ly * ly
    if d2 < 0.001:
        return 1.0  # the two points coincide: ArduPlane counts it as passed
    return ((x - prev_xy[0]) * lx + (y - prev_xy[1]) * ly) / d2


def waypoint_complete(
    prev_xy: tuple[float, float], wp_xy: tuple[float, float], x: float, y: float, acceptance_m: float
) -> str | None:
    """'reached' (within the acceptance distance), 'passed' (past the finish line) or None."""
    if math.hypot(wp_xy[0] - x, wp_xy[1] - y) <= acceptance_m:
        return "reached"
    if path_proportion(prev_xy, wp_xy, x, y) >= 1.0:
        return "passed"
    return None


def turn_deg(prev_xy: tuple[float, float], wp_xy: tuple[float, float], next_xy: tuple[float, float] | None) -> float:
    """Heading change at wp from the leg prev -> wp to wp -> next (90 when there is no next item)."""
    if next_xy is None:
        return 90.0
    c_in = math.atan2(wp_xy[0] - prev_xy[0], wp_xy[1] - prev_xy[1])
    c_out = math.atan2(next_xy[0] - wp_xy[0], next_xy[1] - wp_xy[1])
    return math.degrees((c_out - c_in + math.pi) % (2 * math.pi) - math.pi)
