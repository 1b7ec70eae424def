"""A real full disk (issue 16): `cmpio plan` and `cmpio replay` writing into a small tmpfs, mounted in a
user and mount namespace of their own (`unshare -rm`; skipped where the kernel does not allow it).

The disk fills at different points of the run (the plan, the missions, the replay): the command exits 2
with one line naming a file it was asked to write and "No space left on device", leaves no temporary
file, never hangs, and never loses a file that was complete before it started."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from tests.cli.test_plan_cli import ROOT, small

MOUNT = "/tmp/cmpio-full-disk"


def _can_unshare() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = f"mkdir -p {MOUNT} && mount -t tmpfs -o size=64k tmpfs {MOUNT}"
    return subprocess.run(["unshare", "-rm", "sh", "-c", probe], capture_output=True).returncode == 0


pytestmark = pytest.mark.skipif(not _can_unshare(), reason="needs unshare -rm (user and mount namespaces)")

# What runs inside the namespace: mount a tmpfs of SIZE, copy an earlier run in (if any), run cmpio,
# then report the exit status, the temporary files and every file's SHA-256 (the tmpfs dies with it).
SCRIPT = """
set -u
mkdir -p {mount} && mount -t tmpfs -o size={size} tmpfs {mount} || exit 99
if [ -n "{seed_dir}" ]; then cp -a "{seed_dir}" {mount}/run || true; fi
cd {root}
timeout 300 {python} -m cmpio.cli {command} >/dev/null 2>{mount}/../cmpio-full-disk.err
echo "rc=$?"
echo "tmp=$(find {mount} -name '.*.tmp' | wc -l)"
(cd {mount}/run 2>/dev/null && find . -type f ! -name .cmpio.lock -exec sha256sum {{}} + | sort -k2)
"""


def _in_full_disk(size: str, command: str, seed_dir: str = "") -> tuple[int, int, dict[str, str], str]:
    err_file = "/tmp/cmpio-full-disk.err"
    script = SCRIPT.format(mount=MOUNT, size=size, seed_dir=seed_dir, root=ROOT, python=sys.executable, command=command)
    res = subprocess.run(["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=400)
    lines = res.stdout.splitlines()
    rc = int(lines[0].removeprefix("rc="))
    n_tmp = int(lines[1].removeprefix("tmp="))
    hashes = {name.removeprefix("./"): digest for digest, name in (line.split(maxsplit=1) for line in lines[2:])}
    with open(err_file) as fh:
        err = fh.read()
    return rc, n_tmp, hashes, err


def _sha256s(folder) -> dict[str, str]:
    import hashlib

    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in folder.rglob("*")
        if p.is_file() and p.name != ".cmpio.lock"
    }


def test_cmpio_plan_on_a_full_disk_names_the_file_and_leaves_no_temporary_file(tmp_path):
    scenario = small(tmp_path)
    outcomes = []
    for size in ("8k", "24k", "48k", "96k"):
        rc, n_tmp, _, err = _in_full_disk(size, f"plan {scenario} --out {MOUNT}/run")
        outcomes.append(rc)
        assert n_tmp == 0, (size, err)
        if rc == 0:
            continue
        assert rc == 2, (size, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cmpio: error: "), (size, err)
        assert "No space left on device" in lines[0] and f"{MOUNT}/run/" in lines[0], (size, lines[0])
        assert ".tmp" not in lines[0], lines[0]  # the file asked for, not the temporary one
    assert 2 in outcomes, outcomes  # the disk did fill


def test_a_full_disk_while_planning_over_an_earlier_run_leaves_that_run_whole(tmp_path):
    """plan.json, scenario.toml and timing.json are one batch: when the disk cannot take it, the earlier
    run's files are all still there, byte for byte (not a new scenario.toml beside the old plan.json)."""
    scenario = small(tmp_path)
    run = tmp_path / "run"
    res = subprocess.run(
        [sys.executable, "-m", "cmpio.cli", "plan", str(scenario), "--out", str(run), "--seed", "5"],
        capture_output=True,
        cwd=ROOT,
    )
    assert res.returncode == 0, res.stderr
    before = _sha256s(run)
    blocks_kb = sum(-(-p.stat().st_size // 4096) * 4 for p in run.rglob("*") if p.is_file())
    rc, n_tmp, hashes, err = _in_full_disk(f"{blocks_kb + 8}k", f"plan {scenario} --out {MOUNT}/run", str(run))
    assert rc == 2 and n_tmp == 0, err
    assert "No space left on device" in err and len(err.strip().splitlines()) == 1, err
    assert hashes == before


@pytest.mark.slow
def test_a_full_disk_during_the_replay_loses_nothing_and_does_not_hang(tmp_path):
    """The folder holds a plan and its missions; the replay (several MB) cannot fit: exit 2, one line
    naming replay.rrd or a figure, every file that was there before unchanged."""
    scenario = small(tmp_path)
    run = tmp_path / "run"
    res = subprocess.run(
        [sys.executable, "-m", "cmpio.cli", "plan", str(scenario), "--out", str(run)], capture_output=True, cwd=ROOT
    )
    assert res.returncode == 0, res.stderr
    before = _sha256s(run)
    rc, n_tmp, hashes, err = _in_full_disk("400k", f"replay {MOUNT}/run", seed_dir=str(run))
    assert rc == 2 and n_tmp == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], err
    assert f"{MOUNT}/run/replay.rrd" in lines[0] or f"{MOUNT}/run/figures/" in lines[0], lines[0]
    assert {k: v for k, v in hashes.items() if k in before} == before  # nothing already written is lost
