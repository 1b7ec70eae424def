"""End loiters: tangent to the last leg, stacked levels, spread centres, and the pairwise check."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mission.end_loiter import EndRequest, place_end_loiters, stack_offsets_m
from planner.world.scenario import load_scenario
from planner.world.terrain import terrain_height_m
from tests.mission.plans import golden_world

TERRAIN, PROFILE = golden_world()  # flat ground at 50 m, ceiling 1200 m, clearance 50 m
EAST = np.array([1.0, 0.0])


def _req(name: str, target, radius_m: float = 500.0, profile=PROFILE) -> EndRequest:
    return EndRequest(name, np.array(target, dtype=float), EAST, radius_m, profile)


def test_stack_offsets() -> None:
    assert stack_offsets_m(150.0, 5) == [0.0, 150.0, -150.0, 300.0, -300.0]


def test_circle_is_tangent_to_the_last_leg_at_the_target() -> None:
    (c,), problems = place_end_loiters([_req("A", [5000.0, 5000.0, 600.0])], "stacked", 150.0, 100.0, TERRAIN)
    assert problems == []
    assert c.direction == "cw" and c.centre_m == pytest.approx((5000.0, 4500.0, 600.0))  # right of east = south


def test_stacked_levels_in_uav_order_skipping_the_ceiling() -> None:
    reqs = [_req(n, [5000.0, 5000.0, 1000.0]) for n in ("A", "B", "C", "D")]
    circles, problems = place_end_loiters(reqs, "stacked", 150.0, 100.0, TERRAIN)
    assert problems == []
    # 0, +150 (1150 m), +300 would break the 1200 m ceiling: skipped for -150; then -300.
    assert [c.centre_m[2] for c in circles] == [1000.0, 1150.0, 850.0, 700.0]


def test_stacked_levels_skip_the_terrain() -> None:
    prof = dataclasses.replace(PROFILE, min_clearance_m=200.0)  # 250 m is the lowest allowed level
    reqs = [_req(n, [5000.0, 5000.0, 300.0], profile=prof) for n in ("A", "B", "C")]
    circles, problems = place_end_loiters(reqs, "stacked", 150.0, 100.0, TERRAIN)
    assert problems == []
    assert [c.centre_m[2] for c in circles] == [300.0, 450.0, 600.0]


def test_spread_keeps_one_altitude_and_the_horizontal_separation() -> None:
    reqs = [_req(n, [5000.0, 5000.0 + 30.0 * i, 600.0]) for i, n in enumerate(("A", "B", "C"))]
    circles, problems = place_end_loiters(reqs, "spread", 150.0, 100.0, TERRAIN)
    assert problems == []
    assert {c.centre_m[2] for c in circles} == {600.0}
    assert [c.direction for c in circles] == ["cw", "ccw", "cw"]
    for i in range(3):
        for j in range(i + 1, 3):
            a, b = circles[i], circles[j]
            centre = np.hypot(a.centre_m[0] - b.centre_m[0], a.centre_m[1] - b.centre_m[1])
            # Circles of 500 m keep 150 m apart: centres at least 1150 m apart.
            assert centre >= 1150.0 - 10.0


def test_pairwise_check_fails_for_one_level_without_stack() -> None:
    reqs = [_req(n, [5000.0, 5000.0, 600.0]) for n in ("A", "B")]
    _, problems = place_end_loiters(reqs, "stacked", 0.0, 100.0, TERRAIN)
    assert problems and problems[-1][0] == ["A", "B"] and "end loiters of A and B" in problems[-1][1]
    # A stack of 120 m is less than d + 50 = 150 m: still a problem.
    _, problems = place_end_loiters(reqs, "stacked", 120.0, 100.0, TERRAIN)
    assert problems and "150 m" in problems[-1][1]


def _closest_entry_m(reqs: list[EndRequest], circles, speed_mps: float) -> float:
    from mission.end_loiter import _entry_distance_m, _entry_track_m

    tracks = [_entry_track_m(r, c, speed_mps) for r, c in zip(reqs, circles, strict=True)]
    return min(_entry_distance_m(tracks[i], tracks[j]) for i in range(len(tracks)) for j in range(i + 1, len(tracks)))


def test_side_by_side_arrivals_turn_away_from_each_other() -> None:
    # Two UAVs arriving eastwards 200 m apart (north one first in UAV order). Greedily, B takes the side
    # farthest from A's circle, the same way round; the stacked levels (0, +150 m) take 30 s to build up
    # at 5 m/s. Chosen together, the northern one turns left (north) and the southern one right (south).
    reqs = [_req("A", [5000.0, 5200.0, 800.0]), _req("B", [5000.0, 5000.0, 800.0])]
    greedy, _ = place_end_loiters(reqs, "stacked", 150.0, 100.0, TERRAIN)
    chosen, problems = place_end_loiters(reqs, "stacked", 150.0, 100.0, TERRAIN, [50.0, 50.0])
    assert problems == []
    assert [c.direction for c in chosen] == ["ccw", "cw"]
    assert chosen[0].centre_m[1] > 5200.0 and chosen[1].centre_m[1] < 5000.0
    assert [c.centre_m[2] for c in chosen] == [800.0, 950.0]  # the levels are kept
    assert _closest_entry_m(reqs, chosen, 50.0) >= 199.0  # they only move apart
    assert _closest_entry_m(reqs, chosen, 50.0) > _closest_entry_m(reqs, greedy, 50.0)


def test_entry_track_starts_at_the_target_and_climbs_at_the_entry_rate() -> None:
    from mission.circles import Circle
    from mission.end_loiter import ENTRY_CLIMB_MPS, ENTRY_SKEW_S, ENTRY_STEP_S, _entry_track_m

    req = _req("A", [5000.0, 5000.0, 800.0])
    circle = Circle((5000.0, 4500.0, 950.0), 500.0, "cw")
    track = _entry_track_m(req, circle, 50.0)
    i0 = round(-min(ENTRY_SKEW_S) / ENTRY_STEP_S)  # the arrival instant
    assert track[i0] == pytest.approx([5000.0, 5000.0, 800.0])
    assert track[i0 - 1] == pytest.approx([4950.0, 5000.0, 800.0])  # 1 s before: back along the last leg
    assert track[i0 + 10, 2] == pytest.approx(800.0 + 10 * ENTRY_CLIMB_MPS)
    assert track[-1, 2] == pytest.approx(950.0)
    assert np.allclose(np.hypot(track[i0:, 0] - 5000.0, track[i0:, 1] - 4500.0), 500.0)


def test_the_converging_pair_takes_the_opposite_levels() -> None:
    # plateau_3uav's targets and last-leg headings: UAV1 (east target, heading 22.6 deg) and UAV3 (north
    # target, heading 87.4 deg) cross each other's way some 6 s after arriving, whichever way they turn
    # (ArduPlane SITL: 86-100 m).
    def req(name, xy, heading_deg, radius_m):
        h = np.radians(heading_deg)
        return EndRequest(name, np.array([*xy, 800.0]), np.array([np.sin(h), np.cos(h)]), radius_m, PROFILE)

    reqs = [
        req("UAV1", (20000.0, 19800.0), 22.6, 598.0),
        req("UAV2", (19800.0, 19800.0), 45.4, 509.0),
        req("UAV3", (19800.0, 20000.0), 87.4, 550.0),
    ]
    speeds = [52.0, 48.0, 49.9]
    in_order, _ = place_end_loiters(reqs, "stacked", 150.0, 100.0, TERRAIN)
    chosen, _ = place_end_loiters(reqs, "stacked", 150.0, 100.0, TERRAIN, speeds)
    assert sorted(c.centre_m[2] for c in chosen) == [650.0, 800.0, 950.0]  # the same three levels
    assert (chosen[0].direction, chosen[2].direction) == ("cw", "ccw")  # each turns away from the other
    # The choice ranks by the arrival skew every pair tolerates (d kept in the first minute): in UAV
    # order (each side chosen by how little its ring crosses the placed ones) one pair does not keep d even
    # at simultaneous arrivals; chosen, every pair within 1.5 s, and the pair that converges in the model
    # (UAV1, UAV2) takes the opposite levels.
    from mission.end_loiter import skew_tolerance_s

    assert min(t for *_, t, _ in skew_tolerance_s(reqs, in_order, speeds, 100.0)) == -1.0
    assert min(t for *_, t, _ in skew_tolerance_s(reqs, chosen, speeds, 100.0)) == 1.5
    assert {chosen[0].centre_m[2], chosen[1].centre_m[2]} == {650.0, 950.0}


def test_skew_tolerance_of_loiters_that_turn_apart_and_towards_each_other() -> None:
    from mission.circles import Circle
    from mission.end_loiter import TOLERANCE_MAX_S, skew_tolerance_s

    a, b = _req("A", [5000.0, 5000.0, 600.0], 600.0), _req("B", [5000.0, 5300.0, 600.0], 600.0)
    # side by side, 300 m apart, heading east: A turns right (south), B left (north): apart at any skew
    apart = [Circle((5000.0, 4400.0, 600.0), 600.0, "cw"), Circle((5000.0, 5900.0, 600.0), 600.0, "ccw")]
    ((na, nb, tolerated, closest),) = skew_tolerance_s([a, b], apart, [60.0, 60.0], 100.0)
    assert (na, nb, tolerated) == ("A", "B", TOLERANCE_MAX_S) and closest == pytest.approx(300.0, abs=1.0)
    # each turns towards the other on the same level: they meet half way, even arriving together
    towards = [Circle((5000.0, 5600.0, 600.0), 600.0, "ccw"), Circle((5000.0, 4700.0, 600.0), 600.0, "cw")]
    ((_, _, tolerated, closest),) = skew_tolerance_s([a, b], towards, [60.0, 60.0], 100.0)
    assert tolerated == -1.0 and closest < 100.0


def test_skew_tolerance_is_the_largest_skew_that_keeps_d() -> None:
    from mission.circles import Circle
    from mission.end_loiter import TOLERANCE_STEP_S, _entry_track_m, _shifted_distance_m, skew_tolerance_s

    # one behind the other on the same track and circle: the skew alone sets their distance (60 m/s)
    a, b = _req("A", [5000.0, 5000.0, 600.0], 600.0), _req("B", [5000.0, 5000.0, 600.0], 600.0)
    c = Circle((5000.0, 4400.0, 600.0), 600.0, "cw")
    ((_, _, tolerated, _),) = skew_tolerance_s([a, b], [c, c], [60.0, 60.0], 100.0)
    assert tolerated == -1.0  # at skew 0 they are in the same place
    ta = _entry_track_m(a, c, 60.0, 3.0, TOLERANCE_STEP_S)
    # the distance grows with the skew: 2 s apart is 120 m of track (a chord of it on the circle)
    assert _shifted_distance_m(ta, ta, 8) == pytest.approx(2 * 600.0 * np.sin(120.0 / 1200.0), rel=1e-3)


def test_the_entry_to_a_pushed_out_circle_flies_to_it_and_joins_it_in_its_direction() -> None:
    from mission.circles import Circle
    from mission.end_loiter import _entry_track_m

    req = _req("A", [5000.0, 5000.0, 600.0], 500.0)  # heading east
    for direction, centre_y in (("cw", 4100.0), ("ccw", 5900.0)):  # 400 m beyond the tangent circle
        c = Circle((5000.0, centre_y, 600.0), 500.0, direction)
        track = _entry_track_m(req, c, 50.0, 1.0, 0.25)
        assert track[4, :2] == pytest.approx([5000.0, 5000.0])  # t = 0: at the target
        assert track[3, 0] == pytest.approx(5000.0 - 12.5)  # before: back along the last leg
        r = np.hypot(track[:, 0] - 5000.0, track[:, 1] - centre_y)
        assert r.min() > 500.0 - 2.0  # never cuts inside the circle
        assert np.all(np.abs(r[-80:] - 500.0) < 2.0)  # on the circle well before the minute ends
        # and going round it the right way: clockwise = the bearing from the centre grows
        b = np.unwrap(np.arctan2(track[-80:, 0] - 5000.0, track[-80:, 1] - centre_y))
        assert (np.diff(b) > 0).all() if direction == "cw" else (np.diff(b) < 0).all()


def _zone(x: float, y: float, z: float, r: float):
    from planner.world.scenario import WindZone

    return WindZone(x, y, z, r, 0.0, 10.0, 0.0, 0, 100.0)


@pytest.mark.parametrize("mode", ["stacked", "spread"])
def test_an_end_loiter_clears_a_wind_zone_beside_its_target(mode) -> None:
    """A UAV heading east to (5000, 5000): its clockwise circle lies south of the target, where a zone
    sits 800 m away; the loiter takes the north side (or moves away), at every level it climbs through."""
    from mission.circles import zone_problem
    from mission.end_loiter import Keepout

    zone = _zone(5000.0, 4200.0, 600.0, 300.0)
    keep = Keepout((zone,), 150.0)
    req = _req("A", [5000.0, 5000.0, 600.0])
    free, _ = place_end_loiters([req], mode, 150.0, 100.0, TERRAIN)
    assert zone_problem(free[0], (zone,), 150.0)  # without the zones: through it (and its margin)
    (c,), problems = place_end_loiters([req], mode, 150.0, 100.0, TERRAIN, keepout=keep)
    assert problems == []
    assert not zone_problem(c, (zone,), 150.0, from_z_m=600.0)


def test_a_level_above_a_zone_is_refused_when_the_climb_to_it_passes_through() -> None:
    from mission.circles import Circle, zone_problem

    zone = _zone(5000.0, 4200.0, 600.0, 300.0)
    above = Circle((5000.0, 4500.0, 1100.0), 500.0, "cw")  # its level clears the zone's top + margin
    assert not zone_problem(above, (zone,), 150.0)
    assert "wind zone 0" in zone_problem(above, (zone,), 150.0, from_z_m=600.0)  # climbed to from 600 m


# Row 2 of benchmarks/phases_bench.py's grid:8x12@8400+16000 (seed 1): targets 700 m apart on x = 38.4 km at
# 600 m, each (target y, last leg's heading, loiter radius, last leg's TAS).
GRID_ROW = [
    (26350.0, 0.9943343540713894, -0.10629765902141507, 695.0, 56.07171331023061),
    (27050.0, 0.9972956115256867, 0.07349464763917553, 671.0, 55.12254249017621),
    (27750.0, 0.9964059752133158, -0.08470615419909755, 659.0, 54.63081827197109),
    (28450.0, 0.9986237042274901, 0.05244709100575702, 610.0, 52.54886293788602),
    (29150.0, 0.7936463082931037, 0.6083794353302284, 636.0, 53.63930481365652),
    (29850.0, 0.9948415125951271, 0.10144143540703493, 587.0, 51.53899857571438),
    (30550.0, 0.9998812761174606, 0.015408882818641327, 543.0, 49.58735395670331),
    (31250.0, 0.9915841418963175, -0.1294638541823304, 543.0, 49.583972883662646),
    (31950.0, 0.9609978083436752, 0.2765559841309764, 486.0, 46.870248290900406),
    (32650.0, 0.9879318025170922, 0.15488948826608268, 474.0, 46.33134578593892),
    (33350.0, 0.9985840267060532, 0.053197195485516685, 436.0, 44.39611906677071),
    (34050.0, 0.9734050731235584, 0.22909073228160035, 419.0, 43.53342180145845),
]


def test_more_uavs_than_levels_turn_only_where_no_pair_of_circles_clashes() -> None:
    # 12 UAVs (more than MAX_DIRECTION_UAVS: one direction at a time) and 8 levels under the ceiling: four
    # circles are pushed out. Turning one of them the other way puts it on the unpushed circle on its
    # target's other side; on the entry score alone G09's landed on G11's (same level, 0 m apart).
    grid = load_scenario(Path(__file__).resolve().parents[2] / "scenarios" / "grid_24uav.toml")  # 100 m clearance
    reqs = [
        EndRequest(f"G{k + 1:02d}", np.array([38400.0, y, 600.0]), np.array([hx, hy]), r, grid.profiles[0])
        for k, (y, hx, hy, r, _) in enumerate(GRID_ROW)
    ]
    speeds = [row[4] for row in GRID_ROW]
    circles, problems = place_end_loiters(reqs, "stacked", 150.0, 100.0, grid.terrain, speeds)
    assert problems == []
    assert len({round(c.centre_m[2]) for c in circles}) < len(circles)  # some share a level


def _grid_pair_of_96() -> tuple[list[EndRequest], list, list[float]]:
    """G0208 and G0209 of the 96-UAV grid (benchmarks/phases_bench.py grid:8x12@8400+16000) as the stack
    left them, targets 700 m apart: A loiters 450 m down on its left (north) circle, B at the target's
    altitude on its right (south) one, so A descends under B's ring and they meet 79 m apart even arriving
    together (JSBSim: 99.93 m, d = 100 m). C, 1400 m north of B at B's level, takes the ring B would turn
    onto the other way, and eight UAVs far away make it more than MAX_DIRECTION_UAVS (one direction at a
    time)."""
    from mission.circles import tangent_circle

    def req(name, xy, heading, radius_m):
        h = np.array(heading) / np.linalg.norm(heading)
        return EndRequest(name, np.array([*xy, 600.0]), h, radius_m, PROFILE)

    def circle(r: EndRequest, direction: str, z_m: float):
        t = tangent_circle(r.target_m, r.heading, r.radius_m, direction)
        return dataclasses.replace(t, centre_m=(t.centre_m[0], t.centre_m[1], z_m))

    reqs = [
        req("A", (8400.0, 5000.0), (0.9916, -0.1295), 543.0),
        req("B", (8400.0, 5700.0), (0.9610, 0.2766), 486.0),
        req("C", (8400.0, 7100.0), (1.0, 0.0), 500.0),
        *(req(f"F{k}", (2000.0, 12000.0 + 3000.0 * k), (1.0, 0.0), 500.0) for k in range(8)),
    ]
    circles = [circle(reqs[0], "ccw", 150.0), *(circle(r, "cw", 600.0) for r in reqs[1:])]
    return reqs, circles, [49.6, 46.9, *[48.0] * 9]


def _zone_on_ring(req: EndRequest, direction: str, z_m: float):
    """A wind zone on the far side of a UAV's tangent circle, low: it blocks that circle at z_m."""
    from mission.circles import tangent_circle
    from planner.world.scenario import WindZone

    t = tangent_circle(req.target_m, req.heading, req.radius_m, direction)
    far = 2.0 * np.array(t.centre_m[:2]) - req.target_m[:2]
    return WindZone(float(far[0]), float(far[1]), z_m - 150.0, 300.0, 0.0, 0.0, 0.0, 0, 0.0)


