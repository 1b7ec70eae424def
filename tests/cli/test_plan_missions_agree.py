"""`cmpio plan` reports a plan feasible exactly when `cmpio mission` writes its missions."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from tests.cli.in_process import run_cmpio

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))


def _agree(tmp_path: Path, toml: Path) -> dict:
    out = tmp_path / "run"
    status, err = run_cmpio(["plan", str(toml), "--out", str(out)], 1200)
    plan = json.loads((out / "plan.json").read_text())
    assert status == (0 if plan["feasible"] else 3), err
    written = sorted(p.name for p in out.glob("*.waypoints"))
    assert bool(written) == plan["feasible"]
    for p in out.glob("*.waypoints"):
        p.unlink()
    status, err = run_cmpio(["mission", str(out)], 600)
    assert (status == 0) == plan["feasible"], err
    missions = [r for r in plan["reasons"] if r.startswith("missions: ")]
    if missions:  # the plan's routes were fine: told feasible, the export itself refuses them
        told = dict(plan, feasible=True, reasons=[r for r in plan["reasons"] if not r.startswith("missions: ")])
        (out / "plan.json").write_text(json.dumps(told, indent=2) + "\n")
        if not told["reasons"]:
            status, err = run_cmpio(["mission", str(out)], 600)
            assert status != 0 and missions[0][len("missions: ") :].split(";")[0] in err, err
    return plan


def test_a_plan_whose_holds_cannot_be_written_is_infeasible(tmp_path: Path) -> None:
    """grid_8uav with every row starting its route at one altitude: the routes are fine, the holds of
    eight UAVs 600 m apart are not (found by `cmpio plan`, not first by `cmpio mission`)."""
    toml = tmp_path / "grid_flat.toml"
    toml.write_text(re.sub(r"(start_m = \[[0-9.]+, [0-9.]+, )[0-9.]+\]", r"\g<1>400.0]",
                           (ROOT / "scenarios" / "grid_8uav.toml").read_text()))  # fmt: skip
    import mission.export

    mp = pytest.MonkeyPatch()
    mp.setattr(mission.export, "MAX_HOLD_LEVELS", 0)  # the room the rows' own altitudes gave is gone
    try:
        plan = _agree(tmp_path, toml)
    finally:
        mp.undo()
    assert not plan["feasible"]
    assert any(r.startswith("missions: ") and "hold circles and run-ins of" in r for r in plan["reasons"])


@pytest.mark.slow
@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_every_bundled_scenario_plan_feasible_iff_missions_written(tmp_path: Path, toml: Path) -> None:
    _agree(tmp_path, toml)
