"""Pair distances of hold options on arrays (mission/hold_gaps.py) against the rule written out for one pair."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from mission.circles import Circle
from mission.hold import Hold
from mission.hold_gaps import HoldGaps

NEED_M, STEP_M, SWING_M = 550.0, 150.0, 700.0
KEYS = [("cw", 1, 0), ("ccw", 1, 0), ("cw", 2, 1), ("ccw", 0.5, 2)]


def _segment_ring(a, b, c, r) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else min(1.0, max(0.0, ((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / ll))
    nearest = math.hypot(a[0] + t * dx - c[0], a[1] + t * dy - c[1])
    farthest = max(math.hypot(a[0] - c[0], a[1] - c[1]), math.hypot(b[0] - c[0], b[1] - c[1]))
    return 0.0 if nearest <= r <= farthest else (nearest - r if r < nearest else r - farthest)


def _separation(h: float, v: float) -> float:
    return max(math.hypot(h, abs(v)), NEED_M * abs(v) / STEP_M)


def _entry(start, own: Hold, end, other: Hold, later: bool) -> float:
    """One entry against one hold, as the docs state the rule (docs/model.md, start phases)."""
    if not later:
        return math.inf
    dz = other.circle.centre_m[2] - own.circle.centre_m[2]
    oc, r = other.circle.centre_m, other.circle.radius_m
    climb = _segment_ring(start, end, oc, r)
    if abs(dz) < STEP_M:
        swing = max(abs(math.hypot(end[0] - oc[0], end[1] - oc[1]) - r) - SWING_M, 0.0)
        return _separation(min(climb, swing), dz)
    return climb if dz < 0 else math.inf


def _pair(w, i: int, j: int, a: int, b: int, prune: bool) -> float:
    (ci, ri), (cj, rj) = w.reach[i][KEYS[a]], w.reach[j][KEYS[b]]
    gap = math.dist(ci, cj) - ri - rj
    if prune and gap >= NEED_M:
        return gap
    hi, hj = w.options[i][KEYS[a]], w.options[j][KEYS[b]]
    dz = abs(hi.circle.centre_m[2] - hj.circle.centre_m[2])
    d = math.hypot(hi.circle.centre_m[0] - hj.circle.centre_m[0], hi.circle.centre_m[1] - hj.circle.centre_m[1])
    ring = max(d - hi.circle.radius_m - hj.circle.radius_m, abs(hi.circle.radius_m - hj.circle.radius_m) - d, 0.0)
    cheap = min(
        _separation(ring, dz),
        _entry(w.starts[i], hi, w.ends[i][KEYS[a]], hj, i > j),
        _entry(w.starts[j], hj, w.ends[j][KEYS[b]], hi, j > i),
    )
    if prune and cheap < NEED_M:
        return cheap
    ti, tj = w.tracks[i][KEYS[a]], w.tracks[j][KEYS[b]]
    final = min(_separation(math.dist(p[:2], q[:2]), p[2] - q[2]) for p, q in zip(ti, tj, strict=True))
    return min(cheap, final)


def _world(seed: int, n: int = 6):
    """n UAVs with random holds, climb-out ends, final tracks and reach disks in a 6 km square."""
    rng = np.random.default_rng(seed)
    starts = [rng.uniform(0, 6000, 2) for _ in range(n)]
    options, tracks, ends, reach = [], [], [], []
    for _ in range(n):
        o, t, e, r = {}, {}, {}, {}
        for k in KEYS:
            c = (*rng.uniform(0, 6000, 2), 300.0 + 150.0 * k[2])
            o[k] = Hold(Circle(c, float(rng.uniform(300, 700)), k[0]), c, 1500.0)
            t[k] = np.column_stack([rng.uniform(0, 6000, (91, 2)), rng.uniform(250, 650, 91)])
            e[k] = rng.uniform(0, 6000, 2)
            r[k] = ((float(c[0]), float(c[1])), float(rng.uniform(500, 2500)))
        options.append(o), tracks.append(t), ends.append(e), reach.append(r)
    requests = [SimpleNamespace(start_m=np.array([*s, 300.0])) for s in starts]
    return SimpleNamespace(requests=requests, starts=starts, options=options, tracks=tracks, ends=ends, reach=reach)


@pytest.mark.parametrize("prune", [False, True])
def test_every_pair_of_options_measures_as_the_rule_for_one_pair(prune: bool) -> None:
    w = _world(11)
    gaps = HoldGaps(w.requests, w.options, w.tracks, w.ends, w.reach, KEYS, NEED_M, STEP_M, SWING_M, prune)
    n = len(w.requests)
    rows = [(i, j, a, b) for i in range(n) for j in range(n) if i != j for a in range(4) for b in range(4)]
    got = gaps.measure(*map(list, zip(*rows, strict=True)))
    want = np.array([_pair(w, *row, prune) for row in rows])
    assert got == pytest.approx(want, rel=1e-12, abs=1e-9)
    kinds = {"reach": 0, "cheap": 0, "exact": 0}  # the three ways a distance is found all occur here
    for row, value in zip(rows, want, strict=True):
        (ci, ri), (cj, rj) = w.reach[row[0]][KEYS[row[2]]], w.reach[row[1]][KEYS[row[3]]]
        kinds["reach" if math.dist(ci, cj) - ri - rj >= NEED_M else ("cheap" if value < NEED_M else "exact")] += 1
    assert min(kinds.values()) > 0, kinds


def test_a_changed_option_is_measured_anew() -> None:
    w = _world(5, n=2)
    gaps = HoldGaps(w.requests, w.options, w.tracks, w.ends, w.reach, KEYS, NEED_M, STEP_M, SWING_M, False)
    before = gaps.measure([0], [1], [0], [0])[0]
    moved = Hold(Circle((1e6, 1e6, 300.0), 500.0, "cw"), (1e6, 1e6, 300.0), 1500.0)
    far_track = w.tracks[0][KEYS[0]] + np.array([1e6, 1e6, 0.0])
    gaps.set_option(0, 0, moved, far_track, np.array([1e6, 1e6]))
    after = gaps.measure([0], [1], [0], [0])[0]
    assert after > 1e5 > before
