"""`cmpio plan` writes the same bytes as before the start-up work (the box transform written out, the
kernels used only where they pay, the terrain's slope bound kept on disk, scipy.ndimage's maximum filter
replaced): digests recorded from main at 9250944 for bundled runs of the default planner, with the
cached slope bound and without it, and for `route+pycma` (the `cma` package's strategies through our
box transform).

Run as the user runs it (the whole command, missions included) because that is the promise: the plan
and mission files of a given scenario and seed do not change with how fast they are made."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from planner.world.terrain import _build_grid, slope_bound
from tests.cli.in_process import run_cmpio

ROOT = Path(__file__).resolve().parents[2]

# (scenario, seed, algorithm): (sha256 of plan.json, sha256 of "name sha256\n" over every file but
# timing.json and manifest.json, in name order), recorded from main before the change
RECORDED = {
    ("plateau_3uav", 1, "route+cma"): (
        "6dd51a018a62eebba54dfad81f39a4d84f473469e9046ad3521c41cc1ef92bff",
        # re-recorded when the phase stage landed: it moved UAV3's hold to its other side on purpose
        # (docs/phases.md); plan.json is unchanged. Before it: 673c2ef30c1da3c972c5a129a75e4803...
        "52ee3c2e1adcc2743ab7a2d7b463fb7beea1f27e8cf7b58669cb88cbb2641185",
    ),
    ("crossing_6uav", 1, "route+cma"): (
        "e8c2079d8214e68905701b3b45e71c20b9863fd30d74dbaba1ffbafaff01604f",
        "35be6c0ded72d2ad49625200ad33159257c96b794c4d76005ed50e44b47d87c0",
    ),
    ("plateau_3uav", 1, "route+pycma"): (
        "8e78023b6f61e09474817c7c62a2d5844a0927809a51f6c713ef02b47dd11e1d",
        "d504a4d68902415f046aeee66f0cf353a683b96d2e261b0ac9c876d3695974f9",
    ),
}


def _digests(folder: Path) -> tuple[str, str]:
    files = sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.name not in ("timing.json", "manifest.json")
    )
    sha = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in files}
    whole = hashlib.sha256("".join(f"{n} {h}\n" for n, h in sha.items()).encode()).hexdigest()
    return sha["plan.json"], whole


CASES = [(run, "off") for run in sorted(RECORDED)] + [(run, "on") for run in sorted(RECORDED) if run[2] == "route+cma"]


@pytest.mark.parametrize(("run", "cache"), CASES, ids=[f"{r[0]}-{r[1]}-{r[2]}-cache-{c}" for r, c in CASES])
def test_plan_and_missions_keep_their_bytes(run, cache, tmp_path, monkeypatch):
    scenario, seed, algorithm = run
    monkeypatch.setenv("CMPIO_CACHE_DIR", str(tmp_path / "cache") if cache == "on" else "off")
    outs = []
    for attempt in range(2 if cache == "on" else 1):  # with the cache: computed and written, then read
        slope_bound.cache_clear()  # this process's own copies, so the disk is what is tested
        _build_grid.cache_clear()
        out = tmp_path / f"out{attempt}"
        status, err = run_cmpio(
            [
                "plan",
                str(ROOT / "scenarios" / f"{scenario}.toml"),
                "--out",
                str(out),
                "--seed",
                str(seed),
                "--algorithm",
                algorithm,
            ],
            seconds=300,
        )
        assert status == 0, err
        outs.append(_digests(out))
    plan_sha, whole_sha = RECORDED[run]
    for got_plan, got_whole in outs:
        assert got_plan == plan_sha, "plan.json changed"
        assert got_whole == whole_sha, "a mission file changed (plan.json did not)"
    if cache == "on":
        assert list((tmp_path / "cache").glob("slope-bound-*.json")), "the slope bound was not kept"
