"""fly_plan_dir end to end on plan folders written by mission.export (no planner): outputs, Monte Carlo."""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from flightsim.fly import fly_plan_dir
from flightsim.outputs import TRAJECTORY_COLUMNS
from tests.flightsim.helpers import flat_toml, write_plan

COLUMNS = (
    "t_s,x_m,y_m,z_m,lat_deg,lon_deg,alt_msl_m,roll_deg,pitch_deg,yaw_deg,airspeed_mps,groundspeed_mps,"
    "wind_east_mps,wind_north_mps,wind_up_mps,wp_seq,height_above_terrain_m"
)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    root = tmp_path_factory.mktemp("fly")
    d = write_plan(root, "flat3", flat_toml(3, spacing_m=6000.0))
    report = fly_plan_dir(d, progress=False, seed=3)
    return d, report


@pytest.mark.slow
def test_plan_folder_flies_to_the_schedule_and_passes(flown):
    d, report = flown
    assert report.passed, report.result.failures
    flight = json.loads((d / "flight.json").read_text())
    assert flight["passed"] is True and flight["failures"] == []
    assert flight["plan_sha256"] == hashlib.sha256((d / "plan.json").read_bytes()).hexdigest()
    assert [p.keys() >= {"a", "b", "min_early_m", "min_late_m"} for p in flight["pairs"]] == [True] * 3
    planned = max(json.loads((d / f"UAV{i}.schedule.json").read_text())["arrival_time_s"] for i in (1, 2, 3))
    for u in flight["uavs"]:
        assert u.keys() >= {
            "name",
            "arrival_time_s",
            "reached_target",
            "min_clearance_m",
            "time_in_wind_zones_s",
            "cross_track_error_m",
            "altitude_error_m",
            "airspeed_error_mps",
        }
        assert u["reached_target"] and abs(u["arrival_time_s"] - planned) < 1.0
    assert flight["arrival_spread_s"] <= 1.0
    assert flight["reference_time_source"] == "schedule"
    assert "PASSED" in report.table()


@pytest.mark.slow
def test_trajectory_csv_has_exactly_the_replay_columns_at_10_hz(flown):
    d, _ = flown
    assert ",".join(TRAJECTORY_COLUMNS) == COLUMNS
    lines = (d / "UAV1.trajectory.csv").read_text().splitlines()
    assert lines[0] == COLUMNS
    data = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert data.shape[1] == 17
    assert np.allclose(np.diff(data[:, 0]), 0.1)
    assert np.all(data[:, 16] > 200.0)  # height above the flat plateau
    assert np.allclose(data[:, 6] - 4000.0, data[:, 3], atol=1e-3)  # z is altitude above the base


@pytest.mark.slow
def test_tlog_per_uav_with_its_own_sysid(flown):
    from pymavlink import mavutil

    d, _ = flown
    for i in (1, 2, 3):
        log = mavutil.mavlink_connection(str(d / f"UAV{i}.tlog"))
        m = log.recv_match(type="GLOBAL_POSITION_INT")
        assert m is not None and m.get_srcSystem() == i


@pytest.mark.slow
def test_same_seed_same_bytes_and_monte_carlo(tmp_path):
    d = write_plan(tmp_path, "flat2", flat_toml(2, spacing_m=8000.0))
    fly_plan_dir(d, progress=False, seed=5)
    first = {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.suffix in (".csv", ".tlog", ".json")}
    rep = fly_plan_dir(d, progress=False, seed=5, runs=3)
    again = {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.suffix in (".csv", ".tlog", ".json")}
    for name, data in first.items():
        if name != "flight.json":  # flight.json now also holds the Monte Carlo summary
            assert again[name] == data, name
    mc = json.loads((d / "flight.json").read_text())["monte_carlo"]
    assert mc["runs"] == 3 and mc["failed_runs"] == 0 and mc["schedule_keeping"] is False
    assert rep.monte_carlo == mc
    assert "Monte Carlo 3 runs" in rep.table()
    assert (d / "monte_carlo.csv").is_file() and (d / "figures" / "monte_carlo.png").is_file()
