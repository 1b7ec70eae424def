"""The hold start: each UAV begins on its hold circle at a drawn phase, the ground-station phase lock
releases it at its gate, and it reaches its route start S at t = 0 on the route clock."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from flightsim.fly import fly_plan_dir
from mission.reader import read_schedule
from tests.flightsim.helpers import flat_toml, write_plan


@pytest.fixture(scope="module")
def held(tmp_path_factory):
    d = write_plan(tmp_path_factory.mktemp("hold"), "flat1", flat_toml(1))
    report = fly_plan_dir(d, progress=False, seed=2, loiter_check_s=10.0)
    return d, report


def test_starts_on_the_hold_circle_and_reaches_the_route_start_at_t0(held):
    d, report = held
    sched = read_schedule(d / "UAV1.schedule.json")
    st = sched["start"]
    data = np.loadtxt(d / "UAV1.trajectory.csv", delimiter=",", skiprows=1)
    t, xy = data[:, 0], data[:, 1:3]
    lap_s = 2 * math.pi * st["hold_radius_m"] / sched["legs"][0]["speed_tas_mps"]
    assert -5.6 * lap_s < t[0] < -4.4 * lap_s  # 4.5 + U(0, 1) laps of hold
    r0 = math.dist(xy[0], st["hold_centre_m"][:2])
    assert r0 == pytest.approx(st["hold_radius_m"], abs=2.0)
    assert int(data[0, 15]) == st["hold_seq"]
    flight = json.loads((d / "flight.json").read_text())
    assert flight["engine"] == "jsbsim"
    rel = flight["releases"]["UAV1"]
    assert rel["released_s"] == pytest.approx(-st["run_in_s"], abs=1.5)
    s_row = next(w for w in flight["waypoint_times"]["UAV1"] if w["seq"] == st["route_start_seq"])
    assert abs(s_row["flown_s"]) < 1.0  # the route start is on time
    assert report.passed, report.result.failures


def test_same_seed_same_start_other_seed_other_phase(held, tmp_path):
    d, _ = held
    first = (d / "UAV1.trajectory.csv").read_bytes()
    fly_plan_dir(d, progress=False, seed=2, loiter_check_s=10.0)
    assert (d / "UAV1.trajectory.csv").read_bytes() == first
    fly_plan_dir(d, progress=False, seed=3, loiter_check_s=10.0)
    other = (d / "UAV1.trajectory.csv").read_bytes()
    assert other.splitlines()[1] != first.splitlines()[1]
