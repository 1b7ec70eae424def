"""The on-board script (flightsim/groundstation/onboard.py + onboard.lua) against the Python rules.

The generated script runs in lupa's Lua 5.3 with stub bindings (onboard_sim.py); a Python shadow runs
release.py and keeper.py with the SITL ground station's glue on the same states. Equal means: the
same release instant (the same 0.1 s update), the same airspeed commands at the same updates within
0.01 m/s (the commands are rounded to 0.01 m/s on both sides).
"""

from __future__ import annotations

import copy
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

lupa = pytest.importorskip("lupa", reason="lupa (the `test` extra) runs the generated Lua script")

from flightsim.groundstation import onboard  # noqa: E402
from planner.world.scenario import Origin  # noqa: E402
from tests.flightsim.groundstation.onboard_sim import fly  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def plan_dir(tmp_path_factory) -> Path:
    from mission.export import export_missions
    from planner.plan import plan_scenario
    from planner.world.scenario import load_scenario

    d = tmp_path_factory.mktemp("plateau")
    scen = ROOT / "scenarios" / "plateau_3uav.toml"
    result = plan_scenario(load_scenario(scen), seed=1, cooperative=True)
    (d / "scenario.toml").write_bytes(scen.read_bytes())
    (d / "plan.json").write_text(json.dumps(result.to_dict()))
    export_missions(d)
    return d


@pytest.fixture(scope="module")
def inputs(plan_dir) -> list[dict]:
    return onboard.onboard_inputs(plan_dir)


@pytest.fixture(scope="module")
def origin(plan_dir) -> Origin:
    from planner.world.scenario import load_scenario

    return load_scenario(plan_dir / "scenario.toml").origin


def _same_commands(f) -> None:
    lua, py = f.world.speeds, f.shadow.speeds
    assert [t for t, _ in lua] == [t for t, _ in py]
    assert np.allclose([v for _, v in lua], [v for _, v in py], atol=0.01, rtol=0)


# ---------------------------------------------------------------- the rules, Lua = Python


# UAV1 in the fast suite; UAV2 and UAV3 (the same rules on other holds) in the slow one: each is a
# whole hold and route flown in both languages (about 20 s)
@pytest.mark.parametrize("uav", [0, pytest.param(1, marks=pytest.mark.slow), pytest.param(2, marks=pytest.mark.slow)])
def test_still_air_hold_release_and_keeper_equal_python(inputs, origin, uav):
    f = fly(inputs[uav], origin, keeper_wind=(2.0, -1.5))
    assert f.release_ms is not None
    assert f.world.jumps[0] == f.shadow.jumps[0]  # same update, same item
    assert f.world.jumps[0][1] == inputs[uav]["release_seq"]
    _same_commands(f)
    assert len(f.shadow.speeds) > 20  # the phase lock and the keeper both commanded
    # the release at the gate at its time, the arrival on the schedule
    gate_s = 600.0 - inputs[uav]["run_in_s"]
    assert abs(f.release_ms / 1000 - gate_s) < 1.5
    assert abs(f.arrival_route_s - inputs[uav]["arrival_s"]) < 1.0


def test_windy_hold_equals_python(inputs, origin):
    inp = copy.deepcopy(inputs[0])
    inp["hold"]["wx"], inp["hold"]["wy"] = 6.0, -4.0  # a forecast wind at the hold: the arc solver
    f = fly(inp, origin, start_in_s=400.0, until_s=420.0, count=True)
    assert f.world.jumps[:1] == f.shadow.jumps[:1] and f.release_ms is not None
    _same_commands(f)
    assert abs(f.release_ms / 1000 - (400.0 - inp["run_in_s"])) < 1.5
    # the script's cost per update stays well inside what the .parm gives it (its memory is measured
    # in SITL: lupa's own registry of the stubs' Python objects grows with every call)
    assert 100_000 < f.max_instructions < onboard.SCR_VM_I_COUNT / 2


