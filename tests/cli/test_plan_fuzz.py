"""`cmpio plan` on generated hostile scenarios, through the command line (issue 16): every input gives
exit 0, 2 or 3, never a traceback or a hang; nothing is written outside --out (names such as `../../x`
or `/etc/x` included); on exit 2 the output folder, which holds an earlier run, is exactly as it was.

The scenarios are the paper scenario with a tiny flock (so that those that load plan in well under a
second), mutated either as data (values replaced by hostile ones, keys deleted or added, path-like
names), then written as TOML, or as text (bytes flipped, cut short, a line repeated). 40 in the
default suite, 1000 in the slow one."""

from __future__ import annotations

import os
import shutil
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from planner.files.plan_file import PlanFileError, read_plan_file
from tests.cli.in_process import run_cmpio
from tests.cli.test_plan_cli import PAPER

TINY = (
    PAPER.read_text()
    .replace("population = 50", "population = 8")
    .replace("map_compass_iterations = 100", "map_compass_iterations = 10")
    .replace("landmark_iterations = 50", "landmark_iterations = 5")
    .replace("leader_candidates = 5", "leader_candidates = 3")
)
PATH_NAMES = ["../../x", "/etc/x", "a/b", "..", ".", "x" * 300, "UAV1\x00", "~root", "a\\b", "$HOME", "figures"]
HOSTILE_VALUES = st.one_of(
    st.booleans(),
    st.integers(-(10**40), 10**40),
    st.just(10**400),
    st.floats(),
    st.text(max_size=6),
    st.sampled_from(PATH_NAMES),
    st.lists(st.integers(-5, 5), max_size=3),
    st.recursive(st.integers(0, 3), lambda kids: st.lists(kids, max_size=2), max_leaves=30),
)


@st.composite
def data_mutation(draw) -> bytes:
    raw = tomllib.loads(TINY)
    for _ in range(draw(st.integers(1, 3))):
        table = raw
        while isinstance(table, dict) and table:
            key = draw(st.sampled_from(sorted(table)))
            value = table[key]
            if isinstance(value, dict) and draw(st.booleans()):
                table = value
                continue
            if isinstance(value, list) and value and isinstance(value[0], dict) and draw(st.booleans()):
                table = value[draw(st.integers(0, len(value) - 1))]
                continue
            action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
            if action == "replace":
                table[key] = draw(HOSTILE_VALUES)
            elif action == "delete":
                del table[key]
            else:
                table[draw(st.text(min_size=1, max_size=6))] = draw(HOSTILE_VALUES)
            break
    if draw(st.integers(0, 4)) == 0:  # a path-like name for the scenario or a UAV
        uavs = raw.get("uavs")
        target = raw if draw(st.booleans()) or not (isinstance(uavs, list) and uavs) else uavs[0]
        if isinstance(target, dict):
            target["name"] = draw(st.sampled_from(PATH_NAMES))
    return tomli_w.dumps(raw).encode("utf-8")


@st.composite
def text_mutation(draw) -> bytes:
    b = bytearray(TINY.encode("utf-8"))
    how = draw(st.sampled_from(["flip", "cut", "repeat"]))
    if how == "flip":
        for _ in range(draw(st.integers(1, 6))):
            b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
    elif how == "cut":
        del b[draw(st.integers(0, len(b) - 1)) :]
    else:
        lines = bytes(b).split(b"\n")
        k = draw(st.integers(0, len(lines) - 1))
        lines.insert(k, lines[k])
        b = bytearray(b"\n".join(lines))
    return bytes(b)


SCENARIOS = st.one_of(data_mutation(), data_mutation(), text_mutation())


def _tree(root: Path) -> dict[str, bytes | str | None]:
    out: dict[str, bytes | str | None] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.name == ".cmpio.lock":
            continue
        out[rel] = f"-> {os.readlink(p)}" if p.is_symlink() else p.read_bytes() if p.is_file() else None
    return out


def _plan(argv: list[str], cwd: Path) -> tuple[int, str]:
    return run_cmpio(["plan", *argv], 120, cwd)


@pytest.fixture(scope="module")
def earlier_run(tmp_path_factory) -> Path:
    """A folder holding a plan and missions of the tiny scenario: the run a bad input must not touch."""
    root = tmp_path_factory.mktemp("earlier")
    (root / "tiny.toml").write_text(TINY)
    status, err = _plan([str(root / "tiny.toml"), "--out", str(root / "run")], root)
    assert status == 0, err
    return root / "run"


def _check_one(text: bytes, earlier_run: Path, sandbox: Path) -> None:
    (sandbox / "in").mkdir(parents=True)
    (sandbox / "cwd").mkdir()
    scenario = sandbox / "in" / "scenario.toml"
    scenario.write_bytes(text)
    out = sandbox / "out"
    shutil.copytree(earlier_run, out)
    before_out = _tree(out)
    before_rest = {k: v for k, v in _tree(sandbox).items() if not k.startswith("out")}
    status, err = _plan([str(scenario), "--out", str(out)], sandbox / "cwd")
    event(f"exit {status}")
    assert status in (0, 2, 3), err
    assert "Traceback" not in err
    after_rest = {k: v for k, v in _tree(sandbox).items() if not k.startswith("out")}
    assert after_rest == before_rest  # nothing outside --out: not beside the scenario, not in the cwd
    assert sorted(p.name for p in sandbox.iterdir()) == ["cwd", "in", "out"]
    if status == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cmpio: error: "), err
        assert _tree(out) == before_out, lines[0]
    else:
        try:
            plan = read_plan_file(out / "plan.json", PlanFileError)
        except PlanFileError as e:
            pytest.fail(f"exit {status} but {e}")
        for u in plan["uavs"] if status == 0 else ():
            assert (out / f"{u['name']}.waypoints").is_file()
        assert all(not n.startswith(".") or n == ".cmpio.lock" for n in os.listdir(out))  # no temp file left


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(text=SCENARIOS)
def test_cmpio_plan_on_hostile_scenarios_writes_only_into_out(text, earlier_run, tmp_path_factory):
    _check_one(text, earlier_run, tmp_path_factory.mktemp("fuzz"))


@pytest.mark.slow
@settings(
    max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(text=SCENARIOS)
def test_a_thousand_hostile_scenarios_through_cmpio_plan(text, earlier_run, tmp_path_factory):
    _check_one(text, earlier_run, tmp_path_factory.mktemp("fuzz"))
