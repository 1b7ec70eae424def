"""`.waypoints` and `.plan`: byte-exact golden file, reader/writer round trips, malformed files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.export import export_missions
from mission.items import Mission, MissionError, MissionItem
from mission.precheck import validate_mission
from mission.qgc_plan import format_plan, parse_plan
from mission.reader import read_mission, read_schedule
from mission.wpl import format_waypoints, parse_waypoints
from tests.mission.plans import GOLDEN_ORIGIN, PAPER_TOML, build_one, golden_world, write_plan_dir

GOLDEN = Path(__file__).parent / "golden"
# A small hand-made path over a hand-made world, independent of the bundled scenario files: origin
# 34 N 92 E at 4000 m, flat ground 50 m above the base altitude, a 40-60 m/s profile with 30 deg bank.
# Start, two bends, target; T = 600 s.
HAND_MADE = {"UAV1": [[0.0, 0.0, 300.0], [6000.0, 3000.0, 600.0], [12000.0, 14000.0, 900.0],
                      [20000.0, 19800.0, 1000.0]]}  # fmt: skip


# The golden UAV's .parm range: floor(37.71 - 2), ceil(39.04 + 2) around its EAS items.
AIRSPEED_RANGE = (35.0, 42.0)


def build_golden_mission(alt_frame: str = "relative") -> Mission:
    built, _, _ = build_one(np.array(HAND_MADE["UAV1"]), 600.0, alt_frame)
    validate_mission(built.mission, golden_world()[1], GOLDEN_ORIGIN.base_altitude_msl_m, "golden", AIRSPEED_RANGE)
    return built.mission


def test_golden_waypoints_byte_exact() -> None:
    got = format_waypoints(build_golden_mission())
    assert got == (GOLDEN / "UAV1.waypoints").read_bytes()
    # The format's invariants, spelled out.
    lines = got.split(b"\n")
    assert lines[0] == b"QGC WPL 110" and lines[-1] == b"" and b"\r" not in got
    for ln in lines[1:-1]:
        fields = ln.split(b"\t")
        assert len(fields) == 12
        assert all(f.lstrip(b"-").isdigit() for f in (fields[i] for i in (0, 1, 2, 3, 11)))
        assert len(fields[8].split(b".")[1]) == 8 and len(fields[9].split(b".")[1]) == 8
    # Home on the flat ground (4050 m AMSL), takeoff to 300 m above the base = 250 m above home; the hold
    # (line 4) and the route start S (line 6) at the same altitude.
    assert lines[1].split(b"\t")[10] == b"4050.000000" and lines[2].split(b"\t")[10] == b"250.000000"
    assert lines[4].split(b"\t")[10] == lines[6].split(b"\t")[10] == b"250.000000"


# ---------------------------------------------------------------- round trips (Hypothesis)


def _dec(lo: float, hi: float, places: int):
    return st.floats(lo, hi, allow_nan=False).map(lambda x: round(x, places))


@st.composite
def missions(draw) -> Mission:
    n = draw(st.integers(1, 12))
    home_alt = draw(_dec(-400.0, 9000.0, 6))
    items = [MissionItem(0, 1, 0, 16, 0.0, 0.0, 0.0, 0.0, draw(_dec(-90, 90, 8)), draw(_dec(-180, 180, 8)),
                         home_alt, 1)]  # fmt: skip
    for seq in range(1, n):
        p = [draw(_dec(-1e5, 1e5, 6)) for _ in range(4)]
        items.append(MissionItem(
            seq, 0, draw(st.sampled_from([0, 2, 3])), draw(st.sampled_from([16, 17, 19, 22, 178])), *p,
            draw(_dec(-90, 90, 8)), draw(_dec(-180, 180, 8)), draw(_dec(-1000, 20000, 6)),
            draw(st.integers(0, 1)),
        ))  # fmt: skip
    return Mission(items=tuple(items), home_alt_amsl_m=home_alt)


@settings(max_examples=200, deadline=None)
@given(missions())
def test_waypoints_round_trip(m: Mission) -> None:
    data = format_waypoints(m)
    back = parse_waypoints(data)
    assert back == m
    assert format_waypoints(back) == data


@settings(max_examples=200, deadline=None)
@given(missions(), st.sampled_from([3, 12]), _dec(1.0, 100.0, 6))
def test_plan_round_trip(m: Mission, firmware: int, cruise: float) -> None:
    data = format_plan(m, firmware, cruise)
    back = parse_plan(data)
    assert back == m
    assert format_plan(back, firmware, cruise) == data


def test_read_mission_by_suffix_and_schedule(tmp_path: Path) -> None:
    folder = write_plan_dir(tmp_path / "run", PAPER_TOML, HAND_MADE, arrival_time_s=600.0)
    export_missions(folder)
    assert read_mission(folder / "UAV1.waypoints") == read_mission(folder / "UAV1.plan")
    s = read_schedule(folder / "UAV1.schedule.json")
    assert s["name"] == "UAV1" and s["arrival_time_s"] == 600.0
    with pytest.raises(MissionError, match=r"unknown mission file type '\.txt'"):
        read_mission(folder / "UAV1.txt")
    with pytest.raises(MissionError, match="no such mission file"):
        read_mission(folder / "nope.waypoints")


# ---------------------------------------------------------------- malformed .waypoints

GOOD = (GOLDEN / "UAV1.waypoints").read_bytes()


def _bad(tmp_path: Path, data: bytes, match: str, name: str = "bad.waypoints") -> str:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(MissionError, match=match) as err:
        read_mission(path)
    msg = str(err.value)
    assert msg.startswith(str(path)) and "\n" not in msg
    return msg


def _replace_field(line_no: int, col: int, value: bytes) -> bytes:
    lines = GOOD.split(b"\n")
    fields = lines[line_no - 1].split(b"\t")
    fields[col - 1] = value
    lines[line_no - 1] = b"\t".join(fields)
    return b"\n".join(lines)


def test_crlf_is_accepted() -> None:
    assert parse_waypoints(GOOD.replace(b"\n", b"\r\n")) == parse_waypoints(GOOD)


def test_missing_final_newline_is_accepted() -> None:
    assert parse_waypoints(GOOD.rstrip(b"\n")) == parse_waypoints(GOOD)


def test_wrong_header(tmp_path: Path) -> None:
    _bad(tmp_path, GOOD.replace(b"QGC WPL 110", b"QGC WPL 100", 1), r"line 1: header: expected 'QGC WPL 110'")


def test_eleven_fields(tmp_path: Path) -> None:
    lines = GOOD.split(b"\n")
    lines[3] = lines[3].rsplit(b"\t", 1)[0]
    _bad(tmp_path, b"\n".join(lines), r"line 4: expected 12 TAB-separated fields, got 11")


def test_spaces_instead_of_tabs(tmp_path: Path) -> None:
    lines = GOOD.split(b"\n")
    lines[2] = lines[2].replace(b"\t", b" ")
    _bad(
        tmp_path,
        b"\n".join(lines),
        r"line 3: expected 12 TAB-separated fields, got 1 \(fields must be separated",
    )


def test_bom(tmp_path: Path) -> None:
    _bad(tmp_path, b"\xef\xbb\xbf" + GOOD, r"line 1: starts with a UTF-8 byte-order mark")


def test_nan(tmp_path: Path) -> None:
    _bad(
        tmp_path,
        _replace_field(4, 6, b"nan"),
        r"line 4: field 'param2' \(column 6\): 'nan' is not a finite number",
    )


def test_inf_latitude(tmp_path: Path) -> None:
    _bad(tmp_path, _replace_field(5, 9, b"inf"), r"line 5: field 'lat_deg' \(column 9\): 'inf' is not a finite")


def test_float_in_integer_column(tmp_path: Path) -> None:
    _bad(
        tmp_path,
        _replace_field(3, 4, b"22.0"),
        r"line 3: field 'command' \(column 4\): '22\.0' is not an integer",
    )


def test_not_a_number(tmp_path: Path) -> None:
    _bad(
        tmp_path,
        _replace_field(3, 11, b"12,5"),
        r"line 3: field 'alt_m' \(column 11\): '12,5' is not a number",
    )


def test_latitude_out_of_range(tmp_path: Path) -> None:
    _bad(tmp_path, _replace_field(4, 9, b"91.0"), r"line 4: field 'lat_deg' \(column 9\): 91 is out of range")


def test_comment_and_blank_lines(tmp_path: Path) -> None:
    lines = GOOD.split(b"\n")
    _bad(tmp_path, b"\n".join([*lines[:2], b"# eta 12 s", *lines[2:]]), r"line 3: comment line")
    _bad(tmp_path, b"\n".join([*lines[:2], b"", *lines[2:]]), r"line 3: blank line")


def test_sequence_gap(tmp_path: Path) -> None:
    _bad(tmp_path, _replace_field(4, 1, b"7"), r"line 4: field 'seq' \(column 1\): expected 2, got 7")


def test_empty_and_header_only(tmp_path: Path) -> None:
    _bad(tmp_path, b"", r"is empty")
    _bad(tmp_path, b"QGC WPL 110\n", r"has no items")


def test_home_not_amsl(tmp_path: Path) -> None:
    _bad(tmp_path, _replace_field(2, 3, b"3"), r"line 2: field 'frame': home \(seq 0\) must be in frame 0")


# ---------------------------------------------------------------- malformed .plan


def _plan_obj() -> dict:
    m = parse_waypoints(GOOD)
    return json.loads(format_plan(m, 3, 50.0))


def _bad_plan(tmp_path: Path, obj: object, match: str) -> str:
    return _bad(tmp_path, json.dumps(obj).encode(), match, name="bad.plan")


def test_plan_missing_keys(tmp_path: Path) -> None:
    for key in ("fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"):
        obj = _plan_obj()
        del obj[key]
        _bad_plan(tmp_path, obj, rf"{key}: missing required key")
    obj = _plan_obj()
    del obj["mission"]["plannedHomePosition"]
    _bad_plan(tmp_path, obj, r"mission\.plannedHomePosition: missing required key")


def test_plan_bad_items(tmp_path: Path) -> None:
    obj = _plan_obj()
    obj["mission"]["items"][2]["params"] = obj["mission"]["items"][2]["params"][:6]
    _bad_plan(tmp_path, obj, r"mission\.items\[2\]\.params: must hold exactly 7 values, got 6")
    obj = _plan_obj()
    obj["mission"]["items"][1]["params"][4] = None
    _bad_plan(tmp_path, obj, r"mission\.items\[1\]\.params\[4\]: must be a number")
    obj = _plan_obj()
    obj["mission"]["items"][0]["type"] = "ComplexItem"
    _bad_plan(tmp_path, obj, r"mission\.items\[0\]\.type: only SimpleItem is supported")
    obj = _plan_obj()
    obj["mission"]["items"][0]["command"] = 22.5
    _bad_plan(tmp_path, obj, r"mission\.items\[0\]\.command: must be an integer")


def test_plan_not_json_and_nan(tmp_path: Path) -> None:
    _bad(tmp_path, b'{"fileType": "Plan",\n "version": }', r"line 2 column \d+: not valid JSON", name="x.plan")
    text = json.dumps(_plan_obj()).replace('"cruiseSpeed": 50.0', '"cruiseSpeed": NaN')
    _bad(tmp_path, text.encode(), r"NaN is not allowed", name="x.plan")


def test_plan_null_param_reads_as_nan() -> None:
    obj = _plan_obj()
    obj["mission"]["items"][0]["params"][3] = None  # QGroundControl writes null for an unused param
    m = parse_plan(json.dumps(obj).encode())
    assert m.items[1].param4 != m.items[1].param4  # NaN
