"""Corrupted run folders (slow): 300 folders, each an exported plan folder with one file broken at
random (cut short, bytes flipped, a JSON value replaced by a hostile one, a FIFO or a link to a device in
its place). Every reader a command uses answers with its one-line error or reads it: no other
exception, no hang. Then the commands themselves on such folders (150 for `cmpio mission`, 200 for
`cmpio fly`, 60 flown folders for `cmpio replay`): exit 0 or 2, and on exit 2 one line and the folder
exactly as it was."""

import json
import os
import shutil
import signal
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from flightsim.errors import FlightError
from flightsim.flight_inputs import load_flight_scenario, read_uav_mission
from flightsim.plan_folder import read_plan_folder
from mission.export import export_missions
from mission.items import MissionError
from mission.reader import plan_digest, read_schedule
from planner.world.scenario import load_scenario
from tests.cli.in_process import run_cmpio
from tests.mission.plans import PAPER_TOML, dogleg_paths, write_plan_dir

HOSTILE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**40), 10**40),
    st.floats(),
    st.text(max_size=8),
    st.just("1" + "0" * 400),
    st.just([[[[[[[[[[]]]]]]]]]]),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    scenario = load_scenario(PAPER_TOML)
    folder = write_plan_dir(
        tmp_path_factory.mktemp("exported") / "run", PAPER_TOML, dogleg_paths(scenario), scenario=scenario
    )
    export_missions(folder)
    return folder


def _replace_json_value(obj, path: list[int], value):
    """Replace the value reached by following `path` (indices into keys/items, wrapped) with `value`."""
    node = obj
    for k, step in enumerate(path):
        if isinstance(node, dict) and node:
            key = sorted(node)[step % len(node)]
            if k == len(path) - 1 or not isinstance(node[key], dict | list):
                node[key] = value
                return obj
            node = node[key]
        elif isinstance(node, list) and node:
            i = step % len(node)
            if k == len(path) - 1 or not isinstance(node[i], dict | list):
                node[i] = value
                return obj
            node = node[i]
        else:
            return value
    return obj


def _read_everything(folder: Path) -> None:
    scenario = load_flight_scenario(folder)
    read_plan_folder(folder)
    digest = plan_digest(folder)
    for u in scenario.uavs:
        read_uav_mission(folder, u.name, scenario)
        read_schedule(folder / f"{u.name}.schedule.json", digest)


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def _corrupt(exported, tmp_path_factory, data, only=None) -> tuple[Path, Path, str]:
    """A copy of the exported folder with one file (of `only`, if given) broken as the module docstring says."""
    folder = tmp_path_factory.mktemp("corrupt") / "run"
    shutil.copytree(exported, folder)
    files = sorted(p.name for p in folder.iterdir() if p.is_file() and (only is None or p.name in only))
    victim = folder / data.draw(st.sampled_from(files))
    how = data.draw(st.sampled_from(["cut", "flip", "json", "fifo", "device", "empty"]))
    raw = victim.read_bytes()
    if how == "cut":
        victim.write_bytes(raw[: data.draw(st.integers(0, max(0, len(raw) - 1)))])
    elif how == "flip":
        b = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            if b:
                b[data.draw(st.integers(0, len(b) - 1))] = data.draw(st.integers(0, 255))
        victim.write_bytes(bytes(b))
    elif how == "json" and victim.suffix in (".json", ".plan"):
        obj = json.loads(raw)
        path = data.draw(st.lists(st.integers(0, 50), min_size=1, max_size=6))
        victim.write_text(json.dumps(_replace_json_value(obj, path, data.draw(HOSTILE))))
    elif how == "fifo":
        victim.unlink()
        os.mkfifo(victim)
    elif how == "device":
        victim.unlink()
        victim.symlink_to("/dev/zero")
    else:
        victim.write_bytes(b"")
    return folder, victim, how


