"""Margins, checked by plain geometry independent of the planner's code path: every leg of a real plan
of every bundled scenario, sampled every 10 m, stays radius + margins.wind_zone_m from every wind
sphere's centre, and every pair's straight run-out past the targets keeps d."""

import math
from itertools import pairwise

import numpy as np
import pytest

from planner.plan import plan_scenario
from planner.world.scenario import ScenarioError, load_scenario, scenario_from_dict
from tests.planner.conftest import ROOT, flat_dict

SAMPLE_M = 10.0


def sampled_leg_points(a, b):
    """Points every <= SAMPLE_M along a -> b, both ends included (plain Python lists)."""
    n = max(1, math.ceil(math.dist(a, b) / SAMPLE_M))
    return [[a[i] + (b[i] - a[i]) * k / n for i in range(3)] for k in range(n + 1)]


# The paper's CM-PIO finds no feasible plan for the crowded scenarios within its budget (seed 1: grid_8uav
# 222 m between G21 and G31, grid_24uav 462 m, converging_5uav a 6.8 deg climb): their margins are
# checked on the default planner's plans, the others' on CM-PIO's as before.
PLANNER = {"grid_8uav": "route+cma", "grid_24uav": "route+cma", "converging_5uav": "route+cma"}


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("*.toml")), ids=lambda p: p.stem)
def test_no_planned_leg_comes_closer_than_the_wind_zone_margin(path):
    s = load_scenario(path)
    r = plan_scenario(s, PLANNER.get(path.stem, "cm-pio"), seed=1, cooperative=True)
    assert r.feasible, r.reasons
    margin = s.margins.wind_zone_m
    for u in r.uavs:
        wp = u.waypoints_m.tolist()
        for a, b in pairwise(wp):
            pts = sampled_leg_points(a, b)
            for w in s.wind_zones:
                closest = min(math.dist(p, (w.x_m, w.y_m, w.z_m)) for p in pts)
                assert closest >= w.radius_m + margin - 1e-6, (u.name, closest, w)
    for pair in r.to_dict()["separation"]:
        c = s.cooperation
        assert pair["min_early_m"] >= c.early_separation_m + s.margins.separation_m - 0.01
        assert pair["min_late_m"] >= c.late_separation_m + s.margins.separation_m - 0.01
    # Past the targets: every pair flying straight on for run_out_s at its mean ground speed L / T, arrivals
    # up to arrival_skew_s apart, keeps d (times sampled every 0.05 s, skews every 0.5 s).
    T = r.arrival_time_s
    run_out = []
    for u in r.uavs:
        wp = u.waypoints_m.tolist()
        length = sum(math.dist(a, b) for a, b in pairwise(wp))
        hx, hy = wp[-1][0] - wp[-2][0], wp[-1][1] - wp[-2][1]
        h = math.hypot(hx, hy)
        run_out.append((wp[-1], (hx / h * length / T, hy / h * length / T)))
    m, d = s.margins, s.cooperation.late_separation_m
    skews = [k * 0.5 for k in range(-round(m.arrival_skew_s / 0.5), round(m.arrival_skew_s / 0.5) + 1)]
    times = [k * 0.05 for k in range(round(m.run_out_s / 0.05) + 1)]
    for i in range(len(run_out)):
        for j in range(len(run_out)):
            if i == j:
                continue
            (pa, va), (pb, vb) = run_out[i], run_out[j]
            closest = min(
                math.dist(
                    (pa[0] + va[0] * t, pa[1] + va[1] * t, pa[2]),
                    (pb[0] + vb[0] * (t + sk), pb[1] + vb[1] * (t + sk), pb[2]),
                )
                for t in times
                for sk in skews
            )
            assert closest >= d - 0.5, (r.uavs[i].name, r.uavs[j].name, closest)


def test_start_inside_the_zone_margin_is_refused():
    raw = flat_dict()
    raw["wind_zones"] = [{"x_m": 0.0, "y_m": 1000.0, "z_m": 500.0, "radius_m": 100.0}]  # A starts 200 m away
    with pytest.raises(
        ScenarioError,
        match=r"uavs\[0\]\.start_m: .* lies 100 m outside wind_zones\[0\]; "
        r"allowed at least margins.wind_zone_m = 150 m outside",
    ):
        scenario_from_dict(raw, "m.toml")
    raw["margins"] = {"wind_zone_m": 50.0}
    scenario_from_dict(raw, "m.toml")


def test_margins_widen_the_keepout_and_the_separation():
    from planner.flocks import CooperativeFlocks
    from planner.plan import build_problems

    raw = flat_dict()
    raw["wind_zones"] = [{"x_m": 5000.0, "y_m": 3000.0, "z_m": 300.0, "radius_m": 500.0}]
    raw["margins"] = {"wind_zone_m": 250.0, "separation_m": 70.0}
    s = scenario_from_dict(raw, "m.toml")
    problems, encodings = build_problems(s)
    assert np.allclose(problems[0].zone_keepout_m, [750.0])
    leg = np.array([[[0.0, 3000.0 + 740.0, 300.0], [9000.0, 3000.0 + 740.0, 300.0]]])
    assert float(problems[0].evaluate(leg).violations["wind_zone_m"][0]) == pytest.approx(10.0)
    f = CooperativeFlocks(s, problems, encodings)
    assert (f.D_m, f.d_m) == (s.cooperation.early_separation_m + 70.0, s.cooperation.late_separation_m + 70.0)
