"""The hold start: each UAV begins on its hold circle at a drawn phase, the ground-station phase lock
releases it at its gate, and it reaches its route start S at t = 0 on the route clock."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")

from flightsim.errors import FlightError
from flightsim.flight_inputs import load_flight_scenario
from flightsim.fly import fly_plan_dir
from flightsim.groundstation.release import ReleaseController
from flightsim.jsbsim_engine import HOLD_LAPS, _hold_start
from flightsim.navigator import HoldStart
from mission.reader import read_schedule
from planner.files.folder import as_folder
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
    gate_s = -st["run_in_s"]
    assert gate_s - 5.6 * lap_s < t[0] < gate_s - 4.4 * lap_s  # 4.5 + U(0, 1) laps of hold before the gate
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


def _long_run_in(d, run_in_m: float) -> tuple:
    """UAV1's schedule with its run-in made `run_in_m` long (at the first leg's speed), and the scenario."""
    sched = read_schedule(d / "UAV1.schedule.json")
    start = dict(sched["start"], run_in_s=run_in_m / sched["legs"][0]["speed_tas_mps"])
    return load_flight_scenario(as_folder(d, FlightError)), dict(sched, start=start)


def _lock_error_s(hs: HoldStart, dt_s: float = 0.1) -> float | None:
    """A kinematic hold from the drawn start (on the circle, the commanded TAS flown at once, still air)
    under the ground station's phase lock: its release error, or None if it never released within two
    laps after the gate time (the navigator's HOLD_TIMEOUT_LAPS)."""
    g = hs.geometry
    rc = ReleaseController(g, hs.gate_time_s, hs.nominal_tas_mps, hs.min_tas_mps, hs.max_tas_mps)
    bearing, v, t = hs.phase_rad, hs.nominal_tas_mps, hs.start_time_s
    end_s = hs.gate_time_s + 2.0 * 2.0 * math.pi * g.radius_m / hs.nominal_tas_mps
    while t < end_s:
        x = g.centre_xy_m[0] + g.radius_m * math.sin(bearing)
        y = g.centre_xy_m[1] + g.radius_m * math.cos(bearing)
        cmd = rc.update(t, x, y, v)
        if cmd.release:
            return rc.release_error_s
        v = cmd.speed_tas_mps or v
        bearing += g.direction * v * dt_s / g.radius_m
        t += dt_s
    return None


def test_the_drawn_hold_is_counted_from_the_gate_not_the_route_start(held):
    # A 9000 m run-in (the hold placement's longest, 6 x 1500 m) takes about two laps: counted from the
    # route start, the drawn 4.5-5.5 laps left only 2.5-3.5 before the gate.
    scenario, sched = _long_run_in(held[0], 9000.0)
    for seed in range(200):
        hs = _hold_start(scenario, sched, np.random.default_rng(seed))
        lap_s = 2 * math.pi * hs.geometry.radius_m / hs.nominal_tas_mps
        assert hs.gate_time_s == -sched["start"]["run_in_s"]
        laps = (hs.gate_time_s - hs.start_time_s) / lap_s
        assert HOLD_LAPS <= laps <= HOLD_LAPS + 1.0, seed


def test_the_phase_lock_reaches_the_gate_on_time_after_a_long_run_in(held):
    # A 12000 m run-in (a crowded launch's 6 x run_in_m with run_in_m = 2000 m; 2.7 laps): counted from the
    # route start, 14 of these 100 starts were released 1.4-11.9 s off their gate time. (At 9000 m this
    # hold's 40-60 m/s band still made it by shortening the settle; plateau_3uav's narrower one did not.)
    scenario, sched = _long_run_in(held[0], 12000.0)
    errors = [_lock_error_s(_hold_start(scenario, sched, np.random.default_rng(seed))) for seed in range(100)]
    late = [(seed, e) for seed, e in enumerate(errors) if e is None or abs(e) > 1.0]
    assert not late, f"{len(late)} late (seed, error s): {late}"
