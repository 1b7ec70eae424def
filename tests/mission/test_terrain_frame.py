"""`--alt-frame terrain` (MAV_FRAME_GLOBAL_TERRAIN_ALT): the written heights are the planned AMSL
altitudes less the scenario's DEM under each item, pymavlink reads them, and cmpio's simulators refuse
to fly them with one line (the vehicle follows its own terrain data between such items)."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"  # before pymavlink: MAVLink 2 mission items

from pymavlink import mavwp

from flightsim.errors import FlightError
from flightsim.flight_inputs import read_uav_mission
from mission.export import export_missions
from mission.items import FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_TERRAIN_ALT, FRAME_MISSION
from mission.reader import read_mission
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import load_scenario
from planner.world.terrain import terrain_height_m
from tests.mission.plans import REPO, dogleg_paths, write_plan_dir

DEM_TOML = REPO / "scenarios" / "jacksboro_dem.toml"


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    scenario = load_scenario(DEM_TOML)
    out = {}
    for frame in ("amsl", "terrain"):
        folder = write_plan_dir(tmp_path_factory.mktemp(frame) / "run", DEM_TOML, dogleg_paths(scenario))
        export_missions(folder, alt_frame=frame)
        out[frame] = folder
    return scenario, out


def test_terrain_heights_are_amsl_less_the_dem(folders):
    scenario, out = folders
    for u in scenario.uavs:
        for suffix in (".waypoints", ".plan"):
            amsl = read_mission(out["amsl"] / f"{u.name}{suffix}").items
            terr = read_mission(out["terrain"] / f"{u.name}{suffix}").items
            assert len(amsl) == len(terr)
            n_terrain = 0
            for a, t in zip(amsl, terr, strict=True):
                assert (a.command, a.lat_deg, a.lon_deg) == (t.command, t.lat_deg, t.lon_deg)
                if t.frame == FRAME_GLOBAL_TERRAIN_ALT:
                    n_terrain += 1
                    xy = geodetic_to_local(scenario.origin, np.array([[t.lat_deg, t.lon_deg, 0.0]]))
                    ground = (
                        scenario.origin.base_altitude_msl_m + terrain_height_m(scenario.terrain, xy[:, 0], xy[:, 1])[0]
                    )
                    # the file holds 6 decimals; lat/lon rounding moves the ground by under a millimetre here
                    assert t.alt_m + ground == pytest.approx(a.alt_m, abs=0.02)
                else:
                    assert t.frame in (
                        FRAME_GLOBAL,
                        FRAME_MISSION,
                        FRAME_GLOBAL_RELATIVE_ALT,
                    )  # home, DO items, takeoff
            assert n_terrain >= len(dogleg_paths(scenario)[u.name])  # every route point, the hold and the end loiter


def test_pymavlink_reads_the_terrain_frame(folders):
    scenario, out = folders
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(out["terrain"] / f"{scenario.uavs[0].name}.waypoints"))
    frames = {loader.wp(i).frame for i in range(n)}
    assert FRAME_GLOBAL_TERRAIN_ALT in frames


def test_simulators_refuse_terrain_frame_missions_in_one_line(folders):
    scenario, out = folders
    with pytest.raises(
        FlightError, match=r"UAV1\.waypoints: item \d+: frame 10 \(above terrain\) is for the vehicle"
    ) as err:
        read_uav_mission(out["terrain"], "UAV1", scenario)
    assert "--alt-frame amsl" in str(err.value) and "\n" not in str(err.value)
