"""kill -9 at any moment of `cmpio plan` (slow): no file is ever half written, a folder that mixes two runs
says so (the schedules of the old run are refused against the new plan.json), and the next command
clears the temporary files of the killed one."""

import hashlib
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from mission.items import MissionError
from mission.reader import read_schedule
from tests.cli.test_plan_cli import cmpio, small

SKIP = {"timing.json", ".cmpio.lock"}  # timing.json holds the wall time: it differs from run to run


def _files(d):
    return {
        p.name: p.read_bytes() for p in d.iterdir() if p.is_file() and p.name not in SKIP and not p.name.startswith(".")
    }


@pytest.mark.slow
def test_kill_9_at_any_moment_never_leaves_a_partial_file_or_an_unannounced_mix(tmp_path):
    scenario = small(tmp_path)
    ref_a, ref_b = tmp_path / "a", tmp_path / "b"
    assert cmpio("plan", scenario, "--out", ref_a, "--seed", "1").returncode == 0
    t0 = time.monotonic()
    assert cmpio("plan", scenario, "--out", ref_b, "--seed", "2").returncode == 0
    full_s = time.monotonic() - t0
    a, b = _files(ref_a), _files(ref_b)
    assert a["plan.json"] != b["plan.json"] and any(n.endswith(".waypoints") for n in a)
    rng = np.random.default_rng(7)
    for k, delay in enumerate(sorted(rng.uniform(0.1 * full_s, 1.05 * full_s, 24))):
        out = tmp_path / f"out{k}"
        shutil.copytree(ref_a, out)
        proc = subprocess.Popen(
            [sys.executable, "-m", "cmpio.cli", "plan", str(scenario), "--out", str(out), "--seed", "2"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        now = _files(out)
        for name, data in now.items():  # every file whole: the old run's or the new run's bytes
            assert data == a.get(name) or data == b.get(name), (delay, name)
        digest = hashlib.sha256(now["plan.json"]).hexdigest()
        if now["plan.json"] == a["plan.json"]:
            assert all(now[n] == a[n] for n in now if n != "scenario.toml"), delay  # missions come after plan.json
        for name in now:
            if name.endswith(".schedule.json"):
                sched_digest = read_schedule(out / name)["plan_sha256"]
                if sched_digest != digest:  # a mix: the flight and the mission readers refuse it
                    with pytest.raises(MissionError, match=r"written for another plan\.json"):
                        read_schedule(out / name, digest)
        res = cmpio("mission", out)  # the next command: its own files, and no temporary file left
        assert res.returncode == 0, res.stderr
        assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")], delay
