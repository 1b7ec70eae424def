"""The hold: gate on the circle, tangent along the first leg, circling direction, side choice, checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mission.circles import right_of
from mission.hold import (
    HOLD_ALTITUDE_MARGIN_M,
    HoldRequest,
    climb_out_gap_m,
    first_leg_heading,
    loiter_radius_m,
    place_holds,
)
from mission.timing import turn_radius_m
from tests.mission.plans import golden_world

TERRAIN, PROFILE = golden_world()  # flat ground at 50 m, ceiling 1200 m, clearance 50 m


def _req(name: str, start, heading_deg: float, radius_m: float = 552.0) -> HoldRequest:
    a = math.radians(heading_deg)
    return HoldRequest(name, np.array(start, dtype=float), np.array([math.sin(a), math.cos(a)]), radius_m, PROFILE)


def test_radius_is_the_factor_times_the_turn_radius_rounded_up() -> None:
    r = float(turn_radius_m(50.0, 30.0))
    assert loiter_radius_m(50.0, 30.0, 1.25) == math.ceil(1.25 * r) == 552.0


def test_in_wind_the_circle_is_sized_for_the_ground_speed_on_its_downwind_side() -> None:
    """A ground-fixed circle at TAS V in a wind w is flown at V + w downwind: the bank there is what
    limits it (crosswind_75km's holds, 60 m/s band top in 12 m/s: 1008 m instead of 700 m)."""
    assert loiter_radius_m(60.0, 30.0, 1.1, 12.0) == math.ceil(1.1 * float(turn_radius_m(72.0, 30.0))) == 1008.0
    assert loiter_radius_m(60.0, 30.0, 1.1, 0.0) == loiter_radius_m(60.0, 30.0, 1.1) == 700.0
    # the downwind bank of the sized circle stays within the limit by the factor's margin
    r = loiter_radius_m(60.0, 30.0, 1.1, 12.0)
    assert math.degrees(math.atan(72.0**2 / (9.80665 * r))) < 30.0


@pytest.mark.parametrize("heading_deg", [0.0, 37.0, 135.0, 260.0])
def test_gate_lies_on_the_circle_and_the_circling_direction_passes_it_along_u(heading_deg) -> None:
    req = _req("A", [1000.0, 2000.0, 300.0], heading_deg)
    (hold,), problems = place_holds([req], 1500.0, 500.0, TERRAIN)
    assert problems == []
    u = req.heading
    g = np.array(hold.gate_m)
    assert g == pytest.approx(req.start_m - 1500.0 * np.array([u[0], u[1], 0.0]))
    c = np.array(hold.circle.centre_m)
    rel = g[:2] - c[:2]
    assert np.linalg.norm(rel) == pytest.approx(hold.circle.radius_m)
    assert c[2] == g[2] == 300.0
    # Velocity of a circling aircraft at G: clockwise (rel_y, -rel_x), counter-clockwise the opposite.
    tangent = np.array([rel[1], -rel[0]]) if hold.circle.direction == "cw" else np.array([-rel[1], rel[0]])
    assert tangent / np.linalg.norm(tangent) == pytest.approx(u, abs=1e-12)
    # Default (no other hold): clockwise, centre to the right of u.
    assert hold.circle.direction == "cw"
    assert c[:2] == pytest.approx(g[:2] + hold.circle.radius_m * right_of(u))


def test_the_second_uav_takes_the_side_away_from_the_first() -> None:
    # Two UAVs 2.5 km apart, both heading north: B's clockwise hold would lie towards A's.
    a, b = _req("A", [2500.0, 0.0, 300.0], 0.0), _req("B", [0.0, 0.0, 300.0], 0.0)
    holds, problems = place_holds([a, b], 1500.0, 500.0, TERRAIN)
    assert problems == []
    assert [h.circle.direction for h in holds] == ["cw", "ccw"]
    assert holds[1].circle.centre_m[0] < 0.0  # mirrored to the west, outside the box: allowed


def test_hold_circles_too_close_are_a_problem() -> None:
    # Seven parallel starts 100 m apart: more UAVs than the six (side, run-in) places, so two of them
    # share one and their circles come 100 m apart.
    reqs = [_req(f"U{k}", [100.0 * k, 0.0, 300.0], 0.0) for k in range(7)]
    _, problems = place_holds(reqs, 1500.0, 500.0, TERRAIN)
    assert any("hold circles and run-ins of" in why and "early_separation_m = 500" in why for _, why in problems)


def test_a_hold_too_close_to_its_neighbour_moves_back_along_its_first_leg() -> None:
    # Three parallel starts 1.2 km apart: the outer two hold outwards, the middle one's circle (about
    # 1.3 km across) fits on neither side next to them, so it holds further back.
    reqs = [_req(n, [x, 0.0, 300.0], 0.0) for n, x in (("A", 0.0), ("B", 1200.0), ("C", 2400.0))]
    holds, problems = place_holds(reqs, 1500.0, 500.0, TERRAIN)
    assert problems == []
    assert sorted(h.run_in_m for h in holds) == [1500.0, 1500.0, 3000.0]
    assert holds[1].run_in_m == 3000.0


def test_hold_below_the_terrain_clearance_or_above_the_ceiling_is_a_problem() -> None:
    low = _req("A", [0.0, 0.0, 80.0], 90.0)  # ground 50 m + 50 m clearance > 80 m
    (hold,), problems = place_holds([low], 1500.0, 500.0, TERRAIN)
    # the hold is raised to keep the clearance on the way to it and around it; the run-in still ends at
    # S, which is too low
    assert hold.circle.centre_m[2] == pytest.approx(100.0 + HOLD_ALTITUDE_MARGIN_M, abs=1.0)
    assert hold.gate_m[2] == hold.circle.centre_m[2]
    assert [names for names, _ in problems] == [["A"]]
    assert "run-in" in problems[0][1]
    high = _req("A", [0.0, 0.0, 1300.0], 90.0)
    _, problems = place_holds([high], 1500.0, 500.0, TERRAIN)
    assert problems and "above the ceiling" in problems[0][1]


def test_first_leg_heading() -> None:
    assert first_leg_heading(np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 10.0]])) == pytest.approx([0.6, 0.8])


