"""The ArduPlane SITL engine: binary lookup and its errors, the arrival rule, and (slow) a whole 3-UAV
flight of plateau_3uav in the real ArduPlane flight code.

The slow test needs the SITL binary (`CMPIO_ARDUPLANE`, which `.ci/run` sets) and the right to make a
network namespace; it is skipped with the reason otherwise."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flightsim.ardupilot.engine import (
    ENV_BINARY,
    SITL_GROUND_MARGIN_M,
    default_params,
    find_binary,
    ground_notes,
    near_sitl_ground,
)
from flightsim.engine import engine_named
from flightsim.errors import FlightError
from flightsim.fly import fly_plan_dir
from mission.items import NAV_WAYPOINT, Mission, MissionItem
from tests.flightsim.helpers import sitl_unavailable

ROOT = Path(__file__).resolve().parents[2]


def test_no_binary_says_how_to_get_one(monkeypatch):
    monkeypatch.delenv(ENV_BINARY, raising=False)
    with pytest.raises(FlightError, match="no ArduPlane SITL binary; give the ArduPlane SITL binary with --ardupilot"):
        find_binary(None)


def test_binary_that_is_not_executable(tmp_path, monkeypatch):
    f = tmp_path / "arduplane"
    f.write_text("not a program")
    with pytest.raises(FlightError, match=r"--ardupilot: .* is not an executable file"):
        find_binary(f)
    monkeypatch.setenv(ENV_BINARY, str(tmp_path / "missing"))
    with pytest.raises(FlightError, match=r"CMPIO_ARDUPLANE: .* is not an executable file"):
        find_binary(None)


def test_default_parameters_next_to_the_binary(tmp_path):
    exe = tmp_path / "arduplane"
    exe.write_text("")
    with pytest.raises(FlightError, match=r"plane\.parm, plane-jet\.parm were not found"):
        default_params(exe)
    (tmp_path / "params").mkdir()
    for n in ("plane.parm", "plane-jet.parm"):
        (tmp_path / "params" / n).write_text("")
    assert [p.name for p in default_params(exe)] == ["plane.parm", "plane-jet.parm"]


def test_arrival_is_the_along_track_crossing_of_the_acceptance_radius():
    from flightsim.groundstation.report import arrival_s as _arrival_s

    prev, target = np.array([0.0, 0.0, 0.0]), np.array([1000.0, 0.0, 0.0])
    t = np.arange(0.0, 30.0, 1.0)
    x = 50.0 * t  # 50 m/s along the leg, 30 m to the side
    xyz = np.column_stack([x, np.full_like(x, 30.0), np.zeros_like(x)])
    # the remaining along-track distance reaches 20 m at x = 980 m, t = 19.6 s (30 m off the track)
    assert _arrival_s(xyz, t, prev, target, 20.0) == pytest.approx(19.6)
    # never within the radius along the leg
    assert _arrival_s(xyz[:15], t[:15], prev, target, 20.0) is None
    # before the route start (t < 0) nothing counts
    assert _arrival_s(xyz, t - 25.0, prev, target, 20.0) is None


@pytest.mark.slow
@pytest.mark.skipif(bool(sitl_unavailable()), reason=sitl_unavailable() or "available")
def test_plateau_3uav_flown_in_arduplane_arrives_together(tmp_path):
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    scen_path = ROOT / "scenarios" / "plateau_3uav.toml"
    # The default planner's plan: what `cmpio run` on the README's scenario produces.
    result = plan_scenario(load_scenario(scen_path), seed=1, cooperative=True)
    assert result.feasible
    (tmp_path / "scenario.toml").write_bytes(scen_path.read_bytes())
    (tmp_path / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(tmp_path)
    # the engine flies, flightsim/fly.py checks it and writes DIR/ardupilot/ (flightsim/sitl_report.py)
    report = fly_plan_dir(tmp_path, progress=False, engine=engine_named("ardupilot", progress=False))
    sitl = tmp_path / "ardupilot"
    flight = json.loads((sitl / "flight.json").read_text())
    assert flight["engine"] == "ardupilot"
    # the ground station's pre-flight: every vehicle go, its mission read back as ArduPlane stores it
    assert all(p["go"] and p["checks"]["mission"] == "ok" for p in flight["preflight"].values()), flight["preflight"]
    # the default flight: the scenario's terrain served as SITL's ground, each vehicle its own wind
    assert all(flight["terrain_grids_served"].get(n, 0) > 0 for n in flight["preflight"]), flight[
        "terrain_grids_served"
    ]
    assert flight["wind_served"] == "per vehicle"
    res = report.result
    assert all(u.reached_target for u in res.uavs), res.failures
    for u in res.uavs:
        assert abs(u.arrival_time_s - report.planned_s[u.name]) <= 3.0, (u.name, u.arrival_time_s)
    assert res.arrival_spread_s <= 3.0
    assert not [f for f in res.failures if "came within" in f or "clearance" in f or "wind zone" in f], res.failures
    # every tlog is a real MAVLink log of its vehicle, with SYSTEM_TIME (its GPS UTC) in it
    from pymavlink import mavutil

    for name in flight["preflight"]:
        log = mavutil.mavlink_connection(str(sitl / f"{name}.tlog"))
        assert log.recv_match(type="SYSTEM_TIME") is not None
    # the JSBSim flight's files in the plan folder are the engine's own: SITL wrote none there
    assert not (tmp_path / "flight.json").exists() and not list(tmp_path.glob("*.tlog"))


class _FakeLink:
    def __init__(self):
        self.params: list[tuple[str, float]] = []

    def send_param(self, name, value):
        self.params.append((name, float(value)))


class _Msg:
    def __init__(self, typ, **kw):
        self._typ = typ
        self.__dict__.update(kw)

    def get_type(self):
        return self._typ


def _paced_vehicle():
    from types import SimpleNamespace

    from flightsim.ardupilot.worker import SitlHooks
    from flightsim.groundstation.release import HoldGeometry, ReleaseController

    hold = HoldGeometry((0.0, 0.0), 1000.0, 1, (0.0, 1000.0))
    plan = SimpleNamespace(name="UAV1", hold_seq=3, release_seq=4, run_in_s=20.0)
    v = SimpleNamespace(
        name="UAV1",
        plan=plan,
        link=_FakeLink(),
        seq=3,
        t0=500.0,
        utc_s=0.0,
        released_at=None,
        held=False,
        failure=None,
        controller=ReleaseController(hold, -20.0, 60.0, 50.0, 70.0),
        events=[],
    )
    v.event = lambda text: v.events.append(text)
    return SitlHooks({"speedup": 8, "release_speedup": 1}, {}, None), v


def test_a_vehicle_clock_runs_slow_from_shortly_before_its_release_until_it_jumps():
    from flightsim.ardupilot.worker import RELEASE_SLOW_S

    hooks, v = _paced_vehicle()
    release_s = v.t0 - 20.0
    v.utc_s = release_s - RELEASE_SLOW_S - 1.0
    hooks.position(v)
    assert v.link.params == []  # still far from the release: the job's speed-up
    v.utc_s = release_s - RELEASE_SLOW_S + 0.5
    hooks.position(v)
    assert v.link.params == [("SIM_SPEEDUP", 1.0)]
    hooks.position(v)  # asked once; not again before SITL had time to confirm
    assert len(v.link.params) == 1
    v.utc_s += 3.0  # no PARAM_VALUE came back: asked again
    hooks.position(v)
    assert v.link.params[-1] == ("SIM_SPEEDUP", 1.0) and len(v.link.params) == 2
    hooks.message(v, _Msg("PARAM_VALUE", param_id="SIM_SPEEDUP", param_value=1.0))
    v.utc_s += 3.0
    hooks.position(v)
    assert len(v.link.params) == 2  # confirmed: nothing more
    hooks.message(v, _Msg("MISSION_CURRENT", seq=4))  # the vehicle jumped to the release item
    assert v.link.params[-1] == ("SIM_SPEEDUP", 8.0)


def test_a_release_taken_late_makes_the_flight_void():
    """The SITL engine says so as a failure of its own, which the checks every engine gets take in
    (flightsim/engine.py `check`)."""
    from flightsim.ardupilot.engine import MAX_RELEASE_LATENCY_S, latency_failures

    assert latency_failures({"UAV1": 0.05, "UAV2": None}) == ()
    late = latency_failures({"UAV1": 0.05, "UAV2": MAX_RELEASE_LATENCY_S + 2.5})
    assert [cause for cause, _ in late] == ["other"]
    assert late[0][1].startswith("UAV2: the vehicle took its release 3.0 s of simulated time after")


def test_sitl_earth_shift_of_east_and_north_legs():
    import math

    from flightsim.ardupilot.engine import sitl_earth_shift_s
    from mission.items import Mission, MissionItem

    def leg(lat1, lon1, lat2, lon2):
        items = (
            MissionItem(0, 0, 0, 16, 0, 0, 0, 0, lat1, lon1, 4300.0, 1),
            MissionItem(1, 0, 0, 16, 0, 0, 0, 0, lat2, lon2, 4300.0, 1),
        )
        sched = {"legs": [{"from_seq": 0, "to_seq": 1, "mean_alt_amsl_m": 4300.0, "start_s": 0.0, "end_s": 1000.0}]}
        return sitl_earth_shift_s(Mission(items, 0.0), sched)

    # WGS84 at 34 deg N, 4.3 km: prime vertical N + h = 6 389 122 m, meridian M + h = 6 359 629 m
    east = leg(34.0, 92.0, 34.0, 92.8)
    north = leg(34.0, 92.0, 34.6, 92.0)
    assert east == pytest.approx(1000.0 * (6_378_100.0 / 6_389_122.0 - 1.0), rel=2e-3)  # -1.73 s: shorter
    assert north == pytest.approx(1000.0 * (6_378_100.0 / 6_359_629.0 - 1.0), rel=2e-2)  # +2.9 s: longer
    assert math.copysign(1.0, east) == -1.0 and north > 0


def test_items_near_or_below_home_are_named_where_sitls_flat_ground_meets_them():
    """Without terrain data SITL's ground is flat at the home altitude: a waypoint over a valley below
    home is flown into it (crossing_6uav's E08 at -5.7 m touched down and rolled for 20 s). Frame 3 is
    above home, frame 0 AMSL; items without a position (speed commands) are skipped; a vehicle that
    was served the terrain gets no note."""

    def item(seq, frame, command, lat, alt):
        return MissionItem(seq, 0, frame, command, 0, 0, 0, 0, lat, 92.0 if lat else 0.0, alt, 1)

    home = item(0, 0, NAV_WAYPOINT, 34.0, 4123.0)
    items = (
        home,
        item(1, 3, NAV_WAYPOINT, 34.01, 276.0),
        item(2, 2, 178, 0.0, 0.0),  # DO_CHANGE_SPEED: no position, alt 0
        item(3, 3, NAV_WAYPOINT, 34.02, -5.7),
        item(4, 0, NAV_WAYPOINT, 34.03, 4123.0 + SITL_GROUND_MARGIN_M - 1.0),  # AMSL, 19 m above home
        item(5, 0, NAV_WAYPOINT, 34.04, 4123.0 + SITL_GROUND_MARGIN_M + 1.0),
    )
    mission = Mission(items, 4123.0)
    assert near_sitl_ground(mission) == [(3, pytest.approx(-5.7)), (4, pytest.approx(19.0))]
    from types import SimpleNamespace

    def uav(m):
        return SimpleNamespace(name="E08", mission=m)

    (note,) = ground_notes([uav(mission)])
    assert note.startswith("E08: item 3 at -5.7 m, item 4 at +19.0 m above home")
    assert ground_notes([uav(Mission(items[:3], 4123.0))]) == ()
    # served the terrain, SITL's ground there is the real one: no note
    assert ground_notes([uav(mission)], {"E08": 56}) == ()
    assert len(ground_notes([uav(mission)], {"E08": 0})) == 1


def test_a_wrong_binary_leaves_the_last_sitl_flight_in_place(tmp_path):
    """The inputs are checked before anything is replaced: a wrong --ardupilot, or a binary without
    ArduPilot's default parameters beside it, is a one-line error and DIR/ardupilot/ stays as it was."""
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    scen = ROOT / "scenarios" / "plateau_3uav.toml"
    result = plan_scenario(load_scenario(scen), seed=1, cooperative=True)
    (tmp_path / "scenario.toml").write_bytes(scen.read_bytes())
    (tmp_path / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(tmp_path)
    last = tmp_path / "ardupilot"
    last.mkdir()
    (last / "flight.json").write_text('{"the": "last SITL flight"}')
    exe = tmp_path / "bin" / "arduplane"
    exe.parent.mkdir()
    exe.write_text("#!/bin/sh\nexit 1\n")
    exe.chmod(0o755)
    for binary in (tmp_path / "missing", exe):
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "cmpio.cli",
                "fly",
                str(tmp_path),
                "--engine",
                "ardupilot",
                "--ardupilot",
                str(binary),
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
        )
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert (last / "flight.json").read_text() == '{"the": "last SITL flight"}'
        assert not list(tmp_path.glob(".ardupilot-new-*"))


@pytest.mark.slow
@pytest.mark.skipif(bool(sitl_unavailable()), reason=sitl_unavailable() or "available")
def test_layered_plateau_flown_in_the_served_layered_wind_arrives_together(tmp_path):
    """SITL's world served per vehicle: each vehicle's wind follows the layered forecast as it climbs
    (SIM_WIND_* sent many times, not once), over the scenario's terrain, and the UAVs still arrive
    within the scenario's 3 s."""
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    scen_path = ROOT / "scenarios" / "layered_plateau.toml"
    result = plan_scenario(load_scenario(scen_path), seed=1, cooperative=True)
    assert result.feasible
    (tmp_path / "scenario.toml").write_bytes(scen_path.read_bytes())
    (tmp_path / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(tmp_path)
    report = fly_plan_dir(tmp_path, progress=False, engine=engine_named("ardupilot", speedup=8, progress=False))
    flight = json.loads((tmp_path / "ardupilot" / "flight.json").read_text())
    names = list(flight["preflight"])
    assert flight["wind_served"] == "per vehicle"
    # a climb of ~400 m through the layers changes the wind by several m/s: many sends, not one
    assert all(flight["wind_params_sent"].get(n, 0) > 20 for n in names), flight["wind_params_sent"]
    assert all(flight["terrain_grids_served"].get(n, 0) > 0 for n in names), flight["terrain_grids_served"]
    # the boot value is the wind at the launch point, with SITL's altitude profile switched off
    boot = (tmp_path / "ardupilot" / names[0] / "sitl-overrides.parm").read_text()
    assert "SIM_WIND_T 1\n" in boot and "SIM_WIND_SPD 0\n" not in boot
    res = report.result
    assert all(u.reached_target for u in res.uavs), res.failures
    assert res.arrival_spread_s <= 3.0, res.failures
    assert not [f for f in res.failures if "wind zone" in f], res.failures