def test_a_pair_that_breaks_d_arriving_together_swaps_levels() -> None:
    from mission.end_loiter import Keepout, entry_directions, skew_tolerance_s

    reqs, circles, speeds = _grid_pair_of_96()
    # A may not turn right at its level (a wind zone there, a hill in the grid): no direction alone mends it
    keepout = Keepout((_zone_on_ring(reqs[0], "cw", 150.0),), 0.0)
    ((_, _, tolerated, closest),) = skew_tolerance_s(reqs[:2], circles[:2], speeds[:2], 100.0)
    assert tolerated == -1.0 and closest < 100.0  # as stacked: d broken on a perfect schedule
    chosen = entry_directions(reqs, circles, speeds, TERRAIN, 100.0, keepout)
    assert min(t for _, _, t, _ in skew_tolerance_s(reqs, chosen, speeds, 100.0)) >= 0.0
    assert (chosen[0].centre_m[2], chosen[1].centre_m[2]) == (600.0, 150.0)  # A and B swapped levels
    assert [c.centre_m[2] for c in chosen[2:]] == [600.0] * 9  # the others kept theirs


def test_a_pair_without_room_to_swap_keeps_its_levels() -> None:
    from mission.end_loiter import Keepout, entry_directions, skew_tolerance_s

    reqs, circles, speeds = _grid_pair_of_96()
    # B may not go down to A's level either side: the pair stays as it is (the export then refuses it)
    zones = (_zone_on_ring(reqs[0], "cw", 150.0), *(_zone_on_ring(reqs[1], d, 150.0) for d in ("cw", "ccw")))
    chosen = entry_directions(reqs, circles, speeds, TERRAIN, 100.0, Keepout(zones, 0.0))
    assert [c.centre_m[2] for c in chosen] == [c.centre_m[2] for c in circles]
    ((_, _, tolerated, _),) = skew_tolerance_s(reqs[:2], chosen[:2], speeds[:2], 100.0)
    assert tolerated == -1.0


