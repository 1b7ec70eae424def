"""What both flight engines read first from a plan folder: its scenario and each UAV's mission file.

One place for the lookups and their one-line errors, so `cmpio fly` says the same thing whichever
engine flies (the JSBSim engine in validate.py, the ArduPlane SITL engine in ardupilot/engine.py).
"""

from __future__ import annotations

from pathlib import Path

from flightsim.errors import FlightError
from mission.items import Mission, MissionError
from mission.reader import read_mission
from planner.scenario import Scenario, ScenarioError, load_scenario

MISSION_SUFFIXES = (".waypoints", ".plan")  # the first one present is flown


def load_flight_scenario(plan_dir: Path) -> Scenario:
    """The folder's `scenario.toml`; FlightError if the folder or the scenario is not usable."""
    if not plan_dir.is_dir():
        raise FlightError(f"{plan_dir}: no such plan folder")
    try:
        return load_scenario(plan_dir / "scenario.toml")
    except ScenarioError as err:
        raise FlightError(str(err)) from None


def read_uav_mission(plan_dir: Path, name: str) -> Mission:
    """`<name>.waypoints`, else `<name>.plan`; FlightError naming the file if it is missing or malformed."""
    path = next((plan_dir / f"{name}{ext}" for ext in MISSION_SUFFIXES if (plan_dir / f"{name}{ext}").is_file()),
                None)
    if path is None:
        raise FlightError(f"{plan_dir}: no mission file for {name} ({name}.waypoints or {name}.plan)")
    try:
        return read_mission(path)
    except MissionError as err:
        raise FlightError(str(err)) from None