@pytest.mark.slow
@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_corrupted_run_folders_give_one_line_errors(exported, tmp_path_factory, data):
    folder, victim, how = _corrupt(exported, tmp_path_factory, data)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(20)
    try:
        _read_everything(folder)
    except (FlightError, MissionError) as err:
        assert "\n" not in str(err), str(err)
    except _Hang:
        pytest.fail(f"a reader hung on {victim.name} ({how})")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _snapshot(folder: Path) -> dict:
    """Every entry of the folder as it is on disk (links and FIFOs too, never followed), but the lock."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.name == ".cmpio.lock":
            continue
        st_ = p.lstat()
        kind = "link" if p.is_symlink() else "fifo" if p.is_fifo() else "dir" if p.is_dir() else "file"
        out[str(p.relative_to(folder))] = (
            kind,
            st_.st_mode,
            os.readlink(p) if kind == "link" else p.read_bytes() if kind == "file" else None,
        )
    return out


def _cmpio(argv: list[str], seconds: int) -> tuple[int, str]:
    return run_cmpio(argv, seconds)


def _exit_2_leaves_the_folder(folder: Path, before: dict, status: int, err: str, what: str) -> None:
    if status == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("cmpio: error: "), err
        assert _snapshot(folder) == before, (what, lines[0])


@pytest.mark.slow
@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_cmpio_mission_on_a_corrupted_folder_exits_2_with_the_folder_unchanged_or_succeeds(
    exported, tmp_path_factory, data
):
    # the files `cmpio mission` reads (it rewrites the others)
    folder, victim, how = _corrupt(exported, tmp_path_factory, data, only=("plan.json", "scenario.toml"))
    before = _snapshot(folder)
    status, err = _cmpio(["mission", str(folder)], 60)
    event(f"cmpio mission exit {status}")
    assert status in (0, 2), (victim.name, how, status, err)
    _exit_2_leaves_the_folder(folder, before, status, err, f"{victim.name} ({how})")


class _ReachedFlight(BaseException):
    """Raised in place of the flight: every input was read and accepted (a BaseException, so that the
    command line's catch-all for unexpected errors lets it through)."""


@pytest.mark.slow
@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_cmpio_fly_on_a_corrupted_folder_exits_2_with_the_folder_unchanged_or_gets_to_the_flight(
    exported, tmp_path_factory, data, monkeypatch
):
    """Every file `cmpio fly` reads, broken; the flight itself is replaced by a sentinel (what is tested is
    the reading: a flight of accepted inputs is the flight tests' business)."""
    import flightsim.jsbsim_engine

    def no_flight(*_args, **_kwargs):
        raise _ReachedFlight()

    monkeypatch.setattr(flightsim.jsbsim_engine, "simulate", no_flight)
    folder, victim, how = _corrupt(exported, tmp_path_factory, data)
    before = _snapshot(folder)
    try:
        status, err = _cmpio(["fly", str(folder)], 60)
    except _ReachedFlight:
        event("cmpio fly reached the flight")
        return
    event(f"cmpio fly exit {status}")
    assert status == 2, (victim.name, how, status, err)
    _exit_2_leaves_the_folder(folder, before, status, err, f"{victim.name} ({how})")


@pytest.fixture(scope="module")
def flown(exported, tmp_path_factory) -> Path:
    """The exported folder after one flight: trajectories, flight.json and tlogs to break as well."""
    from flightsim.fly import fly_plan_dir

    folder = tmp_path_factory.mktemp("flown") / "run"
    shutil.copytree(exported, folder)
    fly_plan_dir(folder, progress=False)
    return folder


@pytest.mark.slow
@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_cmpio_replay_on_a_corrupted_folder_exits_2_with_the_folder_unchanged_or_succeeds(
    flown, tmp_path_factory, data
):
    folder, victim, how = _corrupt(flown, tmp_path_factory, data)
    before = _snapshot(folder)
    status, err = _cmpio(["replay", str(folder)], 120)
    event(f"cmpio replay exit {status}")
    assert status in (0, 2), (victim.name, how, status, err)
    _exit_2_leaves_the_folder(folder, before, status, err, f"{victim.name} ({how})")