# ---------------------------------------------------------------- the vectorized checks against the scalar rule


def _rings_near_threshold(rng: np.random.Generator, a, n: int, sep_m: float) -> list:
    """n circles around circle a: a third at random, the rest with their ring gap to a within a few ulps
    to a micrometre of sep_m (outside each other, or one inside the other), at random heights near a's."""
    from mission.circles import Circle

    out = []
    for k in range(n):
        r = float(rng.uniform(300.0, 900.0))
        if k % 3 == 0:
            d = float(rng.uniform(0.0, 4000.0))
        else:
            delta = float(rng.choice([0.0, 1e-13, -1e-13, 1e-12, -1e-12, 1e-9, -1e-9, 1e-7, -1e-7, 1e-6, -1e-6]))
            inside = k % 5 == 0 and abs(r - a.radius_m) > sep_m  # one inside the other: |r_a - r| - d = sep
            d = abs(a.radius_m - r) - sep_m - delta if inside else a.radius_m + r + sep_m + delta
            d = max(d, 0.0)
        ang = float(rng.uniform(0.0, 2.0 * np.pi))
        dz = float(rng.choice([0.0, sep_m, sep_m - 1e-9, rng.uniform(-2.0 * sep_m, 2.0 * sep_m)]))
        out.append(
            Circle((a.centre_m[0] + d * np.cos(ang), a.centre_m[1] + d * np.sin(ang), a.centre_m[2] + dz), r, "cw")
        )
    return out


