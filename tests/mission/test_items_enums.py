"""The MAVLink numbers mission/items.py writes out are pymavlink's enums, one by one."""

from pymavlink.dialects.v20 import common as mav

from mission import items


def test_every_number_is_pymavlinks():
    assert items.NAV_WAYPOINT == mav.MAV_CMD_NAV_WAYPOINT
    assert items.NAV_LOITER_UNLIM == mav.MAV_CMD_NAV_LOITER_UNLIM
    assert items.NAV_LOITER_TURNS == mav.MAV_CMD_NAV_LOITER_TURNS
    assert items.NAV_LOITER_TIME == mav.MAV_CMD_NAV_LOITER_TIME
    assert items.NAV_TAKEOFF == mav.MAV_CMD_NAV_TAKEOFF
    assert items.DO_CHANGE_SPEED == mav.MAV_CMD_DO_CHANGE_SPEED
    assert items.AUTOPILOT_ARDUPILOTMEGA == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert items.AUTOPILOT_PX4 == mav.MAV_AUTOPILOT_PX4
    assert items.VEHICLE_FIXED_WING == mav.MAV_TYPE_FIXED_WING
    assert items.SPEED_TYPE_AIRSPEED == mav.SPEED_TYPE_AIRSPEED
    assert items.FRAME_GLOBAL == mav.MAV_FRAME_GLOBAL
    assert items.FRAME_MISSION == mav.MAV_FRAME_MISSION
    assert items.FRAME_GLOBAL_RELATIVE_ALT == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert items.FRAME_GLOBAL_TERRAIN_ALT == mav.MAV_FRAME_GLOBAL_TERRAIN_ALT
