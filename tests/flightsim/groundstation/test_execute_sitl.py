"""`cmpio execute` on ArduPlane SITL vehicles started as an operator starts them (sitl_fleet.py), handed
only their connection strings (slow: a few minutes each; skipped without the SITL binary or the right
to make a network namespace).

1. Three kinds of link in one flight — a direct TCP link, MAVProxy as a router (`--master tcp:...
   --out udp:...`), and a relay that drops 10 % of the packets and delays the rest by 200 ms — with
   SITL's wind 2 m/s and 20 deg off the scenario's forecast: schedule keeping (on by default) answers
   it; every UAV within ±3 s of its planned arrival.
2. A link that goes silent for 12 s of wall time (60 s of the vehicles' time) mid-route, and another
   vehicle lost mid-route (its arduplane process killed): the first is reported lost and taken up
   again, the survivors are flown and judged in their own time, the report says what happened to the
   lost one.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.flightsim.helpers import sitl_unavailable

ROOT = Path(__file__).resolve().parents[3]
HARNESS = ROOT / "tests" / "flightsim" / "groundstation" / "sitl_fleet.py"
SPEEDUP = 5


pytestmark = [pytest.mark.slow, pytest.mark.skipif(bool(sitl_unavailable()), reason=sitl_unavailable() or "available")]


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("plan")
    r = subprocess.run(
        [sys.executable, "-m", "cmpio.cli", "plan", str(ROOT / "scenarios" / "plateau_3uav.toml"), "--out", str(d)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    return d


def _fly(plan_dir: Path, out: Path, *harness_args: str) -> tuple[dict, str, float]:
    args = [sys.executable, str(HARNESS), str(plan_dir), "--binary", os.environ["CMPIO_ARDUPLANE"]]
    args += ["--out", str(out), "--speedup", str(SPEEDUP), *harness_args]
    inner = " ".join(f"'{a}'" for a in args)
    t = time.monotonic()
    r = subprocess.run(
        ["unshare", "-n", "sh", "-c", f"ip link set lo up && {inner}"], capture_output=True, text=True, timeout=2400
    )
    wall = time.monotonic() - t
    ex = out / "execution.json"
    cmpio_out = (out / "cmpio.out").read_text(errors="replace") if (out / "cmpio.out").is_file() else ""
    assert ex.is_file(), (r.stdout, r.stderr, cmpio_out[-2000:])
    return json.loads(ex.read_text()), r.stdout + cmpio_out[-3000:], wall


def test_three_kinds_of_link_and_a_wind_off_the_forecast(plan_dir, tmp_path):
    data, log, _ = _fly(plan_dir, tmp_path / "exec", "--via", "UAV1=direct,UAV2=mavproxy,UAV3=lossy", "--wind", "2@20")
    assert data["go"], data["preflight"]
    assert all(p["checks"]["mission"] == "ok" for p in data["preflight"].values())
    assert data["preflight"]["UAV3"]["conn"].startswith("udpin:")  # behind the lossy relay
    for u in data["uavs"]:
        assert u["arrival_error_s"] is not None and abs(u["arrival_error_s"]) <= 3.0, (u, log)
    assert data["arrival_spread_s"] <= 3.0, log
    assert not [f for f in data["failures"] if "came within" in f], data["failures"]
    assert data["passed"], (data["failures"], log)
    assert "relay UAV3: passed" in log and "dropped" in log


def test_a_link_gone_quiet_and_a_vehicle_lost_mid_route(plan_dir, tmp_path):
    ways = "UAV1=relay,UAV2=relay,UAV3=direct"
    quiet, lost = "UAV1@8:12", "UAV2@10"  # from mission item 8 for 12 s of wall time; killed at item 10
    data, log, wall = _fly(
        plan_dir, tmp_path / "exec", "--via", ways, "--silence", quiet, "--kill", lost, "--extra=--link-lost=5"
    )
    v = data["vehicles"]
    assert "silenced at item" in log and "killed UAV2" in log, log
    assert v["UAV1"]["link_lost_events"] >= 1
    texts1 = [e for _, e in v["UAV1"]["events"]]
    assert any(t.startswith("link lost") for t in texts1) and any(t.startswith("link back") for t in texts1)
    by = {u["name"]: u for u in data["uavs"]}
    assert by["UAV2"]["arrival_time_s"] is None
    assert any(f.startswith("UAV2: link lost") for f in data["failures"]), data["failures"]
    for name in ("UAV1", "UAV3"):
        assert abs(by[name]["arrival_error_s"]) <= 3.0, (name, by[name], log)
    assert data["survivors_spread_s"] <= 3.0
    assert data["ended"] == "every vehicle done"  # not held open by the lost vehicle's frozen clock
    assert wall < 1800
