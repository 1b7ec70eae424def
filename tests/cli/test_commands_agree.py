"""One owner per plan-folder file: a damaged plan.json gets the same one-line answer (exit 2, the same
message) from every command that reads it — `cmpio mission`, `cmpio fly` and `cmpio replay` — and leaves
the folder as it was (with a NaN in plan.json, `cmpio mission` once refused while `cmpio replay` drew it)."""

from __future__ import annotations

import json
import shutil

import pytest

from mission.export import export_missions
from planner.world.scenario import load_scenario
from tests.cli.test_plan_cli import cmpio, one_line_error
from tests.mission.plans import PAPER_TOML, dogleg_paths, write_plan_dir


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    scenario = load_scenario(PAPER_TOML)
    folder = write_plan_dir(
        tmp_path_factory.mktemp("agree") / "run", PAPER_TOML, dogleg_paths(scenario), scenario=scenario
    )
    export_missions(folder)
    return folder


def _nan(text: str) -> str:
    return text.replace('"arrival_time_s": ', '"arrival_time_s": NaN, "x": ', 1)


def _edit(change):
    def apply(text: str) -> str:
        obj = json.loads(text)
        change(obj)
        return json.dumps(obj)

    return apply


CASES = {
    "nan": (_nan, "NaN is not allowed"),
    "format": (_edit(lambda o: o.update(format="other")), "format: expected 'cmpio-plan'"),
    "uavs": (_edit(lambda o: o.update(uavs=5)), "uavs: must be a non-empty list"),
    "absurd": (_edit(lambda o: o["uavs"][0]["waypoints_m"][1].__setitem__(0, -1e308)), "a coordinate of 1e+308 m"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_command_gives_the_same_answer_to_a_damaged_plan(exported, tmp_path, case):
    damage, fragment = CASES[case]
    folder = tmp_path / "run"
    shutil.copytree(exported, folder)
    (folder / "plan.json").write_text(damage((folder / "plan.json").read_text()))
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name != ".cmpio.lock"}
    lines = {c: one_line_error(cmpio(c, folder)) for c in ("mission", "fly", "replay")}
    assert len(set(lines.values())) == 1, lines
    assert fragment in lines["mission"] and str(folder / "plan.json") in lines["mission"]
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name != ".cmpio.lock"}
    assert after == before


SCHEDULE_CASES = {
    "nan": (lambda t: t.replace('"legs": ', '"legs": NaN, "x": ', 1), "NaN is not allowed"),
    "legs": (_edit(lambda o: o.update(legs=5)), "legs: wrong type int"),
    "deep": (lambda t: "[" * 100_000 + "]" * 100_000, "nested too deeply"),
}


@pytest.mark.parametrize("case", sorted(SCHEDULE_CASES))
def test_both_flight_engines_give_the_same_answer_to_a_damaged_schedule(exported, tmp_path, case):
    """The schedules' one reader (mission/reader.py) serves both engines: the same line before either
    flies (/bin/true stands in for ArduPlane: the schedules are read before it would start)."""
    damage, fragment = SCHEDULE_CASES[case]
    folder = tmp_path / "run"
    shutil.copytree(exported, folder)
    sched = folder / "UAV2.schedule.json"
    sched.write_text(damage(sched.read_text()))
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name != ".cmpio.lock"}
    jsbsim = one_line_error(cmpio("fly", folder))
    sitl = one_line_error(cmpio("fly", folder, "--engine", "ardupilot", "--ardupilot", "/bin/true"))
    assert jsbsim == sitl, (jsbsim, sitl)
    assert fragment in jsbsim and str(sched) in jsbsim
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file() and p.name != ".cmpio.lock"}
    assert after == before