def test_far_from_decides_as_the_scalar_rule_near_the_threshold() -> None:
    from mission.circles import Circle, ring_gap_m
    from mission.end_loiter import _far_from

    rng = np.random.default_rng(7)
    for _ in range(300):
        placed = [
            Circle((float(rng.uniform(-3e4, 3e4)), float(rng.uniform(-3e4, 3e4)), 600.0), 500.0, "cw")
            for _ in range(int(rng.integers(1, 4)))
        ]
        a, b, sep = _hypot_split(rng)
        cands = [a, *_rings_near_threshold(rng, placed[0], int(rng.integers(1, 12)), sep)]
        placed += [b, *_rings_near_threshold(rng, cands[1], int(rng.integers(0, 12)), sep)]
        oracle = [
            all(ring_gap_m(c, o) >= sep or abs(c.centre_m[2] - o.centre_m[2]) >= sep for o in placed) for c in cands
        ]
        assert _far_from(cands, placed, sep).tolist() == oracle
        assert _far_from(cands, [], sep).all()


def _hypot_split(rng: np.random.Generator):
    """A circle a, a ring b and sep_m = ring_gap_m(a, b) exactly, where np.hypot and math.hypot disagree on
    the centres' distance: the vectorized gap alone would put b on the other side of the threshold."""
    import math

    from mission.circles import Circle, ring_gap_m

    while True:
        dx, dy = float(rng.uniform(1000.0, 9000.0)), float(rng.uniform(-9000.0, 9000.0))
        if float(np.hypot(dx, dy)) < math.hypot(dx, dy):
            break
    a = Circle((0.0, 0.0, 700.0), float(rng.uniform(100.0, 400.0)), "cw")
    b = Circle((-dx, -dy, 700.0), float(rng.uniform(100.0, 400.0)), "cw")  # a.x - b.x == dx exactly
    return a, b, ring_gap_m(a, b)