def _climb_out_vs_ring_m(start, own, other) -> float:
    """Sampled, independently of climb_out_gap_m: S to the own ring along the line to its centre, against
    points of the other ring."""
    a, c = np.asarray(start[:2], float), np.asarray(own.centre_m[:2], float)
    end = c - (c - a) * own.radius_m / np.linalg.norm(c - a)
    line = a + np.linspace(0.0, 1.0, 2001)[:, None] * (end - a)
    th = np.linspace(0.0, 2 * np.pi, 3601)
    ring = np.asarray(other.centre_m[:2]) + other.radius_m * np.c_[np.cos(th), np.sin(th)]
    return float(np.min(np.linalg.norm(line[:, None, :] - ring[None, :, :], axis=2)))


def test_climb_out_gap_is_zero_across_a_ring_and_the_distance_outside_or_inside_it() -> None:
    from mission.circles import Circle

    own = Circle((-2000.0, 0.0, 300.0), 500.0, "cw")
    assert climb_out_gap_m(np.array([0.0, 0.0, 300.0]), own, Circle((-1000.0, 0.0, 300.0), 300.0, "cw")) == 0.0
    assert climb_out_gap_m(
        np.array([0.0, 0.0, 300.0]), own, Circle((-1000.0, 900.0, 300.0), 300.0, "cw")
    ) == pytest.approx(600.0)
    # a line wholly inside a big ring: its distance to the ring
    big = Circle((-750.0, 0.0, 300.0), 2000.0, "cw")
    assert climb_out_gap_m(np.array([0.0, 0.0, 300.0]), own, big) == pytest.approx(2000.0 - 750.0)


def test_holds_keep_the_separation_margin_over_d() -> None:
    """Holds are placed D + margins.separation_m apart, as the planned routes are: ArduPlane flies a
    hold circle wide of the planned one (crossing_6uav: holds 554 m apart as planned came 462 m apart
    in SITL, D = 500 m). Two UAVs heading north 1624 m apart: side by side, their circles are 520 m
    apart, enough for D alone but not for D + 50 m, so one of them holds further back."""
    from mission.circles import circle_distance_m

    a, b = _req("A", [0.0, 0.0, 300.0], 0.0), _req("B", [1624.0, 0.0, 300.0], 0.0)
    holds, problems = place_holds([a, b], 1500.0, 500.0, TERRAIN)
    assert problems == [] and [h.run_in_m for h in holds] == [1500.0, 1500.0]
    assert circle_distance_m(holds[0].circle, holds[1].circle) == pytest.approx(520.0, abs=1.0)
    holds, problems = place_holds([a, b], 1500.0, 500.0, TERRAIN, margin_m=50.0)
    assert problems == []
    assert sorted(h.run_in_m for h in holds) != [1500.0, 1500.0]
    assert circle_distance_m(holds[0].circle, holds[1].circle) >= 550.0


