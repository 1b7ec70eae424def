"""The `.parm` the JSBSim autopilot flies by: a value outside what makes physical sense is refused with
the file, the parameter and the allowed range (a flipped byte in a .parm once reached the flight as an
unexpected UnicodeDecodeError: the corrupted-folder fuzz of `cmpio fly`)."""

from __future__ import annotations

import pytest

from flightsim.errors import FlightError
from flightsim.vehicle_params import vehicle_params
from mission.parm import format_parm, vehicle_parameters
from planner.world.scenario import load_scenario

PAPER = "scenarios/plateau_3uav_paper.toml"


def _profile():
    return load_scenario(PAPER).uavs[0].profile


def test_the_parm_cmpio_writes_is_read_back(tmp_path):
    prof = _profile()
    path = tmp_path / "UAV1.parm"
    path.write_bytes(format_parm("UAV1", vehicle_parameters(0, [24.0, 26.5], 24.0, 20.0, prof.max_bank_deg, 200)))
    p = vehicle_params(prof, path)
    assert p.roll_limit_deg == pytest.approx(prof.max_bank_deg)
    assert (p.airspeed_min_eas_mps, p.airspeed_max_eas_mps, p.wp_loiter_rad_m) == (22.0, 29.0, 200.0)


@pytest.mark.parametrize(
    "line, name",
    [
        ("AIRSPEED_MAX 1e9", "AIRSPEED_MAX"),
        ("ROLL_LIMIT_DEG 180", "ROLL_LIMIT_DEG"),
        ("WP_LOITER_RAD -1e7", "WP_LOITER_RAD"),
        ("NAVL1_PERIOD 0", "NAVL1_PERIOD"),
    ],
)
def test_an_absurd_parameter_names_the_file_the_parameter_and_the_range(tmp_path, line, name):
    path = tmp_path / "UAV1.parm"
    path.write_text(f"# cmpio\n{line}\n")
    with pytest.raises(FlightError, match=rf"UAV1.parm: {name} = .*; allowed \[") as err:
        vehicle_params(_profile(), path)
    assert "\n" not in str(err.value)


def test_a_parm_that_is_not_text_is_a_flight_error(tmp_path):
    path = tmp_path / "UAV1.parm"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(FlightError, match="not UTF-8 text"):
        vehicle_params(_profile(), path)
