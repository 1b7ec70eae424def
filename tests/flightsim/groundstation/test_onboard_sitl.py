"""ArduPlane SITL flies plateau_3uav with the on-board scripts and a silent ground after the start."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from flightsim.ardupilot.engine import ENV_BINARY
from tests.flightsim.helpers import sitl_unavailable

ROOT = Path(__file__).resolve().parents[3]


def _fly(plan_dir: Path, work: Path, wind: dict | None = None, what: str = "", lead_s: float = 600.0) -> dict:
    from tests.flightsim.groundstation.sitl_onboard import make_job

    job = make_job(plan_dir, Path(os.environ[ENV_BINARY]), work, speedup=8, lead_s=lead_s, wind=wind)
    flag = "-n" if os.geteuid() == 0 else "-rn"
    inner = f"ip link set lo up && exec {sys.executable} -m tests.flightsim.groundstation.sitl_onboard {what} {job}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run(["unshare", flag, "sh", "-c", inner], cwd=ROOT, env=env, timeout=3000, check=False)
    name = {"": "result.json", "--prearm": "prearm.json", "--gps-loss": "gps_loss.json"}[what]
    return json.loads((work / name).read_text())


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    from click.testing import CliRunner

    from cmpio.cli import cli
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    d = tmp_path_factory.mktemp("plateau_onboard")
    scen = ROOT / "scenarios" / "plateau_3uav.toml"
    result = plan_scenario(load_scenario(scen), seed=1, cooperative=True)
    (d / "scenario.toml").write_bytes(scen.read_bytes())
    (d / "plan.json").write_text(json.dumps(result.to_dict()))
    r = CliRunner().invoke(cli, ["mission", str(d), "--onboard"])
    assert r.exit_code == 0, r.output
    return d


@pytest.mark.slow
@pytest.mark.skipif(bool(sitl_unavailable()), reason=sitl_unavailable() or "available")
def test_plateau_3uav_onboard_timing_with_the_link_silent(plan_dir, tmp_path):
    res = _fly(plan_dir, tmp_path / "calm")
    assert "error" not in res, res.get("error")
    assert res["refused_writes"] == 0  # the ground never tried to send after the start was set
    for name, u in res["uavs"].items():
        assert any("released" in t for t in u["texts"]), (name, u["texts"])
        assert u["error_s"] is not None and abs(u["error_s"]) <= 3.0, (name, u)
    arrivals = [u["arrived_s"] for u in res["uavs"].values()]
    assert max(arrivals) - min(arrivals) <= 3.0
    from tests.flightsim.groundstation.sitl_onboard import separation

    for pair, d in separation(tmp_path / "calm").items():  # the scenario's rules: 500 m, then 100 m
        assert d["early_m"] >= 500.0 and d["late_m"] >= 100.0, (pair, d)


@pytest.mark.slow
@pytest.mark.skipif(bool(sitl_unavailable()), reason=sitl_unavailable() or "available")
def test_prearm_in_sitl(plan_dir, tmp_path):
    res = _fly(plan_dir, tmp_path / "prearm", what="--prearm")
    assert "error" not in res, res.get("error")
    armed, texts = res["no_start"]
    assert not armed and "PreArm: CMT: no start (CMT_WEEK/CMT_TOW)" in texts
    armed, texts = res["past"]
    assert not armed and any("s in the past" in t for t in texts)
    assert res["valid"][0]


@pytest.mark.slow
@pytest.mark.skipif(bool(sitl_unavailable()), reason=sitl_unavailable() or "available")
def test_gps_lost_over_the_gate_keeps_holding_in_sitl(plan_dir, tmp_path):
    res = _fly(plan_dir, tmp_path / "gps", what="--gps-loss", lead_s=400.0)
    assert "error" not in res, res.get("error")
    texts = [t for _, t in res["texts"]]
    assert any("GPS time lost: holding, no release" in t for t in texts), texts
    assert any("release missed" in t for t in texts), texts
    assert not any("released" in t for t in texts)
    assert res["seq_end"] == res["hold_seq"]  # 120 s after the GPS came back: still on its hold