def test_a_hold_pair_short_of_the_margin_names_it() -> None:
    reqs = [_req(f"U{k}", [100.0 * k, 0.0, 300.0], 0.0) for k in range(7)]
    _, problems = place_holds(reqs, 1500.0, 500.0, TERRAIN, margin_m=50.0)
    assert any("early_separation_m + margins.separation_m = 500 + 50 m" in why for _, why in problems)


def test_the_climb_out_is_handed_over_on_the_far_side_of_a_circle_it_ends_inside() -> None:
    from mission.circles import Circle
    from mission.hold import Hold, climb_out_end_m

    req = _req("A", [0.0, 0.0, 300.0], 0.0)  # flat ground at 50 m: a 250 m climb, 1286 m at 11 deg
    inside = Hold(Circle((-1000.0, 0.0, 300.0), 700.0, "cw"), (0.0, 0.0, 300.0), 1500.0)
    end = climb_out_end_m(req, inside, TERRAIN, 11.0)
    assert end == pytest.approx([-1700.0, 0.0])  # ends 1286 m out, inside the circle: out on its far side
    beyond = Hold(Circle((-400.0, 0.0, 300.0), 200.0, "cw"), (0.0, 0.0, 300.0), 1500.0)
    assert climb_out_end_m(req, beyond, TERRAIN, 11.0)[0] == pytest.approx(-250.0 / math.tan(math.radians(11.0)))
    short = Hold(Circle((-3000.0, 0.0, 300.0), 700.0, "cw"), (0.0, 0.0, 300.0), 1500.0)
    assert climb_out_end_m(req, short, TERRAIN, 11.0) == pytest.approx([-2300.0, 0.0])  # at least to the ring


def test_an_entry_counts_only_against_uavs_launched_before_and_levels_separate() -> None:
    from mission.circles import Circle
    from mission.hold import Hold, climb_out_end_m
    from mission.hold_gaps import entry_gap_m, separation_equivalent_m

    a = _req("A", [0.0, 0.0, 300.0], 0.0)
    own = Hold(Circle((-1000.0, 0.0, 300.0), 700.0, "cw"), (0.0, 0.0, 300.0), 1500.0)
    end = climb_out_end_m(a, own, TERRAIN, 11.0)  # (-1700, 0): its swing reaches 700 m round it

    def gap(other: Hold, later: bool) -> float:
        c = other.circle
        return float(entry_gap_m(a.start_m[:2], end, 300.0, c.centre_m, c.radius_m, later, 550.0, 150.0, 700.0)[0])

    other = Hold(Circle((-1700.0, 1200.0, 300.0), 400.0, "ccw"), (0.0, 0.0, 300.0), 1500.0)  # 1200 m north
    assert gap(other, True) == pytest.approx(100.0)  # 1200-400-700
    assert gap(other, False) == math.inf  # B launches after A
    above = Hold(Circle((-1700.0, 1200.0, 450.0), 400.0, "ccw"), (0.0, 0.0, 450.0), 1500.0)
    assert gap(above, True) == math.inf  # a level up: never reached
    below = Hold(Circle((-800.0, 0.0, 150.0), 300.0, "ccw"), (0.0, 0.0, 150.0), 1500.0)
    assert gap(below, True) == 0.0  # a level down: the climb-out (0 -> -1700 m) crosses its ring
    assert separation_equivalent_m(0.0, 150.0, 550.0, 150.0) == pytest.approx(550.0)  # a level apart
    assert separation_equivalent_m(0.0, 149.0, 550.0, 150.0) < 550.0
    assert separation_equivalent_m(600.0, 0.0, 550.0, 150.0) == pytest.approx(600.0)


