"""Interop: MAVProxy (headless, `wp load`) uploads a generated mission to a small test vehicle over
loopback TCP, and the vehicle receives exactly the file's items.

MAVProxy is an optional test dependency: the test is skipped only when it is not installed.
On the wire lat/lon are degE7 integers and params float32; MAVProxy truncates lat/lon to degE7
(int(), not round), so positions are compared to within one degE7 unit (about 1 cm).
"""

from __future__ import annotations

import importlib.util
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mission.export import export_missions
from mission.reader import read_mission
from tests.mission.fake_vehicle import FakeVehicle
from tests.mission.plans import PAPER_TOML, dogleg_paths, paper, write_plan_dir

# Run as a module of this interpreter: the `mavproxy.py` script on PATH may be a shim for another one.
HAVE_MAVPROXY = importlib.util.find_spec("MAVProxy") is not None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(not HAVE_MAVPROXY, reason="MAVProxy is not installed (pip install MAVProxy)")
def test_mavproxy_wp_load_uploads_exactly_the_file(tmp_path: Path) -> None:
    folder = write_plan_dir(tmp_path / "run", PAPER_TOML, dogleg_paths(paper()))
    export_missions(folder)
    mission_file = folder / "UAV2.waypoints"
    intended = read_mission(mission_file)

    port = _free_port()
    vehicle = FakeVehicle(port, sysid=1)
    vehicle.start()
    time.sleep(0.2)  # let it listen
    state = tmp_path / "mavproxy"
    state.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-m", "MAVProxy.mavproxy", "--master", f"tcp:127.0.0.1:{port}",
         "--target-system", "1", "--non-interactive", "--state-basedir", str(state),
         "--cmd", f"wp load {mission_file}"],
        cwd=state, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        got = vehicle.done.wait(timeout=30.0)
    finally:
        proc.terminate()
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        vehicle.halt()
        vehicle.join(timeout=5)
    assert got, f"no upload reached the vehicle ({vehicle.error}); MAVProxy said:\n{out[-1500:]}"
    received = vehicle.received
    assert len(received) == len(intended.items)
    f32 = np.float32
    for it, r in zip(intended.items, received, strict=True):
        seq, frame, command, current, auto, p1, p2, p3, p4, x, y, z = r
        assert (seq, frame, command, current, auto) == (
            it.seq,
            it.frame,
            it.command,
            it.current,
            it.autocontinue,
        )
        assert (f32(p1), f32(p2), f32(p3), f32(p4)) == (f32(it.param1), f32(it.param2), f32(it.param3),
                                                        f32(it.param4))  # fmt: skip
        assert abs(x - it.lat_deg * 1e7) <= 1.0 and abs(y - it.lon_deg * 1e7) <= 1.0
        assert f32(z) == f32(it.alt_m)