def test_gaps_below_and_nearest_apart_are_the_scalar_values() -> None:
    import math

    from mission.circles import ring_gap_m, signed_ring_gaps_m
    from mission.end_loiter import _apart_m, _gaps_below, _nearest_apart_m

    rng = np.random.default_rng(11)
    disagree = 0
    for _ in range(400):
        a, b, sep = _hypot_split(rng)
        others = [b, *_rings_near_threshold(rng, a, int(rng.integers(0, 20)), sep)]
        x, y, _ = np.array([o.centre_m for o in others]).T
        r = np.array([o.radius_m for o in others])
        below = _gaps_below((a.centre_m[0], a.centre_m[1], a.radius_m), (x, y, r), sep,
                            lambda k, a=a, others=others: ring_gap_m(a, others[k[0]]))  # fmt: skip
        assert below.tolist() == [ring_gap_m(a, o) < sep for o in others]
        raw = np.maximum(signed_ring_gaps_m(a.centre_m[0], a.centre_m[1], a.radius_m, x, y, r), 0.0) < sep
        disagree += int((raw != below).sum())
        assert _nearest_apart_m(a, others) == min(_apart_m(a, o) for o in others)
    assert _nearest_apart_m(a, []) == math.inf
    assert disagree > 100  # the sets do hold pairs np.hypot alone would decide otherwise