def test_no_room_at_one_altitude_stacks_a_hold_a_level_up_with_a_run_in_it_can_descend() -> None:
    from mission.hold import Stacking

    # Five parallel starts 600 m apart, all heading north: at one altitude one pair stays close.
    reqs = [_req(f"U{k}", [600.0 * k, 0.0, 300.0], 0.0) for k in range(5)]
    _, problems = place_holds(reqs, 1500.0, 500.0, TERRAIN, 50.0, Stacking(swing_m=700.0, climb_deg=11.0))
    assert len(problems) == 1
    stack = Stacking(levels=3, swing_m=700.0, climb_deg=11.0)
    holds, problems = place_holds(reqs, 1500.0, 500.0, TERRAIN, 50.0, stack)
    assert problems == []
    z = sorted(h.circle.centre_m[2] for h in holds)
    assert z[-1] - z[0] >= 150.0
    for h in holds:  # a raised hold's run-in descends to S no steeper than 6 deg
        assert h.gate_m[2] - 300.0 <= h.run_in_m * math.tan(math.radians(6.0)) + 1e-6


def test_a_launch_area_keeps_every_start_phase_inside_and_names_the_phase_that_leaves_it() -> None:
    """Issue 29 item 1: with the flight space and a launch area as `Stacking.areas`, the placement takes an
    option inside them; where none fits, the problem names the phase and how far it reaches out."""
    from mission.hold import Stacking, outside_m

    space = (0.0, 20_000.0, 0.0, 20_000.0)
    req = _req("A", [0.0, 5000.0, 300.0], 90.0)  # heading east from the west edge: the hold lies at x < 0
    (free,), problems = place_holds([req], 1500.0, 500.0, TERRAIN)
    assert problems == [] and free.circle.centre_m[0] < 0.0
    behind = (-4000.0, 0.0, 2000.0, 8000.0)  # a launch area behind the start
    st = Stacking(areas=(space, behind), swing_m=700.0, climb_deg=11.0)
    (held,), problems = place_holds([req], 1500.0, 500.0, TERRAIN, stacking=st)
    assert problems == []
    assert outside_m(held.circle.samples_m()[:, :2], st.areas) == 0.0
    tight = Stacking(areas=(space, (-500.0, 0.0, 4500.0, 5500.0)), swing_m=700.0, climb_deg=11.0)
    _, problems = place_holds([req], 1500.0, 500.0, TERRAIN, stacking=tight)
    text = [why for _names, why in problems]
    where = "outside the flight space and the launch area (x in [0, 20000], y in [0, 20000] or x in [-500, 0], y in "
    assert any(w.startswith("A: hold circle: reaches ") and where in w for w in text), text
    assert any(w.startswith("A: takeoff and climb-out, swing onto the hold: reaches ") for w in text), text


def test_outside_m_is_the_farthest_point_from_the_nearest_box() -> None:
    from mission.hold import outside_m

    boxes = ((0.0, 10.0, 0.0, 10.0), (20.0, 30.0, 0.0, 10.0))
    assert outside_m(np.array([[5.0, 5.0], [25.0, 5.0]]), boxes) == 0.0
    assert outside_m(np.array([[15.0, 5.0]]), boxes) == 5.0
    assert outside_m(np.array([[-3.0, -4.0], [5.0, 5.0]]), boxes) == 5.0


@pytest.mark.parametrize(("uavs", "side_m", "spread_m"), [(12, 20000.0, 20000.0), (60, 120000.0, 4000.0)])
def test_neighbours_are_the_uavs_some_pair_of_options_brings_within_reach(uavs, side_m, spread_m) -> None:
    """Against every pair of options compared; the second case spreads 60 UAVs' options round their own
    points 120 km apart, where most UAVs are left out by the disk round all their options."""
    from mission.hold import _neighbours

    rng = np.random.default_rng(3)
    keys = [("cw", 1, 0), ("ccw", 1, 0), ("cw", 2, 1)]
    reach = []
    for _ in range(uavs):
        at = rng.uniform(0, side_m, (2, 1))
        xy = np.clip(at + rng.uniform(-0.5, 0.5, (2, 3)) * spread_m, 0.0, side_m)
        reach.append({k: ((float(x), float(y)), float(r))
                      for k, x, y, r in zip(keys, *xy, rng.uniform(300, 3000, 3), strict=True)})  # fmt: skip
    near, tables = _neighbours(reach, 550.0)
    assert sum(map(len, near[0].values())) < 3 * (uavs - 1)  # some are left out
    for i, opts in enumerate(reach):
        for k, (ci, ri) in opts.items():
            want = [
                j
                for j in range(len(reach))
                if j != i and any(math.dist(ci, cj) - ri - rj < 550.0 for cj, rj in reach[j].values())
            ]
            assert near[i][k] == want
            assert np.flatnonzero(tables[i][list(opts).index(k)]).tolist() == want


