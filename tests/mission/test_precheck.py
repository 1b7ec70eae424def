"""validate_mission refuses each kind of bad mission with its own one-line message."""

from __future__ import annotations

import dataclasses
import math
from datetime import UTC, datetime

import pytest

from mission.items import DO_CHANGE_SPEED, NAV_LOITER_UNLIM, NAV_TAKEOFF, NAV_WAYPOINT, Mission, MissionError
from mission.precheck import validate_mission, validate_start_time
from mission.wpl import parse_waypoints
from tests.mission.plans import golden_world
from tests.mission.test_formats import AIRSPEED_RANGE, GOOD

PROFILE = golden_world()[1]  # the world the golden file was built for
BASE = 4000.0


def _good() -> Mission:
    return parse_waypoints(GOOD)


def _with(m: Mission, index: int, **changes) -> Mission:
    items = list(m.items)
    items[index] = dataclasses.replace(items[index], **changes)
    return Mission(items=tuple(items), home_alt_amsl_m=m.home_alt_amsl_m)


def _seq_of(m: Mission, command: int) -> int:
    return next(it.seq for it in m.items if it.command == command and it.seq > 0)


def test_good_mission_passes() -> None:
    validate_mission(_good(), PROFILE, BASE, "UAV1.waypoints", AIRSPEED_RANGE)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda m: _with(m, 6, param2=math.nan), r"item 6: param2: nan is not a finite number"),
        (lambda m: _with(m, 6, lon_deg=math.inf), r"item 6: lon_deg: inf is not a finite number"),
        (lambda m: _with(m, 6, lat_deg=95.0), r"item 6: lat_deg: 95 is out of range"),
        (lambda m: _with(m, 6, param2=300.0), r"item 6: param2: radius 300 m is out of range"),
        (lambda m: _with(m, 6, param2=36.54), r"item 6: param2: acceptance radius 36.54 m must be whole metres"),
        (lambda m: _with(m, 3, param3=0.0), r"item 3: param3: loiter radius 0 m must be whole metres"),
        (lambda m: _with(m, 3, param3=-70000.0), r"item 3: param3: loiter radius -70000 m"),
        (lambda m: _with(m, _seq_of(m, NAV_LOITER_UNLIM), param3=312.5), r"param3: loiter radius 312.5 m"),
        (lambda m: _with(m, _seq_of(m, DO_CHANGE_SPEED), param2=AIRSPEED_RANGE[1] + 0.5),
         r"param2: airspeed 42.5 m/s \(EAS\) is outside the vehicle's \[AIRSPEED_MIN, AIRSPEED_MAX\] = \[35, 42\]"),
        (lambda m: _with(m, _seq_of(m, DO_CHANGE_SPEED), param1=1.0), r"param1: speed type 1"),
        (lambda m: _with(m, 6, alt_m=2000.0), r"item 6: alt_m: .* above the ceiling of profile 'paper'"),
        (lambda m: _with(m, 0, frame=3), r"item 0: command/frame: home must be NAV_WAYPOINT"),
        (lambda m: _with(m, _seq_of(m, NAV_TAKEOFF), command=NAV_WAYPOINT),
         r"the first navigation item after home must be NAV_TAKEOFF"),
        (lambda m: _with(m, 6, seq=9), r"item 6: seq: expected 6, got 9"),
        (lambda m: _with(m, 6, frame=10), r"item 6: frame: 10 is not supported"),
    ],
)  # fmt: skip
def test_bad_missions_are_refused(change, match) -> None:
    with pytest.raises(MissionError, match=match) as err:
        validate_mission(change(_good()), PROFILE, BASE, "UAV1.waypoints", AIRSPEED_RANGE)
    assert str(err.value).startswith("UAV1.waypoints: ") and "\n" not in str(err.value)


def test_start_time() -> None:
    now = datetime(2030, 1, 1, 12, 0, 0, tzinfo=UTC)
    assert validate_start_time("2030-01-01T12:30:00Z", now) == "2030-01-01T12:30:00Z"
    assert validate_start_time("2030-01-01T14:30:00+02:00", now) == "2030-01-01T12:30:00Z"
    for text, match in (("2030-01-01T11:59:59Z", "must be in the future"), ("2030-01-01T12:30:00", "no time zone"),
                        ("noon", "not an ISO-8601 time")):  # fmt: skip
        with pytest.raises(MissionError, match=match) as err:
            validate_start_time(text, now)
        assert str(err.value).startswith("--start-time: ")
