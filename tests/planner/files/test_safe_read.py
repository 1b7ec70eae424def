"""Hostile and broken input files: each case from the reliability issue gets the one-line error of its
reader, never a traceback, a hang or a memory blow-up (planner.files.safe_read and the readers using it)."""

import json
import os
import re
import shutil
import threading
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flightsim.errors import FlightError
from flightsim.plan_folder import read_trajectory
from mission.items import MissionError
from mission.reader import read_json_object, read_mission
from planner.files.safe_read import MAX_DEPTH, depth, loads_json, read_regular_bytes
from planner.world.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[3]
PAPER = ROOT / "scenarios" / "plateau_3uav_paper.toml"


def _one_line(err) -> str:
    text = str(err.value)
    assert "\n" not in text
    return text


def _scenario(tmp_path, old: str, new: str) -> Path:
    text = PAPER.read_text()
    assert old in text
    p = tmp_path / "s.toml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_an_integer_too_large_for_a_float_in_a_float_key(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(re.sub(r"(?m)^lat_deg = .*$", "lat_deg = 1" + "0" * 309, PAPER.read_text(), count=1))
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "origin.lat_deg: must be a finite number in" in _one_line(err)
    assert "an integer of 310 digits" in str(err.value)


@pytest.mark.parametrize("value", ["[" * 1000 + "]" * 1000, "{a = " * 400 + "1" + "}" * 400])
def test_deep_nesting_in_a_toml_value(tmp_path, value):
    p = _scenario(tmp_path, 'name = "', f'deep = {value}\nname = "')
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "nested too deeply" in _one_line(err) or "not valid TOML" in str(err.value)


def test_a_thousand_part_table_header(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[" + ".".join(f"a{i}" for i in range(1000)) + "]\nx = 1\n")
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "nested too deeply" in _one_line(err)


def test_dev_zero_as_a_scenario_is_refused_before_reading():
    with pytest.raises(ScenarioError) as err:
        load_scenario("/dev/zero")
    assert "is not a regular file" in _one_line(err)


def test_an_oversize_scenario(tmp_path):
    p = tmp_path / "big.toml"
    p.write_bytes(b"# " + b"x" * (1 << 20) + b"\n")
    with pytest.raises(ScenarioError, match=r"too large for a scenario file; allowed up to 1048576 bytes"):
        load_scenario(p)


def test_a_fifo_in_place_of_a_trajectory_does_not_hang(tmp_path):
    fifo = tmp_path / "UAV1.trajectory.csv"
    os.mkfifo(fifo)
    box = {}

    def read():
        try:
            read_trajectory(fifo, "UAV1")
        except FlightError as err:
            box["err"] = str(err)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    t.join(10.0)
    assert not t.is_alive(), "reading a FIFO hung"
    assert "is not a regular file" in box["err"]


@pytest.mark.parametrize(
    "text, why",
    [
        ('{"a": ' + "1" + "0" * 400 + "}", "an integer of 401 digits is not allowed"),
        ('{"a": 1e400}', "does not fit a float"),
        ('{"a": NaN}', "NaN is not allowed"),
        ('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
        ('{"a": ' + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1) + "}", "nested too deeply"),
    ],
)
def test_json_numbers_and_nesting_no_reader_can_use(tmp_path, text, why):
    p = tmp_path / "x.schedule.json"
    p.write_text(text)
    with pytest.raises(MissionError) as err:
        read_json_object(p, "schedule")
    assert why in _one_line(err)
    with pytest.raises(FlightError, match=why):
        loads_json(text, p, FlightError)


def test_the_nesting_that_cmpio_writes_is_allowed():
    obj = {"uavs": [{"legs": [{"wind_mps": [1.0, 2.0]}]}]}
    assert depth(obj) == 6 and loads_json(json.dumps(obj), "x", ValueError) == obj


def test_a_plan_file_and_a_mission_that_are_not_regular_files(tmp_path):
    os.mkfifo(tmp_path / "UAV1.plan")
    with pytest.raises(MissionError, match="is not a regular file"):
        read_mission(tmp_path / "UAV1.plan")
    (tmp_path / "UAV1.waypoints").mkdir()
    with pytest.raises(MissionError, match="is a folder, not a mission file"):
        read_mission(tmp_path / "UAV1.waypoints")
    with pytest.raises(MissionError, match="no such mission file"):
        read_mission(tmp_path / "UAV2.waypoints")


def test_a_symlink_to_a_device_is_refused(tmp_path):
    link = tmp_path / "plan.json"
    link.symlink_to("/dev/zero")
    with pytest.raises(FlightError, match="is not a regular file"):
        read_regular_bytes(link, "JSON", "json", FlightError)


@pytest.mark.parametrize("name", ["a $\\frac{x}$ b", "x" * 65, "tab\there", "ü-plateau"])
def test_scenario_names_outside_the_safe_set(tmp_path, name):
    p = _scenario(tmp_path, 'name = "plateau_3uav_paper"', f"name = {json.dumps(name)}")
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "name: " in _one_line(err) and "at most 64 characters" in str(err.value)


@pytest.mark.parametrize("name", ["UAV$1", "U" * 33, "ÜAV", "a b"])
def test_uav_names_outside_the_safe_set(tmp_path, name):
    p = _scenario(tmp_path, 'name = "UAV1"', f"name = {json.dumps(name)}")
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "uavs[0].name: " in _one_line(err) and "at most 32 characters" in str(err.value)


@settings(max_examples=200, deadline=None)
@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
        lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=4), kids, max_size=4),
        max_leaves=30,
    )
)
def test_any_json_value_is_an_object_or_the_one_line_error(tmp_path_factory, value):
    p = tmp_path_factory.mktemp("j") / "x.json"
    p.write_text(json.dumps(value))
    try:
        obj = read_json_object(p, "schedule")
    except MissionError as err:
        assert "\n" not in str(err)
    else:
        assert isinstance(obj, dict)


def test_a_full_disk_names_the_file_and_leaves_no_temp(tmp_path, monkeypatch):
    from planner.files import atomic

    real = os.fsync

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    target = tmp_path / "plan.json"
    with pytest.raises(OSError) as err:
        atomic.write_bytes_atomic(target, b"{}")
    monkeypatch.setattr(atomic.os, "fsync", real)
    assert err.value.filename == str(target) and err.value.strerror == "No space left on device"
    assert list(tmp_path.iterdir()) == []


def test_figures_never_follow_a_planted_link(tmp_path):
    from flightsim.figures import write_figures

    folder = tmp_path / "run"
    folder.mkdir()
    shutil.copy(PAPER, folder / "scenario.toml")
    (folder / "plan.json").write_text("{}")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (folder / "figures").symlink_to(elsewhere)
    with pytest.raises(FlightError) as err:
        write_figures(folder)
    assert "is a symbolic link" in str(err.value) or "plan.json" in str(err.value)
    assert list(elsewhere.iterdir()) == []
