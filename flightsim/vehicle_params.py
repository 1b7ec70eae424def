"""The ArduPlane parameters the JSBSim autopilot flies by: the UAV's `.parm` over plane-jet's defaults.

The SITL engine loads ArduPilot's `plane.parm` + `plane-jet.parm`, then the UAV's `.parm`
(flightsim/ardupilot/engine.py); the values that shape the timing are repeated here so that the
JSBSim engine flies the same numbers without an ArduPilot tree: the L1 period and damping
(AP_L1_Control), the TECS climb/sink limits that bound the speed-demand rate (AP_TECS
`_update_speed_demand`), the waypoint and loiter radii, the bank and airspeed limits. A name in the
`.parm` overrides the default; a missing `.parm` (hand-built missions) leaves the profile's bank and
speed limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from flightsim.errors import FlightError
from mission.items import MissionError
from mission.parm import parse_parm
from planner.files.folder import PlanFolder
from planner.world.scenario import Profile


@dataclass(frozen=True)
class VehicleParams:
    roll_limit_deg: float
    airspeed_min_eas_mps: float | None  # None: the profile's TAS limits apply
    airspeed_max_eas_mps: float | None
    airspeed_cruise_eas_mps: float | None
    wp_radius_m: float = 90.0  # plane.parm WP_RADIUS
    wp_loiter_rad_m: float = 150.0
    navl1_period_s: float = 17.0  # plane-jet.parm NAVL1_PERIOD
    navl1_damping: float = 0.75
    navl1_xtrack_i: float = 0.02  # AP_L1_Control XTRACK_I default
    tecs_clmb_max_mps: float = 15.0  # plane-jet.parm TECS_CLMB_MAX
    tecs_sink_min_mps: float = 10.0  # plane-jet.parm TECS_SINK_MIN

    @property
    def roll_limit_rad(self) -> float:
        return math.radians(self.roll_limit_deg)


_NAMES = {
    "ROLL_LIMIT_DEG": "roll_limit_deg",
    "AIRSPEED_MIN": "airspeed_min_eas_mps",
    "AIRSPEED_MAX": "airspeed_max_eas_mps",
    "AIRSPEED_CRUISE": "airspeed_cruise_eas_mps",
    "WP_RADIUS": "wp_radius_m",
    "WP_LOITER_RAD": "wp_loiter_rad_m",
    "NAVL1_PERIOD": "navl1_period_s",
    "NAVL1_DAMPING": "navl1_damping",
    "NAVL1_XTRACK_I": "navl1_xtrack_i",
    "TECS_CLMB_MAX": "tecs_clmb_max_mps",
    "TECS_SINK_MIN": "tecs_sink_min_mps",
}


# What makes physical sense for a fixed-wing UAV (ArduPilot's own ranges are narrower for most): airspeeds
# under Mach 1, a bank under 90 deg, radii under 100 km; a value outside is a damaged or foreign file.
_RANGES = {
    "roll_limit_deg": (1.0, 89.0),
    "airspeed_min_eas_mps": (0.0, 340.0),
    "airspeed_max_eas_mps": (0.0, 340.0),
    "airspeed_cruise_eas_mps": (0.0, 340.0),
    "wp_radius_m": (0.0, 100_000.0),
    "wp_loiter_rad_m": (-100_000.0, 100_000.0),
    "navl1_period_s": (1.0, 120.0),
    "navl1_damping": (0.1, 2.0),
    "navl1_xtrack_i": (0.0, 1.0),
    "tecs_clmb_max_mps": (0.1, 100.0),
    "tecs_sink_min_mps": (0.1, 100.0),
}


def vehicle_params(profile: Profile, parm_path: Path | None = None, folder: PlanFolder | None = None) -> VehicleParams:
    """Defaults from the profile and plane-jet, overridden by the `.parm` if it exists (read through
    `folder`, the PlanFolder it belongs to, or its own folder's)."""
    p = VehicleParams(
        roll_limit_deg=profile.max_bank_deg,
        airspeed_min_eas_mps=None,
        airspeed_max_eas_mps=None,
        airspeed_cruise_eas_mps=None,
    )
    if parm_path is None or not Path(parm_path).is_file():
        return p
    try:
        parm_path = Path(parm_path)
        folder = folder if folder is not None and folder.path == parm_path.parent else PlanFolder(parm_path.parent)
        data = folder.read(parm_path.name, "parameter", "parameters", FlightError)
        values = parse_parm(data, str(parm_path))
    except MissionError as err:
        raise FlightError(str(err)) from None
    over = {field: values[name] for name, field in _NAMES.items() if name in values}
    for name, field in _NAMES.items():
        lo, hi = _RANGES[field]
        if name in values and not lo <= values[name] <= hi:
            raise FlightError(f"{parm_path}: {name} = {values[name]:g}; allowed [{lo:g}, {hi:g}]")
    if "wp_loiter_rad_m" in over:
        over["wp_loiter_rad_m"] = abs(over["wp_loiter_rad_m"])  # the sign is the default direction
    return replace(p, **over)
