"""build_mission: speed items where the leg speed changes, altitude frames, radii."""

from __future__ import annotations

import numpy as np
import pytest

from mission.build import MIN_ACCEPTANCE_RADIUS_M, build_mission
from mission.items import DO_CHANGE_SPEED, FRAME_GLOBAL, NAV_WAYPOINT
from tests.mission.plans import GOLDEN_ORIGIN, golden_world

PATH = np.array([[0.0, 0.0, 300.0], [3000.0, 0.0, 300.0], [6000.0, 500.0, 400.0], [9000.0, 0.0, 500.0],
                 [12000.0, 100.0, 500.0]])  # fmt: skip


def test_speed_items_only_where_the_leg_speed_changes() -> None:
    terrain, prof = golden_world()
    speeds = np.array([45.0, 45.0, 52.5, 52.5])
    m = build_mission(GOLDEN_ORIGIN, terrain, prof, PATH, speeds).mission
    cmds = [(it.command, it.param2) for it in m.items[2:-1]]
    # DO before wp 1 (first), none before wp 2 (same speed), DO before wp 3 (new speed), none before wp 4.
    assert [c for c, _ in cmds] == [DO_CHANGE_SPEED, NAV_WAYPOINT, NAV_WAYPOINT, DO_CHANGE_SPEED, NAV_WAYPOINT,
                                    NAV_WAYPOINT]  # fmt: skip
    assert cmds[0][1] == 45.0 and cmds[3][1] == 52.5


def test_amsl_and_relative_frames_agree() -> None:
    terrain, prof = golden_world()
    rel = build_mission(GOLDEN_ORIGIN, terrain, prof, PATH, np.full(4, 50.0), "relative").mission
    amsl = build_mission(GOLDEN_ORIGIN, terrain, prof, PATH, np.full(4, 50.0), "amsl").mission
    assert rel.home_alt_amsl_m == amsl.home_alt_amsl_m == 4050.0
    for r, a in zip(rel.items[1:], amsl.items[1:], strict=True):
        if r.command == DO_CHANGE_SPEED:
            assert r == a
            continue
        assert a.frame == FRAME_GLOBAL
        assert a.alt_m == pytest.approx(r.alt_m + rel.home_alt_amsl_m, abs=1e-6)
        assert (a.lat_deg, a.lon_deg, a.param2) == (r.lat_deg, r.lon_deg, r.param2)


def test_acceptance_radii_follow_the_turn_and_stay_in_range() -> None:
    terrain, prof = golden_world()
    built = build_mission(GOLDEN_ORIGIN, terrain, prof, PATH, np.full(4, 50.0))
    radii = built.acceptance_m[1:-1]
    fly_by = built.path.fly_by_switch_m[1:-1]
    for r, d in zip(radii, fly_by, strict=True):
        assert r == pytest.approx(min(max(d, MIN_ACCEPTANCE_RADIUS_M), 255.0), abs=1e-6)
    assert built.acceptance_m[-1] == MIN_ACCEPTANCE_RADIUS_M
