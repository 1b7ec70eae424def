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
# All re-recorded when the drawn hold start came to be counted from the gate (HOLD_LAPS + U(0, 1) laps before
# t = -run_in_s, not before t = 0): every UAV begins its hold one run-in earlier, so flies other hold bytes.
RECORDED = {
    "flight.json": "e0de6c767cc59f0ba0dcdbc473f81b026da8b6e521103fae39b78947f67bb4cf",
    "UAV1.trajectory.csv": "c00ef28cd23aa746755edeb16791bc462b5d214f3f857bc2735343248b24ae90",
    "UAV2.trajectory.csv": "fd583b595550e535927b56f630574071b5cfe14bdbe81d7d53f26554ea03e2eb",
    "UAV3.trajectory.csv": "4d099c94e03ab549a4422b4c4ebbe2ccc42d806eb53f60dceced20ea80282afe",
    "UAV1.tlog": "c69fa7f622df45aff4eab3b42bc0a3043cffb911d6a8bec98607f3b65a1e07eb",
    "UAV2.tlog": "95a65b2babc8a6fc5f27d8fd6a222d00c82b9e9f1386539312f1bb01cf796ad7",
    "UAV3.tlog": "c4099bacb4efe685e67b35085b924e1ceb1099afe21b1ef927c65f9dbf7a7523",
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
