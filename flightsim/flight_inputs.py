"""What both flight engines read first from a plan folder: its scenario and each UAV's mission file.

One place for the lookups and their one-line errors, so `cmpio fly` says the same thing whichever
engine flies (the JSBSim engine in jsbsim_engine.py, the ArduPlane SITL engine in ardupilot/engine.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightsim.errors import FlightError
from mission.items import FRAME_GLOBAL_TERRAIN_ALT, NAV_COMMANDS, Mission, MissionError
from mission.reader import read_mission
from planner.files.folder import PlanFolder, as_folder
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import Scenario

SPACE_MARGIN_M = 20_000.0  # holds and launch sites may lie outside the planner's space, not farther than this


def load_flight_scenario(plan_dir: Path | PlanFolder) -> Scenario:
    """The folder's `scenario.toml`; FlightError if the folder or the scenario is not usable, or if the
    folder's plan.json (when it has one: missions can also fly on their own) is not one cmpio wrote,
    with the same answer `cmpio mission` and `cmpio replay` give (planner/files/plan_file.py)."""
    folder = as_folder(plan_dir, FlightError)
    if not folder.path.is_dir():
        raise FlightError(f"{folder.path}: no such plan folder")
    scenario = folder.scenario(FlightError)
    if folder.present("plan.json"):
        folder.plan(FlightError)
    return scenario


def read_uav_mission(plan_dir: Path | PlanFolder, name: str, scenario: Scenario | None = None) -> Mission:
    """`<name>.waypoints`, else `<name>.plan`; FlightError naming the file if it is missing or malformed,
    or (given the scenario) if a navigation item lies more than SPACE_MARGIN_M outside the flight space:
    a mission for another place (a target 3,760 km away ran on for minutes, growing past 1.4 GB; one at
    the antipode was "reached" in the local plane) is refused before anything flies."""
    folder = as_folder(plan_dir, FlightError)
    plan_dir = folder.path
    found = folder.mission_name(name)
    if found is None:
        raise FlightError(f"{plan_dir}: no mission file for {name} ({name}.waypoints or {name}.plan)")
    path = folder.file(found)
    try:
        mission = read_mission(path, folder)
    except MissionError as err:
        raise FlightError(str(err)) from None
    terrain_items = [it.seq for it in mission.items if it.frame == FRAME_GLOBAL_TERRAIN_ALT]
    if terrain_items:
        raise FlightError(
            f"{path}: item {terrain_items[0]}: frame 10 (above terrain) is for the vehicle, which follows its own "
            "terrain data between such items; cmpio's simulators do not model that: write the missions with "
            f"`cmpio mission {plan_dir} --alt-frame amsl` (the same route) to fly them here"
        )
    if scenario is not None:
        _check_inside(path, mission, scenario)
    return mission


def _check_inside(path: Path, mission: Mission, scenario: Scenario) -> None:
    nav = [it for it in mission.items if it.command in NAV_COMMANDS]
    if not nav:
        return
    lla = np.array([[it.lat_deg, it.lon_deg, 0.0] for it in nav])
    xyz = geodetic_to_local(scenario.origin, lla)
    sp = scenario.space
    out_x = np.maximum(0.0 - xyz[:, 0], xyz[:, 0] - sp.x_max_m)
    out_y = np.maximum(0.0 - xyz[:, 1], xyz[:, 1] - sp.y_max_m)
    # The tangent plane folds the far side of the Earth back onto the space (the antipode maps to
    # x = y = 0, 12,700 km down): the great-circle distance from the origin bounds that (sphere).
    lat0, lon0 = np.radians(scenario.origin.lat_deg), np.radians(scenario.origin.lon_deg)
    lat, lon = np.radians(lla[:, 0]), np.radians(lla[:, 1])
    hav = np.sin((lat - lat0) / 2) ** 2 + np.cos(lat0) * np.cos(lat) * np.sin((lon - lon0) / 2) ** 2
    arc_m = 2.0 * 6_371_000.0 * np.arcsin(np.sqrt(np.clip(hav, 0.0, 1.0)))
    away = np.maximum(np.maximum(out_x, out_y), arc_m - float(np.hypot(sp.x_max_m, sp.y_max_m)))
    worst = int(np.argmax(away))
    if away[worst] > SPACE_MARGIN_M or not np.isfinite(away[worst]):
        it = nav[worst]
        raise FlightError(
            f"{path}: item {it.seq}: ({it.lat_deg:.6f}, {it.lon_deg:.6f}) lies "
            f"{away[worst] / 1000:.1f} km outside the flight space of scenario.toml (allowed "
            f"{SPACE_MARGIN_M / 1000:g} km); this mission was not made for this scenario"
        )