def test_keepout_clear_is_not_problem() -> None:
    """Keepout.clear and clear_levels (the highest ground, cached per circle) against problem() (every
    sample's margin), over the paper's hills and with wind zones, at levels within a nanometre to a millimetre
    of the clearance and the ceiling."""
    from mission.circles import Circle, zone_problem
    from mission.end_loiter import Keepout
    from tests.mission.plans import paper

    s = paper()
    prof = dataclasses.replace(PROFILE, ceiling_m=1500.0)
    rng = np.random.default_rng(3)
    zones = (_zone(30000.0, 30000.0, 700.0, 1500.0), _zone(60000.0, 20000.0, 300.0, 2500.0))
    for keep_args in (((), 0.0), (zones, 200.0)):
        fast, slow = Keepout(*keep_args), Keepout(*keep_args)
        for _ in range(150):
            cx, cy, r = float(rng.uniform(0, 9e4)), float(rng.uniform(0, 9e4)), float(rng.uniform(300.0, 900.0))
            probe = Circle((cx, cy, 0.0), r, "cw")
            top = float(np.max(terrain_height_m(s.terrain, *probe.samples_m()[:, :2].T)))
            edge = top + prof.min_clearance_m
            for z in (edge, edge - 1e-9, edge + 1e-9, edge - 1e-3, edge + 1e-3, prof.ceiling_m, prof.ceiling_m + 2e-6,
                      float(rng.uniform(0.0, 1600.0))):  # fmt: skip
                c = Circle((cx, cy, z), r, str(rng.choice(["cw", "ccw"])))
                from_z = None if rng.random() < 0.3 else float(rng.uniform(0.0, 1500.0))
                assert fast.clear(c, prof, s.terrain, from_z) == (not slow.problem(c, prof, s.terrain, from_z))
            # all the levels of one circle at once, as the stack looks at them
            near = (0.0, 1e-9, -1e-9, 1e-7, -1e-7, 1e-3, -1e-3, 2e-6)
            offsets = [*(edge - 700.0 + d for d in near), *(prof.ceiling_m - 700.0 + d for d in near)]
            offsets += rng.uniform(-800.0, 900.0, 20).tolist()
            base = Circle((cx, cy, 700.0), r, "ccw")
            ok, in_zone = fast.clear_levels(base, offsets, prof, s.terrain, 650.0)
            levels = [Circle((cx, cy, 700.0 + dz), r, "ccw") for dz in offsets]
            assert ok.tolist() == [not slow.problem(c, prof, s.terrain, 650.0) for c in levels]
            assert in_zone.tolist() == [
                bool(zone_problem(c, fast.zones, fast.margin_m, from_z_m=650.0)) for c in levels
            ]


