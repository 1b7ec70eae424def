"""The common route start t0 the ground station fixes once every vehicle has captured its hold: every
vehicle has `hold_laps` laps between the latest capture and its own gate (t0 - run-in), however long
its run-in."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest

from flightsim.groundstation.fleet import Fleet, FleetOptions
from flightsim.groundstation.fleet_plan import load_fleet_plan

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def fleet_plan(tmp_path_factory):
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    d = tmp_path_factory.mktemp("plan")
    scen = ROOT / "scenarios" / "plateau_3uav.toml"
    result = plan_scenario(load_scenario(scen), seed=1, cooperative=True)
    (d / "scenario.toml").write_bytes(scen.read_bytes())
    (d / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(d)
    return load_fleet_plan(d)


def test_t0_leaves_hold_laps_before_every_gate_after_the_last_capture(fleet_plan):
    # UAV2's run-in made 9000 m long (mission.hold's longest, 6 x run_in_m): about 2 laps. Counted to
    # t0, the 6 laps left it 4 laps to its gate after the last capture.
    uavs = list(fleet_plan.uavs)
    uavs[1] = replace(uavs[1], run_in_s=9000.0 / uavs[1].nominal_tas_mps)
    plan = replace(fleet_plan, uavs=tuple(uavs))
    links = {u.name: SimpleNamespace(observers=[]) for u in plan.uavs}
    opt = FleetOptions(hold_laps=6.0)
    fleet = Fleet(plan, links, opt)
    for i, v in enumerate(fleet.vehicles):
        v.captured_at = v.utc_s = 1.0e9 + 100.0 * i
    fleet._fix_t0()
    last_capture = max(v.captured_at for v in fleet.vehicles)
    lap_s = max(u.lap_s for u in plan.uavs)
    for v in fleet.vehicles:
        assert v.controller is not None and v.t0 == fleet.t0
        gate_utc = fleet.t0 - v.plan.run_in_s
        assert gate_utc - last_capture >= opt.hold_laps * lap_s - 1e-6, v.name
    longest = max(plan.uavs, key=lambda u: u.run_in_s)
    assert math.isclose(fleet.t0 - longest.run_in_s - last_capture, opt.hold_laps * lap_s)
