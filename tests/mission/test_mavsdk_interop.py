"""Interop: MAVSDK's own importers (MissionRaw `import_qgroundcontrol_mission` for `.plan`,
`import_mission_planner_mission` for `.waypoints`) load every exported file and yield exactly our items.

MAVSDK is an optional test dependency: the test is skipped only when it is not installed. From 4.0 on
the `mavsdk` package is the native binding (libcmavsdk through ctypes): there is no mavsdk_server
process and no socket here. The importers parse locally but hang off a MissionRaw plugin, which needs a
discovered system; a `raw://` connection fed one HEARTBEAT built with pymavlink provides it. The
autopilot type in that heartbeat matters: MAVSDK adds a home item only for ArduPilot.

What MAVSDK 4.1 does with home / seq 0 (see its mission_import.cpp; checked below item by item):
- `.plan`, ArduPilot: a home item is inserted at seq 0 from `plannedHomePosition` (frame 5
  GLOBAL_INT, NAV_WAYPOINT, current 0, params 0), the plan's items follow from seq 1 and the first of
  them gets current 1. So it lines up with our reading (home at 0, then the items), apart from frame
  5 for our 0 (both AMSL) and which item is current.
- `.plan`, PX4: no home item; the plan's items at seq 0.. with current 1 on the first. Our items[1:].
- `.waypoints`, ArduPilot: MAVSDK takes every line as a mission item, including our line 0 (home),
  then inserts a copy of the first item as home (frame 5, current 1). Home therefore appears twice:
  MAVSDK seq 0 (its home) and seq 1 (our home line, frame 0, kept as a flyable NAV_WAYPOINT at home's
  ground altitude) before our takeoff at seq 2. Our items are MAVSDK's items[1:], renumbered.
- `.waypoints`, PX4: every line as is, current 1 only on seq 0: exactly our items (our home line 0
  stays item 0, as PX4 has no home-at-0 convention).
lat/lon become degE7 int32 rounded to nearest; params and z become float32.
"""

from __future__ import annotations

import importlib.util
import os
import time
from pathlib import Path

import numpy as np
import pytest

from mission.export import export_missions
from mission.items import FRAME_GLOBAL, MissionItem
from mission.qgc_plan import parse_plan_fence
from mission.reader import read_mission
from planner.world.scenario import load_scenario
from tests.mission.plans import PAPER_TOML, REPO, dogleg_paths, write_plan_dir

HAVE_MAVSDK = importlib.util.find_spec("mavsdk") is not None

FRAME_GLOBAL_INT = 5  # MAVSDK's frame for the home item it inserts (AMSL, like frame 0)
MAV_AUTOPILOT = {"ardupilot": 3, "px4": 12}  # heartbeat autopilot per firmware
DISCOVERY_TIMEOUT_S = 5.0
TEARDOWN_TIMEOUT_S = 5.0
TASKS = Path(f"/proc/{os.getpid()}/task")  # Linux: one entry per thread of this process, MAVSDK's included


def _threads() -> int | None:
    return len(list(TASKS.iterdir())) if TASKS.is_dir() else None


def _mission_raw(firmware: str):
    """A Mavsdk ground station on a raw:// connection that has seen one heartbeat of a fixed-wing
    autopilot (sysid 1); returns (mavsdk, MissionRaw). The caller destroys the Mavsdk."""
    from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk
    from mavsdk.plugins.mission_raw.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import common as mavlink2

    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert drone.add_any_connection("raw://") == ConnectionResult.SUCCESS
        drone.subscribe_raw_bytes_to_be_sent(lambda _data: None)  # our own heartbeats: go nowhere, quietly
        link = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        heartbeat = mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_FIXED_WING, MAV_AUTOPILOT[firmware], 0, 0, mavlink2.MAV_STATE_STANDBY, 3
        )
        drone.pass_received_raw_bytes(heartbeat.pack(link))
        system = drone.first_autopilot(DISCOVERY_TIMEOUT_S)
        assert system is not None, f"MAVSDK did not discover the heartbeat within {DISCOVERY_TIMEOUT_S} s"
        want = {"ardupilot": Autopilot.ARDUPILOT, "px4": Autopilot.PX4}[firmware]
        assert system.autopilot_type() == want
        return drone, MissionRaw(system)
    except BaseException:
        drone.destroy()
        raise


def _assert_same(got, ours: MissionItem, seq: int, current: int, frame: int | None = None, where: str = "") -> None:
    """One MAVSDK MissionItem against one of ours: the seq and current MAVSDK assigns, then our command,
    frame, autocontinue, params (float32), lat/lon (degE7, within rounding) and alt (1 mm)."""
    f32 = np.float32
    msg = f"{where} seq {seq}: MAVSDK {got}, ours {ours}"
    assert (got.seq, got.current, got.mission_type) == (seq, current, 0), msg
    assert (got.command, got.frame, got.autocontinue) == (
        ours.command,
        ours.frame if frame is None else frame,
        ours.autocontinue,
    ), msg
    assert (f32(got.param1), f32(got.param2), f32(got.param3), f32(got.param4)) == (
        f32(ours.param1),
        f32(ours.param2),
        f32(ours.param3),
        f32(ours.param4),
    ), msg
    assert abs(got.x - ours.lat_deg * 1e7) <= 0.5 + 1e-6 and abs(got.y - ours.lon_deg * 1e7) <= 0.5 + 1e-6, msg
    assert abs(got.z - ours.alt_m) <= 1e-3, msg


