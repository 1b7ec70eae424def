"""PlanInputs (flightsim/plan_inputs.py): what a Monte Carlo worker flies from. A raster scenario's DEM
travels with the other inputs, so a worker with its own file system loads the same terrain."""

from __future__ import annotations

from flightsim.plan_inputs import PlanInputs
from mission.export import export_missions
from planner.world.scenario import load_scenario
from tests.mission.plans import REPO, dogleg_paths, write_plan_dir

DEM_TOML = REPO / "scenarios" / "jacksboro_dem.toml"


def test_a_raster_scenarios_dem_travels_with_the_inputs(tmp_path):
    scenario = load_scenario(DEM_TOML)
    folder = write_plan_dir(tmp_path / "run", DEM_TOML, dogleg_paths(scenario))
    export_missions(folder)
    (folder / "unrelated.tif").write_bytes(b"not an input")
    inputs = PlanInputs.read(folder)
    names = [n for n, _ in inputs.files]
    assert "jacksboro_fault_dem.tif" in names and "unrelated.tif" not in names
    with inputs.unpacked() as d:
        again = load_scenario(d / "scenario.toml")
    assert again.terrain.dem == scenario.terrain.dem  # same raster bytes, origin and window


def test_formula_scenarios_carry_no_raster(tmp_path):
    paper = REPO / "scenarios" / "plateau_3uav_paper.toml"
    folder = write_plan_dir(tmp_path / "run", paper, dogleg_paths(load_scenario(paper)))
    names = [n for n, _ in PlanInputs.read(folder).files]
    assert names == ["plan.json", "scenario.toml"]
