"""The SITL link's mission upload against a scripted vehicle: a cancelled upload is started again, a
refusal is reported, and every item the vehicle asks for is sent as written."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from flightsim.ardupilot.link import LinkError, VehicleLink
from mission.items import MissionItem


class _ScriptedVehicle:
    """Answers MISSION_COUNT with the scripted replies of one upload attempt after another."""

    def __init__(self, attempts: list[list[tuple[str, int]]]) -> None:
        self.attempts = attempts
        self.queue: list[SimpleNamespace] = []
        self.counts = 0
        self.sent: list[int] = []
        self.mav = SimpleNamespace(mission_count_send=self._count, mission_item_int_send=self._item)

    def _count(self, sysid, comp, n, mission_type) -> None:
        script = self.attempts[self.counts]
        self.counts += 1
        self.queue = [SimpleNamespace(get_type=lambda t=t: t, seq=v, type=v) for t, v in script]

    def _item(self, sysid, comp, seq, *rest) -> None:
        self.sent.append(seq)

    def recv_match(self, type=None, blocking=True, timeout=None):  # pymavlink names the argument `type`
        return self.queue.pop(0) if self.queue else None


def _link(vehicle: _ScriptedVehicle) -> VehicleLink:
    link = VehicleLink.__new__(VehicleLink)  # no socket: the scripted vehicle stands in for pymavlink
    link.name, link.sysid, link.m = "UAV1", 1, vehicle
    return link


ITEMS = [
    MissionItem(
        seq=k,
        frame=3,
        command=16,
        current=0,
        autocontinue=1,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        lat_deg=34.0,
        lon_deg=92.0,
        alt_m=300.0,
    )
    for k in range(3)
]
ALL = [("MISSION_REQUEST_INT", 0), ("MISSION_REQUEST_INT", 1), ("MISSION_REQUEST_INT", 2), ("MISSION_ACK", 0)]


def test_a_cancelled_upload_is_started_again() -> None:
    v = _ScriptedVehicle([[("MISSION_REQUEST_INT", 0), ("MISSION_ACK", 15)], ALL])
    _link(v).upload(ITEMS, timeout_s=5.0)
    assert v.counts == 2 and v.sent == [0, 0, 1, 2]


def test_an_upload_cancelled_every_time_is_an_error() -> None:
    v = _ScriptedVehicle([[("MISSION_ACK", 15)]] * 3)
    with pytest.raises(LinkError, match="cancelled by the vehicle 3 times"):
        _link(v).upload(ITEMS, timeout_s=5.0)
    assert v.counts == 3


def test_a_refused_upload_is_not_retried() -> None:
    v = _ScriptedVehicle([[("MISSION_ACK", 5)], ALL])
    with pytest.raises(LinkError, match="refused \\(MISSION_ACK type 5\\)"):
        _link(v).upload(ITEMS, timeout_s=5.0)
    assert v.counts == 1