FENCE_VERTEX_INCLUSION = 5001  # MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: param1 = the polygon's vertex count
FENCE_CIRCLE_EXCLUSION = 5004  # MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: param1 = radius (m)


def _assert_fence(got, fence, where: str) -> None:
    """MAVSDK's fence items (MISSION_TYPE_FENCE) are our polygon's vertices, then our circles."""
    (polygon,) = fence.polygons
    assert polygon.inclusion and len(fence.circles) >= 1 and not any(c.inclusion for c in fence.circles), where
    assert len(got) == len(polygon.vertices) + len(fence.circles), where
    for item, (lat, lon) in zip(got, polygon.vertices, strict=False):
        assert item.command == FENCE_VERTEX_INCLUSION and item.param1 == len(polygon.vertices), where
        assert abs(item.x - lat * 1e7) <= 0.5 + 1e-6 and abs(item.y - lon * 1e7) <= 0.5 + 1e-6, where
    for item, c in zip(got[len(polygon.vertices) :], fence.circles, strict=True):
        assert item.command == FENCE_CIRCLE_EXCLUSION and item.param1 == pytest.approx(c.radius_m), where
        assert abs(item.x - c.lat_deg * 1e7) <= 0.5 + 1e-6 and abs(item.y - c.lon_deg * 1e7) <= 0.5 + 1e-6, where


@pytest.mark.skipif(not HAVE_MAVSDK, reason="MAVSDK is not installed (pip install 'mavsdk>=4.1,<5')")
@pytest.mark.parametrize(
    ("toml", "firmware", "alt_frame"),
    [
        *((PAPER_TOML, fw, frame) for fw in ("ardupilot", "px4") for frame in ("relative", "amsl")),
        (REPO / "scenarios" / "jacksboro_dem.toml", "ardupilot", "amsl"),  # the raster-terrain scenario
    ],
    ids=lambda v: v.stem if isinstance(v, Path) else v,
)
def test_mavsdk_imports_exactly_our_items(tmp_path: Path, toml: Path, alt_frame: str, firmware: str) -> None:
    scenario = load_scenario(toml)
    folder = write_plan_dir(tmp_path / "run", toml, dogleg_paths(scenario), scenario=scenario)
    export_missions(folder, alt_frame=alt_frame, firmware=firmware)
    threads_before = _threads()
    drone, mission_raw = _mission_raw(firmware)
    try:
        for uav in scenario.uavs:
            # .plan: the QGroundControl importer.
            plan_file = folder / f"{uav.name}.plan"
            ours = read_mission(plan_file).items
            got = mission_raw.import_qgroundcontrol_mission(str(plan_file))
            _assert_fence(got.geofence_items, parse_plan_fence(plan_file.read_bytes(), plan_file), str(plan_file))
            assert got.rally_items == []
            got = got.mission_items
            if firmware == "ardupilot":
                assert len(got) == len(ours), f"{plan_file}: {len(got)} items from MAVSDK, {len(ours)} ours"
                assert ours[0].frame == FRAME_GLOBAL
                _assert_same(got[0], ours[0], 0, 0, FRAME_GLOBAL_INT, where=str(plan_file))
                for i in range(1, len(ours)):
                    _assert_same(got[i], ours[i], i, int(i == 1), where=str(plan_file))
            else:
                assert len(got) == len(ours) - 1, f"{plan_file}: {len(got)} items from MAVSDK, {len(ours) - 1} ours"
                for i, item in enumerate(ours[1:]):
                    _assert_same(got[i], item, i, int(i == 0), where=str(plan_file))

            # .waypoints: the Mission Planner importer.
            wpl = folder / f"{uav.name}.waypoints"
            ours = read_mission(wpl).items
            got = mission_raw.import_mission_planner_mission(str(wpl))
            assert (got.geofence_items, got.rally_items) == ([], [])
            got = got.mission_items
            if firmware == "ardupilot":
                assert len(got) == len(ours) + 1, f"{wpl}: {len(got)} items from MAVSDK, {len(ours)} + 1 expected"
                _assert_same(got[0], ours[0], 0, 1, FRAME_GLOBAL_INT, where=str(wpl))  # MAVSDK's home
                for i, item in enumerate(ours):
                    _assert_same(got[i + 1], item, i + 1, 0, where=str(wpl))
            else:
                assert len(got) == len(ours), f"{wpl}: {len(got)} items from MAVSDK, {len(ours)} ours"
                for i, item in enumerate(ours):
                    assert item.seq == i and item.current == int(i == 0)
                    _assert_same(got[i], item, i, item.current, where=str(wpl))
    finally:
        mission_raw.destroy()
        drone.destroy()
    # No leftovers: destroying the Mavsdk instance ends its threads (there is no server process).
    if threads_before is not None:
        deadline = time.monotonic() + TEARDOWN_TIMEOUT_S
        while _threads() > threads_before and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _threads() <= threads_before, f"MAVSDK left {_threads() - threads_before} threads running"
