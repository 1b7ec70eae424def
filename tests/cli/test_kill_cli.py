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
from rerun.chunk import RrdReader

from mission.items import MissionError
from mission.reader import read_schedule
from planner.files.run_manifest import read_manifest
from tests.cli.test_plan_cli import ROOT, cmpio, small

SKIP = {"timing.json", ".cmpio.lock", "manifest.json"}  # timing.json holds the wall time (and the manifest its
# hash): they differ from run to run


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


def _wrapped(mode: str, pkl, kill_at: int, *argv) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tests.cli.kill_wrapper", mode, str(pkl), str(kill_at), "--", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )


def _operations(res: subprocess.CompletedProcess) -> int:
    return int(res.stderr.strip().splitlines()[-1].split(": ")[1])


def _flight_state(out, a: dict, b: dict) -> str:
    """'a', 'b' or 'mix announced' for a folder after a kill; fails on a partial file or a silent mix."""
    from flightsim.plan_folder import read_plan_folder

    now = _files(out)
    for name, data in now.items():  # every file whole: flight A's or flight B's bytes (or the manifest's)
        if name != "manifest.json":
            assert data == a.get(name) or data == b.get(name), name
    read_manifest(out)  # whole (written atomically), whichever step it records
    folder = read_plan_folder(out)
    if folder.stale_flight is not None:
        assert folder.flight is None and folder.trajectories == {}
        return "mix announced"
    flight_json = now.get("flight.json")
    side = a if flight_json == a.get("flight.json") else b
    assert flight_json == side.get("flight.json")
    for name in now:  # flight.json's trajectories are its own flight's
        if name.endswith(".trajectory.csv"):
            assert now[name] == side[name], name
    return "a" if side is a else "b"


@pytest.mark.slow
def test_kill_9_at_every_file_operation_of_cmpio_fly_and_replay(tmp_path):
    """Issue 16: kill -9 of `cmpio fly` and `cmpio replay` at each of their renames and removals. The
    flight itself is the real JSBSim flight, flown once and replayed from a pickle (tests/cli/kill_wrapper.py)
    so that the whole write phase can be cut at every file operation. After each kill: every file is
    whole (flight A's or flight B's bytes), the folder holds flight A, flight B, or a mix the readers
    announce and leave out, and the next command runs and leaves no temporary file."""
    scenario = small(tmp_path)
    ref_a = tmp_path / "a"
    assert cmpio("plan", scenario, "--out", ref_a).returncode == 0
    assert cmpio("fly", ref_a, "--seed", "0").returncode in (0, 4)
    ref_b = tmp_path / "b"
    shutil.copytree(ref_a, ref_b)
    pkl = tmp_path / "flight_b.pkl"
    res = _wrapped("record", pkl, 0, "fly", ref_b, "--seed", "1")
    assert res.returncode in (0, 4), res.stderr
    a, b = _files(ref_a), _files(ref_b)
    assert a["flight.json"] != b["flight.json"] and a["UAV1.trajectory.csv"] != b["UAV1.trajectory.csv"]

    probe = tmp_path / "probe"
    shutil.copytree(ref_a, probe)
    res = _wrapped("replay", pkl, 0, "fly", probe, "--seed", "1")
    assert _files(probe) == b  # the replayed flight writes flight B's bytes
    total = _operations(res)
    states = []
    for k in range(1, total + 1):
        out = tmp_path / f"fly{k}"
        shutil.copytree(ref_a, out)
        res = _wrapped("replay", pkl, k, "fly", out, "--seed", "1")
        assert res.returncode == -signal.SIGKILL, (k, res.stderr)
        states.append(_flight_state(out, a, b))
        nxt = cmpio("replay", out)  # the next command works and clears the killed one's temporary files
        assert nxt.returncode == 0, (k, nxt.stderr)
        assert ("warning" in nxt.stderr) == (states[-1] == "mix announced"), (k, nxt.stderr)
        assert not [p for p in out.rglob(".*.tmp")], k
    assert states[0] == "a" and states[-1] == "b", states  # the kills did cut the write phase
    print(f"cmpio fly: {total} file operations, states after a kill at each: {states}")

    res = _wrapped("none", "-", 0, "replay", ref_b)
    assert res.returncode == 0, res.stderr
    replayed = {str(p.relative_to(ref_b)): p.read_bytes() for p in ref_b.rglob("*") if p.is_file()}
    total = _operations(res)
    for k in range(1, total + 1, max(1, total // 12)):
        out = tmp_path / f"replay{k}"
        shutil.copytree(ref_b, out)
        (out / "replay.rrd").unlink()
        shutil.rmtree(out / "figures")
        res = _wrapped("none", "-", k, "replay", out)
        assert res.returncode == -signal.SIGKILL, (k, res.stderr)
        for p in out.rglob("*"):  # every file whole: the figures' bytes, a replay.rrd Rerun reads
            rel = str(p.relative_to(out))
            if p.name.startswith(".") or not p.is_file() or rel == "manifest.json":
                continue
            if rel == "replay.rrd":  # not byte-identical from run to run (Rerun stamps it): read it
                assert RrdReader(p).store() is not None, k
            else:
                assert p.read_bytes() == replayed[rel], (k, rel)
        read_manifest(out)  # whole
        nxt = cmpio("replay", out)
        assert nxt.returncode == 0, (k, nxt.stderr)
        assert not [p for p in out.rglob(".*.tmp")], k