def test_batched_entry_distances_are_the_scalar_ones_to_the_bit() -> None:
    from mission.end_loiter import (
        TOLERANCE_MAX_S,
        TOLERANCE_STEP_S,
        _closest_m,
        _entry_distance_m,
        _entry_distances_m,
        _shifted_distance_m,
        _tolerated_skew_s,
    )

    def tolerated_oracle(a, b, sep_m):  # the rule as first written: shift by shift, up to the first that breaks
        tolerated = -1.0
        for k in range(round(TOLERANCE_MAX_S / TOLERANCE_STEP_S) + 1):
            if min(_shifted_distance_m(a, b, k), _shifted_distance_m(a, b, -k)) < sep_m:
                break
            tolerated = k * TOLERANCE_STEP_S
        return tolerated

    rng = np.random.default_rng(5)
    for _ in range(40):
        m, n = int(rng.integers(1, 30)), int(rng.integers(4, 80))
        a = rng.normal(size=(m, n, 3)).cumsum(axis=1) * rng.uniform(1.0, 300.0)
        b = a + rng.normal(size=(m, n, 3)) * rng.uniform(1.0, 500.0)
        assert _entry_distances_m(a, b).tolist() == [_entry_distance_m(a[k], b[k]) for k in range(m)]
        tracks = np.concatenate([a, b])
        pairs = [(i, j) for i in range(len(tracks)) for j in range(i + 1, len(tracks))]
        assert _closest_m(tracks, pairs, chunk=7).tolist() == [_shifted_distance_m(tracks[i], tracks[j], 0)
                                                               for i, j in pairs]  # fmt: skip
        for k in range(m):
            shifts = [_shifted_distance_m(a[k], b[k], s) for s in range(-min(n - 1, 12), min(n - 1, 12) + 1)]
            for sep in (*shifts, min(shifts) - 1.0, max(shifts) + 1.0, float(np.median(shifts))):
                if n > 12:  # every shift up to TOLERANCE_MAX_S / TOLERANCE_STEP_S exists
                    assert _tolerated_skew_s(a[k], b[k], sep) == tolerated_oracle(a[k], b[k], sep)