def test_keeper_answers_a_slow_pitot_like_python(inputs, origin):
    f = fly(inputs[1], origin, tas_scale=0.97)  # the vehicle flies 3 % slower than commanded
    _same_commands(f)
    assert abs(f.arrival_route_s - inputs[1]["arrival_s"]) < 1.5
    plain = fly(inputs[1], origin, tas_scale=0.97, params={onboard.KEEP_PARAM: 0})
    assert plain.arrival_route_s - inputs[1]["arrival_s"] > 5.0  # without keeping: late


# ---------------------------------------------------------------- the start time


def test_start_params_are_float32_exact_and_round_trip():
    rng = np.random.default_rng(1)
    for utc in [1_767_225_600.0, 1_767_225_600.03, *rng.uniform(1.6e9, 2.2e9, 500).tolist()]:
        p = onboard.start_params(utc)
        for v in p.values():
            assert float(np.float32(v)) == v
        assert abs(onboard.start_utc_s(p) - utc) <= onboard.TOW_STEP_S / 2
    # one float32 second count would not do: 128 s steps at this epoch
    assert abs(float(np.float32(1_767_225_900.0)) - 1_767_225_900.0) > 10


def test_start_across_a_gps_week_boundary(inputs, origin):
    # GPS week rollover: the start 100 s into the next week, the vehicle boots 500 s before it
    week_start_utc = (2400 * onboard.WEEK_S) + onboard.GPS_EPOCH_UNIX_S - onboard.GPS_LEAP_S
    p = onboard.start_params(week_start_utc + 100.0)
    assert p[onboard.START_WEEK_PARAM] == 2400.0 and p[onboard.START_TOW_PARAM] == 100.0
    f = fly(inputs[0], origin, start_in_s=600.0, until_s=700.0, start_params=p)
    # the script's route time is the start's: read it from its CMT_T reports
    utc0 = 1_767_225_600.0
    t_report = [(tm, v) for tm, n, v in f.world.named if n == "CMT_T"]
    tm, v = t_report[-1]
    assert v == pytest.approx(tm / 1000.0 + utc0 - (week_start_utc + 100.0), abs=0.15)


def test_changing_the_start_moves_the_release(inputs, origin):
    base = fly(inputs[0], origin, until_s=700.0)
    later = onboard.start_params(1_767_225_600.0 + 660.0)
    moved = fly(inputs[0], origin, until_s=760.0, events={100.0: lambda w: w.params.update(later)})
    assert moved.release_ms / 1000 - base.release_ms / 1000 == pytest.approx(60.0, abs=1.5)


# ---------------------------------------------------------------- pre-arm and failure rules


def _disarmed_at_boot(w):
    w.armed = False


def _auth(inp, origin, **kw):
    """What the script's pre-arm check says on the ground: None (passed) or its message."""
    f = fly(inp, origin, until_s=1.0, events={0.0: _disarmed_at_boot}, **kw)
    msg = f.world.auth[-1][1]
    assert msg is None or len(msg) <= 42  # what ArduPilot keeps of an aux-auth message
    return msg


def test_prearm(inputs, origin):
    inp = inputs[0]
    assert _auth(inp, origin) is None  # all valid: passed
    no_start = {onboard.START_WEEK_PARAM: -1.0, onboard.START_TOW_PARAM: -1.0}
    assert "no start (CMT_WEEK/CMT_TOW)" in _auth(inp, origin, start_params=no_start)
    past = onboard.start_params(1_767_225_600.0 - 100.0)
    assert "in the past" in _auth(inp, origin, start_params=past)
    assert "no GPS time" in _auth(inp, origin, gps_out=(0.0, 10.0))
    assert "AIRSPEED_MIN" in _auth(inp, origin, params={"AIRSPEED_MIN": inp["airspeed_min"] + 1})
    # a GCS failsafe that would leave AUTO when the link goes quiet; either half off is fine
    assert "lost link" in _auth(inp, origin, params={"FS_GCS_ENABL": 1.0, "FS_LONG_ACTN": 1.0})
    assert _auth(inp, origin, params={"FS_GCS_ENABL": 1.0, "FS_LONG_ACTN": 0.0}) is None


def test_prearm_runs_only_on_the_ground(inputs, origin):
    f = fly(inputs[0], origin, until_s=2.0, events={0.0: _disarmed_at_boot, 1.0: lambda w: setattr(w, "armed", True)})
    assert f.world.auth and all(tm < 1000 for tm, _ in f.world.auth)


