"""`.parm` content: airspeed range around every commanded EAS, the stall-side floor, the fixed values."""

from __future__ import annotations

from mission.parm import format_parm, parse_parm, vehicle_parameters


def test_parameters_and_range() -> None:
    p = vehicle_parameters(2, [39.5, 40.27, 38.03], 40.27, 31.6, 30.0, 332)
    assert p["SYSID_THISMAV"] == 3
    assert p["AIRSPEED_MIN"] == 36 and p["AIRSPEED_MAX"] == 43 and p["AIRSPEED_CRUISE"] == 40.27
    assert (p["ROLL_LIMIT_DEG"], p["NAVL1_LIM_BANK"], p["WP_LOITER_RAD"], p["RTL_RADIUS"]) == (30.0, 0, 332, 332)
    assert (p["WP_RADIUS"], p["TKOFF_THR_MAX"], p["MIS_RESTART"]) == (20, 100, 0)
    assert p["TKOFF_OPTIONS"] == 1  # TECS sets the takeoff climb's throttle: no 90 m/s end of takeoff


def test_floor_is_raised_to_the_stall_side_but_never_above_a_command() -> None:
    p = vehicle_parameters(0, [33.2, 34.0], 33.2, 32.7, 30.0, 300)
    assert p["AIRSPEED_MIN"] == 32  # floor(33.2 - 2) = 31 raised to floor(32.7)
    assert p["AIRSPEED_MIN"] <= 33.2


def test_file_format_round_trip() -> None:
    p = vehicle_parameters(0, [40.0], 40.0, 30.0, 30.0, 332)
    data = format_parm("UAV1", p)
    text = data.decode()
    assert text.startswith("# UAV1.parm") and "param load UAV1.parm" in text and "Load from file" in text
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    assert lines[0] == "SYSID_THISMAV 1" and all(len(ln.split()) == 2 for ln in lines)
    assert parse_parm(data, "UAV1.parm") == {k: float(v) for k, v in p.items()}


def test_a_parm_that_is_not_text_or_not_finite_is_a_one_line_error() -> None:
    import pytest

    from mission.items import MissionError

    for data, fragment in (
        (b"\x80AIRSPEED_MIN 20\n", "not UTF-8 text"),
        (b"AIRSPEED_MIN nan\n", "must be a finite number"),
        (b"AIRSPEED_MIN inf\n", "must be a finite number"),
        (b"AIRSPEED_MIN\n", "expected `NAME VALUE`"),
    ):
        with pytest.raises(MissionError, match=fragment) as err:
            parse_parm(data, "UAV1.parm")
        assert str(err.value).startswith("UAV1.parm: ") and "\n" not in str(err.value)
