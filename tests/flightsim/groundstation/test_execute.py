"""`cmpio execute` end to end against test doubles of ArduPlane (fake_plane.py) over real UDP sockets:
pre-flight and its no-go cases, the release at the gate and the common arrival, and the command line's
errors; in the slow suite (a minute or two each) a shared router link, a link gone quiet, a vehicle
lost and an operator abort."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from flightsim.errors import FlightError
from flightsim.groundstation.execute import ExecuteOptions, execute, parse_links
from flightsim.groundstation.fleet import FleetOptions
from flightsim.groundstation.fleet_plan import load_fleet_plan
from tests.flightsim.groundstation.fake_plane import LOITER, FakePlane

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    d = tmp_path_factory.mktemp("plan")
    scen = ROOT / "scenarios" / "plateau_3uav.toml"
    result = plan_scenario(load_scenario(scen), seed=1, cooperative=True)
    assert result.feasible
    (d / "scenario.toml").write_bytes(scen.read_bytes())
    (d / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(d)
    return d


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _planes(fleet, ports, **faults) -> list[FakePlane]:
    planes = []
    for u, port in zip(fleet.uavs, ports, strict=True):
        home = u.mission.items[0]
        kw = faults.get(u.name, {})
        p = FakePlane(
            f"udpout:127.0.0.1:{port}",
            kw.pop("sysid", u.sysid),
            fleet.scenario.origin,
            (home.lat_deg, home.lon_deg, u.mission.home_alt_amsl_m),
            u.runway_heading_deg,
            dict(u.parm),
            **kw,
        )
        p.start()
        planes.append(p)
    return planes


def _fly(plan_dir, tmp_path, shared=False, faults=None, fleet_opts=None, during=None, **opts):
    """Fly the plan on fake planes; `during(fleet, planes)` runs when the operation starts."""
    fleet = load_fleet_plan(plan_dir)
    ports = [_free_port()] * len(fleet.uavs) if shared else [_free_port() for _ in fleet.uavs]
    conns = {u.name: f"udpin:127.0.0.1:{p}" for u, p in zip(fleet.uavs, ports, strict=True)}
    planes = _planes(fleet, ports, **(faults or {}))
    fo = FleetOptions(hold_laps=4.0, loiter_check_s=20.0, link_lost_s=4.0, max_wall_s=300.0, **(fleet_opts or {}))
    try:
        report = execute(
            fleet,
            conns,
            # the fakes run their own simulated clocks, as SITL does: they agree on stamps, not instants
            ExecuteOptions(fleet=fo, identify_timeout_s=5.0, max_clock_skew_s=600.0, **opts),
            tmp_path / "exec",
            say=lambda s: None,
            on_fleet=None if during is None else (lambda f: during(f, planes)),
        )
    finally:
        for p in planes:
            p.halt()
    return report, planes


def test_the_fleet_is_released_at_its_gates_and_arrives_together(plan_dir, tmp_path):
    # UAV3 reboots on the ground while UAV1 launches: its mission is read back again and it flies
    def reboot_uav3(fleet, planes):
        def later():
            while not fleet.vehicles[0].armed:
                time.sleep(0.02)
            planes[2].reboot()

        threading.Thread(target=later, daemon=True).start()

    report, _ = _fly(plan_dir, tmp_path, during=reboot_uav3)
    assert report.go, report.table()
    texts = [e for _, e in report.data["vehicles"]["UAV3"]["events"]]
    assert "rebooted on the ground: its mission is read back again before its launch" in texts, texts
    assert "after its reboot the mission reads back as the file's: still go" in texts
    res = report.result
    assert res is not None and res.passed, res.failures
    for u in res.uavs:
        assert abs(u.arrival_error_s) <= 2.0, (u.name, u.arrival_error_s)
    assert res.arrival_spread_s <= 1.5
    data = json.loads((tmp_path / "exec" / "execution.json").read_text())
    assert data["passed"] and data["go"] and data["engine"] == "execute"
    for name, v in data["vehicles"].items():
        assert v["released_utc_s"] is not None and v["arrived_utc_s"] is not None, name
        assert abs(v["release_error_s"]) <= 3.0  # the release limit (max_release_error_s)
        assert data["preflight"][name]["checks"]["mission"] == "ok"
    # every vehicle's tlog holds its own telemetry with its GPS UTC, and the commands sent to it
    from pymavlink import mavutil

    for u in res.uavs:
        log = mavutil.mavlink_connection(str(tmp_path / "exec" / f"{u.name}.tlog"))
        types = set()
        while (m := log.recv_match()) is not None:
            types.add(m.get_type())
        assert {"SYSTEM_TIME", "GLOBAL_POSITION_INT", "MISSION_SET_CURRENT", "COMMAND_LONG"} <= types
        assert (tmp_path / "exec" / f"{u.name}.trajectory.csv").is_file()


@pytest.mark.slow
def test_vehicles_behind_one_router_port_are_told_apart_by_sysid(plan_dir, tmp_path):
    report, _ = _fly(plan_dir, tmp_path, shared=True)
    assert report.result is not None and report.result.passed, report.table()


def test_a_vehicle_with_another_sysid_is_refused_before_anything_is_sent(plan_dir, tmp_path):
    report, planes = _fly(plan_dir, tmp_path, faults={"UAV2": {"sysid": 7}})
    assert not report.go and report.result is None
    text = report.table()
    assert "UAV2: link: UAV2: no heartbeat from sysid 2" in text and "sysid 7 answered there" in text
    assert not {"PARAM_SET", "MISSION_COUNT", "COMMAND_LONG"} & set(planes[1].received_types)
    assert not any(p.armed for p in planes)  # nothing is armed unless every vehicle is go
    assert json.loads((tmp_path / "exec" / "execution.json").read_text())["go"] is False


def test_a_mission_that_reads_back_differently_is_no_go(plan_dir, tmp_path):
    report, planes = _fly(plan_dir, tmp_path, faults={"UAV1": {"mutate_seq": 6}})
    assert not report.go
    assert "UAV1: mission: item 6 reads back differently" in report.table()
    assert not any(p.armed for p in planes)


@pytest.mark.slow
def test_a_link_gone_quiet_is_reported_and_taken_up_again(plan_dir, tmp_path):
    # UAV3's link is silent for 5 wall seconds (about 200 simulated) once it flies its route; its own
    # failsafe is off (FS_GCS_ENABL 0): it flies on, and the ground station takes it up again.
    def quiet_after_release(fleet, planes):
        def later():
            while fleet.vehicles[2].released_at is None:
                time.sleep(0.05)
            time.sleep(1.0)
            planes[2].go_quiet(8.0)

        threading.Thread(target=later, daemon=True).start()

    report, _ = _fly(plan_dir, tmp_path, during=quiet_after_release)
    v = report.data["vehicles"]["UAV3"]
    texts = [e for _, e in v["events"]]
    assert v["link_lost_events"] == 1
    assert any(t.startswith("link lost: silent for") and "FS_GCS_ENABL 0" in t for t in texts), texts
    assert any(t.startswith("link back") for t in texts)
    assert v["arrived_utc_s"] is not None


@pytest.mark.slow
def test_a_vehicle_lost_for_good_does_not_hold_the_others(plan_dir, tmp_path):
    def kill_uav2_after_the_releases(fleet, planes):
        def killer():
            while not all(v.released_at for v in fleet.vehicles):
                time.sleep(0.05)
            time.sleep(1.0)
            planes[1].kill()

        threading.Thread(target=killer, daemon=True).start()

    t = time.monotonic()
    report, _ = _fly(plan_dir, tmp_path, during=kill_uav2_after_the_releases)
    wall = time.monotonic() - t
    res = report.result
    by = {u.name: u for u in res.uavs}
    assert by["UAV1"].arrival_time_s is not None and by["UAV3"].arrival_time_s is not None
    assert by["UAV2"].arrival_time_s is None
    assert any("UAV2: link lost" in f for f in res.failures), res.failures
    assert report.data["survivors_spread_s"] <= 1.5
    assert wall < 200  # judged in the survivors' time, not held to the limit by the lost one


@pytest.mark.slow
def test_an_operator_abort_puts_the_released_vehicles_in_loiter(plan_dir, tmp_path):
    def abort_after_release(fleet, planes):
        def aborter():
            while not any(v.released_at for v in fleet.vehicles):
                time.sleep(0.02)
            fleet.abort()

        threading.Thread(target=aborter, daemon=True).start()

    report, planes = _fly(plan_dir, tmp_path, during=abort_after_release)
    assert report.data["aborted"] and not report.passed
    by = report.data["vehicles"]
    released = [n for n, v in by.items() if v["released_utc_s"] is not None]
    assert released and all(by[n]["put_in_loiter"] for n in released)
    for p, (_name, v) in zip(planes, by.items(), strict=True):
        assert (p.mode == LOITER) == bool(v["put_in_loiter"])
    assert "ABORTED by the operator" in report.table()


def test_links_from_options_and_a_toml_file(tmp_path):
    f = tmp_path / "links.toml"
    f.write_text('[links]\nUAV1 = "udpin:0.0.0.0:14551"\nUAV2 = "tcp:10.0.0.2:5760"\n')
    got = parse_links(("UAV2=/dev/ttyUSB0,57600",), f, ["UAV1", "UAV2"])
    assert got == {"UAV1": "udpin:0.0.0.0:14551", "UAV2": "/dev/ttyUSB0,57600"}
    with pytest.raises(FlightError, match="no link for UAV2"):
        parse_links(("UAV1=udpin:0.0.0.0:1",), None, ["UAV1", "UAV2"])
    with pytest.raises(FlightError, match="UAV9 is not a UAV of this plan"):
        parse_links(("UAV9=udpin:0.0.0.0:1",), None, ["UAV1"])
    with pytest.raises(FlightError, match="expected NAME=CONNECTION"):
        parse_links(("UAV1",), None, ["UAV1"])


def _cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cmpio.cli", *args], capture_output=True, text=True, cwd=cwd or ROOT, timeout=120
    )


def test_execute_command_line_errors_are_one_line(plan_dir, tmp_path):
    r = _cli("execute", str(plan_dir), "--yes")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no link for UAV1, UAV2, UAV3" in r.stderr
    r = _cli("execute", str(plan_dir), "--link", "UAV1=udpin:127.0.0.1:1", "--link", "UAV2=x", "--link", "UAV3=y")
    assert r.returncode == 2 and "no terminal to confirm the launch on; pass --yes" in r.stderr
    r = _cli("execute", str(tmp_path / "nothing"), "--yes")
    assert r.returncode == 2 and "no such plan folder" in r.stderr


def test_a_vehicle_is_judged_from_its_arming_on():
    """Parked on its launch site before it is armed, a vehicle is not in the air: its earlier rows
    (a neighbour's climb-out passing it) are left out of the checks."""
    from flightsim.groundstation.fleet import SAMPLE_COLUMNS, FleetVehicle

    v = FleetVehicle(plan=None, link=None, origin=None)
    v.rows = [(float(t), *([0.0] * (SAMPLE_COLUMNS - 1))) for t in range(10)]
    assert v.samples()["utc_s"].tolist() == list(range(10))
    assert v.samples(since_utc_s=6.0)["utc_s"].tolist() == [6.0, 7.0, 8.0, 9.0]
    assert v.samples(since_utc_s=None)["wp_seq"].size == 10