def test_no_start_keeps_holding(inputs, origin):
    no_start = {onboard.START_WEEK_PARAM: -1.0, onboard.START_TOW_PARAM: -1.0}
    f = fly(inputs[0], origin, until_s=800.0, start_params=no_start)
    assert not f.world.jumps and not f.world.speeds
    assert any("no start time: holding" in t for _, t in f.world.texts)


def test_start_in_the_past_keeps_holding(inputs, origin):
    f = fly(inputs[0], origin, start_in_s=10.0, until_s=300.0)  # captured 20 s after boot: too late
    assert not f.world.jumps
    assert any("in the past: holding" in t for _, t in f.world.texts)


def test_gps_lost_over_the_gate_is_a_missed_release(inputs, origin):
    inp = inputs[0]
    gate = 600.0 - inp["run_in_s"]
    f = fly(inp, origin, until_s=900.0, gps_out=(gate - 30.0, gate + 10.0))
    assert not f.world.jumps  # N = 0 laps: never released late
    texts = [t for _, t in f.world.texts]
    assert any("GPS time lost" in t for t in texts) and any("release missed" in t for t in texts)
    phases = [v for _, n, v in f.world.named if n == "CMT_PH"]
    assert phases[-1] == -1


def test_missed_release_within_n_laps_is_flown(inputs, origin):
    inp = inputs[0]
    gate = 600.0 - inp["run_in_s"]
    f = fly(inp, origin, until_s=900.0, gps_out=(gate - 30.0, gate + 10.0), params={onboard.MISS_LAPS_PARAM: 1.0})
    assert f.world.jumps
    late = f.world.jumps[0][0] / 1000 - gate
    assert 10.0 <= late <= inp["lap_s"] + onboard.GRACE_S


# ---------------------------------------------------------------- the files


def test_onboard_files_same_bytes_and_parm_lines(plan_dir, tmp_path):
    a = onboard.onboard_files(plan_dir)
    b = onboard.onboard_files(plan_dir)
    assert a == b
    names = sorted(p.name for p, _ in a)
    assert names == ["UAV1.lua", "UAV1.parm", "UAV2.lua", "UAV2.parm", "UAV3.lua", "UAV3.parm"]
    parm = dict(a)[plan_dir / "UAV1.parm"].decode()
    assert "\nSCR_ENABLE 1\n" in parm and f"\nSCR_HEAP_SIZE {onboard.SCR_HEAP_SIZE}\n" in parm
    # written on top of a .parm that already has the lines: the same bytes
    d = tmp_path / "again"
    shutil.copytree(plan_dir, d)
    for p, data in onboard.onboard_files(d):
        p.write_bytes(data)
    again = {p.name: data for p, data in onboard.onboard_files(d)}
    assert again == {p.name: data for p, data in a}


def test_cli_mission_onboard(plan_dir, tmp_path):
    from click.testing import CliRunner

    from cmpio.cli import cli

    d = tmp_path / "cli"
    d.mkdir()
    for n in ("scenario.toml", "plan.json"):
        shutil.copy(plan_dir / n, d / n)
    r = CliRunner().invoke(cli, ["mission", str(d), "--onboard"])
    assert r.exit_code == 0, r.output
    assert (d / "UAV2.lua").read_bytes() == dict(onboard.onboard_files(plan_dir))[plan_dir / "UAV2.lua"]
    assert "SCR_ENABLE 1" in (d / "UAV2.parm").read_text()
    r = CliRunner().invoke(cli, ["mission", str(d)])
    assert r.exit_code == 0
    assert "SCR_ENABLE" not in (d / "UAV2.parm").read_text()
    assert not (d / "UAV2.lua").exists()  # the manifest removed the script of the older run
    r = CliRunner().invoke(cli, ["mission", str(d), "--onboard", "--firmware", "px4"])
    assert r.exit_code != 0 and not (d / "UAV2.lua").exists()


def test_start_params_reject_nonsense():
    from flightsim.errors import FlightError

    for bad in (math.nan, 0.0, -5.0):
        with pytest.raises(FlightError, match="start time"):
            onboard.start_params(bad)
