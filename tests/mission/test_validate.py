"""validate_mission refuses each kind of bad mission with its own one-line message."""

from __future__ import annotations

import dataclasses
import math

import pytest

from mission.items import DO_CHANGE_SPEED, NAV_TAKEOFF, NAV_WAYPOINT, Mission, MissionError
from mission.validate import validate_mission
from mission.wpl import parse_waypoints
from tests.mission.plans import golden_world
from tests.mission.test_formats import GOOD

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
    validate_mission(_good(), PROFILE, BASE, "UAV1.waypoints")


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda m: _with(m, 3, param2=math.nan), r"item 3: param2: nan is not a finite number"),
        (lambda m: _with(m, 4, lon_deg=math.inf), r"item 4: lon_deg: inf is not a finite number"),
        (lambda m: _with(m, 3, lat_deg=95.0), r"item 3: lat_deg: 95 is out of range"),
        (lambda m: _with(m, 3, param2=300.0), r"item 3: param2: radius 300 m is out of range"),
        (lambda m: _with(m, _seq_of(m, DO_CHANGE_SPEED), param2=PROFILE.max_mps + 5.0),
         rf"param2: airspeed {PROFILE.max_mps + 5.0:g} m/s is outside profile '{PROFILE.name}'"),
        (lambda m: _with(m, _seq_of(m, DO_CHANGE_SPEED), param1=1.0), r"param1: speed type 1"),
        (lambda m: _with(m, 4, alt_m=2000.0), r"item 4: alt_m: .* above the ceiling of profile 'paper'"),
        (lambda m: _with(m, 0, frame=3), r"item 0: command/frame: home must be NAV_WAYPOINT"),
        (lambda m: _with(m, _seq_of(m, NAV_TAKEOFF), command=NAV_WAYPOINT),
         r"the first navigation item after home must be NAV_TAKEOFF"),
        (lambda m: _with(m, 3, seq=9), r"item 3: seq: expected 3, got 9"),
        (lambda m: _with(m, 3, frame=10), r"item 3: frame: 10 is not supported"),
    ],
)  # fmt: skip
def test_bad_missions_are_refused(change, match) -> None:
    with pytest.raises(MissionError, match=match) as err:
        validate_mission(change(_good()), PROFILE, BASE, "UAV1.waypoints")
    assert str(err.value).startswith("UAV1.waypoints: ") and "\n" not in str(err.value)