def test_the_options_blocked_in_one_terrain_call_are_the_ones_the_clearance_sentences_name() -> None:
    """The hold search's batched check (`_blocked`) against `_clearance` option by option, over the paper's
    hills and wind zones, with a ceiling, a launch area, and holds beyond a raster's window: every way an
    option is blocked occurs, and the two agree on each of them."""
    import dataclasses

    from mission.hold import RUN_IN_MULTIPLES, Stacking, _blocked, _clearance, _hold
    from planner.world.scenario import ScenarioError
    from tests.mission.plans import paper

    s = paper()
    prof = dataclasses.replace(PROFILE, ceiling_m=900.0, min_clearance_m=60.0)
    zones = s.wind_zones
    assert zones
    space = (0.0, s.space.x_max_m, 0.0, s.space.y_max_m)
    rng = np.random.default_rng(5)
    seen = {"clear": 0, "blocked": 0}
    for trial in range(60):
        start = [rng.uniform(0.0, s.space.x_max_m), rng.uniform(0.0, s.space.y_max_m), rng.uniform(150.0, 950.0)]
        req = _req("A", start, rng.uniform(0.0, 360.0), rng.uniform(300.0, 900.0))
        req = dataclasses.replace(req, profile=prof)
        st = Stacking(
            swing_m=float(rng.choice([0.0, 700.0])),
            zones=zones,
            zone_margin_m=float(rng.uniform(0.0, 300.0)),
            areas=(space, (-6000.0, 0.0, 0.0, s.space.y_max_m)) if trial % 3 == 0 else (),
            climb_deg=11.0,
        )
        keys = [(m, d, lv) for m in RUN_IN_MULTIPLES for d in ("cw", "ccw") for lv in (0, 1)]
        holds = [_hold(req, 1500.0 * m, d, lv * 150.0) for m, d, lv in keys]
        want = [bool(_clearance(req, h, h.circle.samples_m(), s.terrain, st)) for h in holds]
        assert _blocked(req, holds, s.terrain, st) == want
        seen["clear"] += want.count(False)
        seen["blocked"] += want.count(True)
    assert min(seen.values()) > 100, seen

    class Window:  # a raster whose window ends at x = 0: the holds behind x = 0 are outside the terrain data
        def height_m(self, x_m, y_m):
            x = np.asarray(x_m, dtype=float)
            if (x < 0.0).any():
                raise ScenarioError("outside the raster")
            return np.full(x.shape, 100.0)

    raster = dataclasses.replace(s.terrain, dem=Window(), z0_m=0.0, peaks=())
    req = dataclasses.replace(_req("A", [2500.0, 5000.0, 400.0], 90.0), profile=prof)
    holds = [_hold(req, 1500.0 * m, d) for m in RUN_IN_MULTIPLES for d in ("cw", "ccw")]
    want = [bool(_clearance(req, h, h.circle.samples_m(), raster, Stacking())) for h in holds]
    assert True in want and False in want
    assert _blocked(req, holds, raster, Stacking()) == want


def _final_track_one_by_one_m(req: HoldRequest, hold, step_s: float = 1.0) -> np.ndarray:
    """hold._final_track_m as it was before the batched version (one option, boolean indexing)."""
    from mission.hold import FINAL_S

    t = np.arange(-FINAL_S, 0.0 + 1e-9, step_s)
    back_m = -t * req.speed_mps
    u, s = np.asarray(req.heading, dtype=float), np.asarray(req.start_m, dtype=float)
    out = np.empty((t.size, 3))
    on_run = back_m <= hold.run_in_m
    out[on_run, :2] = s[:2] - back_m[on_run, None] * u
    c = hold.circle
    g_bearing = math.atan2(hold.gate_m[0] - c.centre_m[0], hold.gate_m[1] - c.centre_m[1])
    sign = 1.0 if c.direction == "cw" else -1.0
    b = g_bearing - sign * (back_m[~on_run] - hold.run_in_m) / c.radius_m
    out[~on_run, 0] = c.centre_m[0] + c.radius_m * np.sin(b)
    out[~on_run, 1] = c.centre_m[1] + c.radius_m * np.cos(b)
    out[~on_run, 2] = c.centre_m[2]
    out[on_run, 2] = s[2] + (hold.gate_m[2] - s[2]) * back_m[on_run] / max(hold.run_in_m, 1e-9)
    return out


