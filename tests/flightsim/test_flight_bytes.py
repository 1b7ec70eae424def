"""A short bundled flight keeps its bytes: `cmpio plan scenarios/plateau_3uav.toml --seed 1` then
`cmpio fly` (seed 0, the nominal flight of three UAVs), digests recorded from main at 9250944 before
the flight loop's performance work. Same seed, same bytes: trajectory CSVs, tlogs and flight.json.

JSBSim's numbers are its own: the digests hold for the JSBSim they were recorded with."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from tests.cli.in_process import run_cmpio

jsbsim = pytest.importorskip("jsbsim")

ROOT = Path(__file__).resolve().parents[2]
RECORDED_WITH_JSBSIM = "1.3.3"
# UAV3's files and flight.json re-recorded when the phase stage landed: it moved UAV3's hold to its other
# side on purpose (docs/phases.md), so UAV3 flies another start; UAV1 and UAV2 are the bytes of 9250944.
RECORDED = {
    "flight.json": "a67d48c1316f3a92d21362262cdc4f16041270c463c8b4cf4369880be2d3ece2",
    "UAV1.trajectory.csv": "bc2690d0e5d83ba9f1696d833f13eb13a653f4ab394765ef758aefdfb5c8a652",
    "UAV2.trajectory.csv": "f666a2b9ce5826494b2da529334df7a6552f594a03e6ca448bfead097a12cecd",
    "UAV3.trajectory.csv": "d148ed1d7ced5faa4833bdd02699e4ba736e3d547d7894a2dc1c39a2b26070c0",
    "UAV1.tlog": "b09344b0459ffae90b6ca850955ea20d09d5d7afa8201af60337d4aa6096be06",
    "UAV2.tlog": "9dfcb236082a7fbeabadc8c0e37b816ae3e9e2984d543e571bcbb963834614a0",
    "UAV3.tlog": "2852a6b145e39ef0075395f0b8cd757352fd441c768ca0a90799b8a6921cc47b",
}


@pytest.mark.slow
@pytest.mark.skipif(jsbsim.__version__ != RECORDED_WITH_JSBSIM, reason="digests recorded with another JSBSim")
def test_plateau_3uav_nominal_flight_keeps_its_bytes(tmp_path):
    out = tmp_path / "p"
    status, err = run_cmpio(["plan", str(ROOT / "scenarios" / "plateau_3uav.toml"), "--out", str(out)], seconds=300)
    assert status == 0, err
    status, err = run_cmpio(["fly", str(out)], seconds=600)
    assert status == 0, err
    got = {name: hashlib.sha256((out / name).read_bytes()).hexdigest() for name in RECORDED}
    changed = [name for name in RECORDED if got[name] != RECORDED[name]]
    assert not changed, f"changed: {', '.join(changed)}"
