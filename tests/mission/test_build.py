"""build_mission: the item layout (home, takeoff, hold, release, S, route, end loiter), speed items where
the rounded EAS changes, altitude frames, whole-metre radii, loiter radii scaled by EAS2TAS²."""

from __future__ import annotations

import numpy as np
import pytest

from mission.build import HOLD_SEQ, RELEASE_SEQ, ROUTE_START_SEQ, build_mission
from mission.items import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
)
from mission.route_timing import MIN_ACCEPTANCE_RADIUS_M, route_timing
from planner.world.atmosphere import eas2tas
from tests.mission.plans import GOLDEN_ORIGIN, build_one, golden_world

PATH = np.array([[0.0, 0.0, 300.0], [3000.0, 0.0, 300.0], [6000.0, 500.0, 400.0], [9000.0, 0.0, 500.0],
                 [12000.0, 100.0, 500.0]])  # fmt: skip
BASE = GOLDEN_ORIGIN.base_altitude_msl_m


def test_layout_home_takeoff_hold_release_start_route_loiter() -> None:
    built, hold, end = build_one(PATH, 260.0)
    items = built.mission.items
    cmds = [it.command for it in items]
    assert cmds[:6] == [NAV_WAYPOINT, NAV_TAKEOFF, DO_CHANGE_SPEED, NAV_LOITER_UNLIM, DO_CHANGE_SPEED, NAV_WAYPOINT]
    assert (built.hold_seq, built.release_seq, built.waypoint_seq[0]) == (HOLD_SEQ, RELEASE_SEQ, ROUTE_START_SEQ)
    assert cmds[-1] == NAV_LOITER_UNLIM and built.loiter_seq == len(items) - 1
    assert [it.command for it in items[6:-1] if it.command != DO_CHANGE_SPEED] == [NAV_WAYPOINT] * (len(PATH) - 1)
    takeoff, hold_item, release, start = items[1], items[3], items[4], items[5]
    # Takeoff and hold at S's altitude; S written at the route start with 20 m acceptance.
    assert takeoff.alt_m == pytest.approx(hold_item.alt_m) == pytest.approx(start.alt_m)
    assert takeoff.param1 == 15.0 and start.param2 == 20.0
    assert release.param2 == built.route.eas_mps[0]
    # The hold speed is the first leg's TAS as EAS at the hold altitude.
    hold_tas = items[2].param2 * float(eas2tas(BASE + PATH[0, 2]))
    assert hold_tas == pytest.approx(built.route.tas_mps[0], abs=0.01)
    # Loiter radii: whole metres, flown radius = written * eas2tas^2.
    assert abs(hold_item.param3) == built.hold_radius_written_m
    assert built.hold_radius_written_m * float(eas2tas(BASE + PATH[0, 2])) ** 2 == pytest.approx(
        hold.circle.radius_m, abs=1.0
    )
    assert (hold_item.param3 > 0) == (hold.circle.direction == "cw")
    last = items[-1]
    assert abs(last.param3) * float(eas2tas(BASE + end.centre_m[2])) ** 2 == pytest.approx(end.radius_m, abs=1.0)


def test_speed_items_only_where_the_rounded_eas_changes() -> None:
    terrain, prof = golden_world()
    eas = np.array([40.0, 40.0, 42.5, 42.5])
    route = route_timing(PATH, eas, prof.max_bank_deg, GOLDEN_ORIGIN, 0.0)
    _, hold, end = build_one(PATH, 260.0)
    m = build_mission(GOLDEN_ORIGIN, terrain, route, hold.circle, 39.5, end).mission
    cmds = [(it.command, it.param2) for it in m.items[ROUTE_START_SEQ + 1 : -1]]
    # The release item put 40 in force: none before wp 1 or 2, one before wp 3 (new EAS), none before wp 4.
    assert [c for c, _ in cmds] == [NAV_WAYPOINT, NAV_WAYPOINT, DO_CHANGE_SPEED, NAV_WAYPOINT, NAV_WAYPOINT]
    assert cmds[2][1] == 42.5 and m.items[RELEASE_SEQ].param2 == 40.0 and m.items[2].param2 == 39.5


def test_amsl_and_relative_frames_agree() -> None:
    rel = build_one(PATH, 260.0, "relative")[0].mission
    amsl = build_one(PATH, 260.0, "amsl")[0].mission
    assert rel.home_alt_amsl_m == amsl.home_alt_amsl_m == 4050.0
    for r, a in zip(rel.items[1:], amsl.items[1:], strict=True):
        if r.command == DO_CHANGE_SPEED:
            assert r == a
            continue
        assert a.frame == FRAME_GLOBAL
        assert a.alt_m == pytest.approx(r.alt_m + rel.home_alt_amsl_m, abs=1e-6)
        assert (a.lat_deg, a.lon_deg, a.param2, a.param3) == (r.lat_deg, r.lon_deg, r.param2, r.param3)


def test_acceptance_radii_are_whole_metres_at_or_under_the_fly_by() -> None:
    built = build_one(PATH, 260.0)[0]
    radii = built.acceptance_m[1:-1]
    fly_by = built.route.path.fly_by_switch_m[1:-1]
    for r, d in zip(radii, fly_by, strict=True):
        assert r == float(int(r)) and r == min(max(np.floor(d), MIN_ACCEPTANCE_RADIUS_M), 255.0)
    assert built.acceptance_m[-1] == MIN_ACCEPTANCE_RADIUS_M
    # The timing switches at the written radius (at most 1 m after the fly-by point).
    switch = built.route.path.switch_m[1:-1]
    assert np.all(switch <= np.maximum(radii, fly_by) + 1e-9) and np.all(fly_by - switch < 1.0 + 1e-9)
    written = [it.param2 for it in built.mission.items if it.command == NAV_WAYPOINT][2:]
    assert tuple(written) == built.acceptance_m[1:]