def _climb_out_end_one_by_one_m(req: HoldRequest, hold, ground_m: float, climb_deg: float) -> np.ndarray:
    """hold.climb_out_end_m as it was before the batched version."""
    a = np.asarray(req.start_m, dtype=float)[:2]
    c = np.asarray(hold.circle.centre_m, dtype=float)[:2]
    r = hold.circle.radius_m
    run = float(np.linalg.norm(c - a))
    if run < 1e-9:
        return a
    climb = max(hold.circle.centre_m[2] - ground_m, 0.0) / math.tan(math.radians(climb_deg))
    along = max(climb, run - r if run > r else 0.0)
    if abs(along - run) < r and climb_deg < 90.0:
        along = run + r
    return a + (c - a) * (along / run)


def _reach_one_by_one_m(req: HoldRequest, hold, end_m: np.ndarray, track_m: np.ndarray, swing_m: float):
    """hold._reach_m (one option) as it was before the batched version."""
    c = np.asarray(hold.circle.centre_m[:2], dtype=float)
    pts = np.vstack([track_m[:, :2], np.asarray(req.start_m, dtype=float)[None, :2], end_m[None, :]])
    r = max(
        hold.circle.radius_m, float(np.max(np.linalg.norm(pts - c, axis=1))), float(np.linalg.norm(end_m - c)) + swing_m
    )
    return (float(c[0]), float(c[1])), r


def test_the_options_final_tracks_climb_outs_and_reach_in_one_pass_are_the_one_by_one_values_bit_for_bit() -> None:
    """place_holds works out every option's final track, climb-out end and reach disk in one array pass per
    UAV: the same bits as the formulas option by option (both directions, raised levels, run-ins shorter and
    longer than FINAL_S of flight, climb-outs that end inside, on or beyond the circle, a centre over the
    launch site)."""
    import dataclasses

    from mission.circles import Circle
    from mission.hold import (
        Hold,
        _final_track_m,
        _final_tracks_m,
        _hold,
        _reaches_m,
        climb_out_end_m,
        climb_out_ends_m,
        launch_ground_m,
    )

    rng = np.random.default_rng(11)
    on_run = far_side = 0
    for _ in range(12):
        start = [rng.uniform(-5e4, 5e4), rng.uniform(-5e4, 5e4), rng.uniform(150.0, 950.0)]
        req = _req("A", start, rng.uniform(0.0, 360.0), rng.uniform(300.0, 1100.0))
        req = dataclasses.replace(req, speed_mps=float(rng.uniform(22.0, 65.0)))
        # 90 s at 22-65 m/s is 2-6 km: the run-ins below take from part of the time to all of it
        holds = [_hold(req, float(run_in), d, lv * 150.0)
                 for run_in in rng.uniform(50.0, 9000.0, 6) for d in ("cw", "ccw") for lv in (0, 1, 3)]  # fmt: skip
        s = req.start_m
        holds.append(Hold(Circle((s[0], s[1], s[2] + 150.0), 500.0, "cw"), (s[0], s[1] - 500.0, s[2]), 0.0))
        ground = launch_ground_m(req, TERRAIN)
        for climb_deg in (11.0, 90.0):
            tracks = _final_tracks_m(req, holds)
            ends = climb_out_ends_m(req, holds, TERRAIN, climb_deg, ground)
            swing = float(rng.choice([0.0, 700.0]))
            reach = _reaches_m(req, holds, ends, tracks, swing)
            assert tracks.shape == (len(holds), 91, 3) and ends.shape == (len(holds), 2)
            for m, h in enumerate(holds):
                want_track = _final_track_one_by_one_m(req, h)
                want_end = _climb_out_end_one_by_one_m(req, h, ground, climb_deg)
                assert np.array_equal(tracks[m], want_track) and np.array_equal(_final_track_m(req, h), want_track)
                assert np.array_equal(ends[m], want_end)
                assert np.array_equal(climb_out_end_m(req, h, TERRAIN, climb_deg), want_end)
                want_reach = _reach_one_by_one_m(req, h, want_end, want_track, swing)
                assert reach[m] == want_reach
                on_run += int(np.count_nonzero(-np.arange(-90.0, 1e-9) * req.speed_mps <= h.run_in_m))
                run = math.dist(h.circle.centre_m[:2], s[:2])
                far_side += climb_deg < 90.0 and math.isclose(math.dist(want_end, s[:2]), run + h.circle.radius_m)
    assert 0 < on_run < 12 * 2 * 37 * 91  # some of the track on the run-ins, some on the circles
    assert far_side > 0  # some climb-outs end inside their circle
