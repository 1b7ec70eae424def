"""The ArduPlane SITL engine: binary lookup and its errors, the arrival rule, and (slow) a whole 3-UAV
flight of plateau_3uav in the real ArduPlane flight code.

The slow test needs the SITL binary (`CMPIO_ARDUPLANE`, which `.ci/run` sets) and the right to make a
network namespace; it is skipped with the reason otherwise."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from flightsim.ardupilot.engine import ENV_BINARY, _arrival_s, default_params, find_binary, fly_sitl
from flightsim.errors import FlightError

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


def _sitl_available() -> str:
    exe = os.environ.get(ENV_BINARY)
    if not exe or not Path(exe).is_file():
        return f"no ArduPlane SITL binary ({ENV_BINARY} is not set to a file)"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare or ip is missing"
    flag = "-n" if os.geteuid() == 0 else "-rn"
    if subprocess.run(["unshare", flag, "true"], capture_output=True).returncode != 0:
        return "cannot create a network namespace here"
    return ""


@pytest.mark.slow
@pytest.mark.skipif(bool(_sitl_available()), reason=_sitl_available() or "available")
def test_plateau_3uav_flown_in_arduplane_arrives_together(tmp_path):
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.scenario import load_scenario

    scen_path = ROOT / "scenarios" / "plateau_3uav.toml"
    result = plan_scenario(load_scenario(scen_path), algorithm="cm-pio", seed=1, cooperative=True)
    assert result.feasible
    (tmp_path / "scenario.toml").write_bytes(scen_path.read_bytes())
    (tmp_path / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(tmp_path)
    report = fly_sitl(tmp_path, find_binary(None), progress=False)
    flight = json.loads((tmp_path / "flight.json").read_text())
    assert flight["engine"] == "ardupilot"
    # the vehicles kept exactly the uploaded missions
    job_result = json.loads((tmp_path / "ardupilot" / "result.json").read_text())
    for name, items in job_result["readback"].items():
        lines = (tmp_path / f"{name}.waypoints").read_text().splitlines()[1:]
        assert len(items) == len(lines)
        for got, line in zip(items[1:], lines[1:], strict=True):
            f = line.split("\t")
            assert int(got[2]) == int(f[3])  # command
            assert got[7] == pytest.approx(float(f[8]), abs=1e-7) and got[8] == pytest.approx(float(f[9]), abs=1e-7)
    res = report.result
    assert all(u.reached_target for u in res.uavs), res.failures
    for u in res.uavs:
        assert abs(u.arrival_time_s - report.planned_s[u.name]) <= 3.0, (u.name, u.arrival_time_s)
    assert res.arrival_spread_s <= 3.0
    assert not [f for f in res.failures if "came within" in f or "clearance" in f or "wind zone" in f], res.failures
    # every tlog is a real MAVLink log of its vehicle
    for name in job_result["readback"]:
        assert (tmp_path / f"{name}.tlog").stat().st_size > 10_000
    # the replay and the figures read the SITL flight like a JSBSim one (finite trajectories)
    from flightsim.figures import write_figures
    from flightsim.replay import write_replay

    assert write_replay(tmp_path).stat().st_size > 100_000
    assert len(write_figures(tmp_path)) >= 5
