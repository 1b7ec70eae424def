"""Scenario files: one TOML file describes a whole planning problem.

Every key carries its unit in its name. Loading validates every key against a schema (type, range,
required or default) and then checks the geometry (start and target clear of the terrain and of the
wind zones, targets reachable within the maximal flight length). Any problem raises `ScenarioError`
with one line that names the file, the key and the allowed range.

Local frame (used everywhere in the project): x east, y north, z height above the scenario's base
altitude `origin.base_altitude_msl_m`, all in metres.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.files.safe_read import decode_utf8, loads_toml, read_regular_bytes
from planner.world.wind import WindForecast, WindLayer

if TYPE_CHECKING:
    from planner.world.dem import DemSurface


class ScenarioError(ValueError):
    """A scenario file is malformed or describes an impossible problem."""


# ---------------------------------------------------------------- schema

INF = math.inf
UAV_NAME_MAX = 32
UAV_NAME = re.compile(rf"[A-Za-z0-9_-]{{1,{UAV_NAME_MAX}}}")  # it names files and MAVLink systems
SCENARIO_NAME_MAX = 64
SCENARIO_NAME = re.compile(rf"[A-Za-z0-9 _.,()-]{{1,{SCENARIO_NAME_MAX}}}")  # in titles and file headers
# key: (kind, low, high, default); default None = required. kind: "float", "int", "str", "vec3".
_REQ = None


class _RequiredUnlessDem:
    """The default of eq 6's keys: required, unless the terrain is a raster (`terrain.dem`)."""

    def __repr__(self) -> str:
        return "required unless terrain.dem"


REQ_UNLESS_DEM = _RequiredUnlessDem()


class _OptionalTable:
    """The default of a table that may be left out as a whole (then None: not stated)."""

    def __repr__(self) -> str:
        return "optional"


OPTIONAL_TABLE = _OptionalTable()

ORIGIN = {
    "lat_deg": ("float", -89.0, 89.0, _REQ),
    "lon_deg": ("float", -180.0, 180.0, _REQ),
    "base_altitude_msl_m": ("float", -500.0, 8000.0, _REQ),
    "geoid_undulation_m": ("float", -110.0, 90.0, 0.0),
}
SPACE = {
    "x_max_m": ("float", 1000.0, 200_000.0, _REQ),
    "y_max_m": ("float", 1000.0, 200_000.0, _REQ),
    "z_max_m": ("float", 100.0, 20_000.0, _REQ),
}
TERRAIN = {
    **{k: ("float", -1000.0, 1000.0, REQ_UNLESS_DEM) for k in "abcdefg"},
    "datum_unit_m": ("float", 1.0, 100_000.0, 1000.0),
    "datum_scale_m": ("float", 0.0, 10_000.0, REQ_UNLESS_DEM),
    "datum_offset_m": ("float", -10_000.0, 10_000.0, 0.0),
    "z0_m": ("float", -10_000.0, 10_000.0, 0.0),
    "peaks": ("table_list", 0, 1000, ()),
    "dem": ("text", None, None, ""),
    "dem_vertical_datum": ("str", None, None, "amsl"),
    "dem_margin_m": ("float", 0.0, 50_000.0, 5000.0),
    "dem_sha256": ("text", None, None, ""),
}
# Eq 6-8's keys, which a raster terrain replaces (all but the peaks).
FORMULA_KEYS = (*"abcdefg", "datum_unit_m", "datum_scale_m", "datum_offset_m", "z0_m")
PEAK = {
    "x_m": ("float", -INF, INF, _REQ),
    "y_m": ("float", -INF, INF, _REQ),
    "height_m": ("float", 0.0, 20_000.0, _REQ),
    "x_scale_m": ("float", 1.0, 1e6, _REQ),
    "y_scale_m": ("float", 1.0, 1e6, _REQ),
}
WIND_ZONE = {
    "x_m": ("float", -INF, INF, _REQ),
    "y_m": ("float", -INF, INF, _REQ),
    "z_m": ("float", -INF, INF, _REQ),
    "radius_m": ("float", 1.0, 1e5, _REQ),
    "wind_east_mps": ("float", -50.0, 50.0, 0.0),
    "wind_north_mps": ("float", -50.0, 50.0, 0.0),
    "wind_up_mps": ("float", -20.0, 20.0, 0.0),
    "turbulence_severity": ("int", 0, 7, 0),
    "taper_m": ("float", 0.0, 5000.0, 300.0),
}
# Mission files carry airspeeds up to the speed of sound at sea level (mission.reader checks 340 m/s).
SPEED_MAX_MPS = 340.0
PROFILE = {
    "max_length_m": ("float", 100.0, 1e7, _REQ),
    "min_leg_m": ("float", 0.0, 1e5, _REQ),
    "max_turn_deg": ("float", 1.0, 180.0, _REQ),
    "max_climb_deg": ("float", 0.1, 89.0, _REQ),
    "max_dive_deg": ("float", 0.1, 89.0, _REQ),
    "ceiling_m": ("float", 10.0, 20_000.0, _REQ),
    "cruise_mps": ("float", 1.0, SPEED_MAX_MPS, _REQ),
    "min_mps": ("float", 1.0, SPEED_MAX_MPS, _REQ),
    "max_mps": ("float", 1.0, SPEED_MAX_MPS, _REQ),
    "min_clearance_m": ("float", 0.0, 5000.0, 50.0),
    "aircraft": ("str", None, None, "cmpio_uav"),
    "max_bank_deg": ("float", 5.0, 60.0, 30.0),
    "climb_rate_max_mps": ("float", 0.5, 100.0, INF),
    "sink_rate_max_mps": ("float", 0.5, 100.0, INF),
}
UAV = {
    "name": ("str", None, None, _REQ),
    "profile": ("str", None, None, _REQ),
    "start_m": ("vec3", -INF, INF, _REQ),
    "target_m": ("vec3", -INF, INF, _REQ),
}
COST = {
    "k1": ("float", 0.0, 1e6, 0.4),
    "k2": ("float", 0.0, 1e6, 0.2),
    "k3": ("float", 0.0, 1e6, 0.4),
    "threat_k_m2": ("float", 0.0, 1e12, 2.0e5),
    "threat_epsilon": ("float", 0.0, 1e12, 1.0e5),
}
COOPERATION = {
    "early_separation_m": ("float", 0.0, 1e5, 500.0),
    "late_separation_m": ("float", 0.0, 1e5, 100.0),
    "early_phase_fraction": ("float", 0.0, 1.0, 0.8),
    "time_coefficient_s": ("float", 0.0, 1e9, 300.0),
    "leader_candidates": ("int", 1, 10_000, 5),
}
ALGORITHM = {
    "population": ("int", 4, 100_000, 50),
    "map_compass_iterations": ("int", 1, 100_000, 100),
    "landmark_iterations": ("int", 0, 100_000, 50),
    "map_compass_factor": ("float", 0.0, 10.0, 0.3),
    "velocity_limit_m": ("float", 1.0, 1e6, 1200.0),
    "waypoints": ("int", 3, 1000, 11),
    "lateral_limit_m": ("float", 0.0, 1e6, 10_000.0),
    "c2_max": ("float", 0.01, 10.0, 1.0),
    "min_landmark_flock": ("int", 1, 100_000, 2),
}
FLIGHT = {
    "max_arrival_spread_s": ("float", 0.0, 1e4, 3.0),
    "min_clearance_m": ("float", 0.0, 1e4, 50.0),
    "max_time_in_wind_zone_s": ("float", 0.0, 1e5, 0.0),
    "background_turbulence_severity": ("int", 0, 7, 0),
    "monte_carlo_wind_scale_min": ("float", 0.0, 10.0, 0.5),
    "monte_carlo_wind_scale_max": ("float", 0.0, 10.0, 1.5),
    "forecast_error_speed_mps": ("float", 0.0, 30.0, 0.0),
    "forecast_error_dir_deg": ("float", 0.0, 180.0, 0.0),
    "max_arrival_error_s": ("float", 0.0, 1e4, 3.0),
}
# Keys that moved out of [flight]: the one-line error says where to.
FLIGHT_MOVED = {
    "background_wind_east_mps": "moved to [wind] speed_mps and from_deg (the forecast that planning, "
    "missions and flights all use)",
    "background_wind_north_mps": "moved to [wind] speed_mps and from_deg (the forecast that planning, "
    "missions and flights all use)",
}
WIND = {
    "from_deg": ("float", 0.0, 360.0, 0.0),
    "speed_mps": ("float", 0.0, 60.0, 0.0),
    "layers": ("table_list", 0, 1000, ()),
}
WIND_LAYER = {
    "alt_msl_m": ("float", -500.0, 20_000.0, _REQ),
    "from_deg": ("float", 0.0, 360.0, _REQ),
    "speed_mps": ("float", 0.0, 60.0, _REQ),
}
# A rectangle of the local frame, which may reach beyond the flight space (holds lie behind the starts):
# the holds, run-ins, takeoffs and climb-outs must stay inside it or the flight space (docs/phases.md).
LAUNCH_AREA = {
    "x_min_m": ("float", -1e6, 1e6, _REQ),
    "x_max_m": ("float", -1e6, 1e6, _REQ),
    "y_min_m": ("float", -1e6, 1e6, _REQ),
    "y_max_m": ("float", -1e6, 1e6, _REQ),
}
MARGINS = {
    "wind_zone_m": ("float", 0.0, 10_000.0, 150.0),
    "separation_m": ("float", 0.0, 10_000.0, 50.0),
    "run_out_s": ("float", 0.0, 600.0, 6.0),
    "arrival_skew_s": ("float", 0.0, 60.0, 2.0),
}
ATMOSPHERE = {
    "temperature_offset_k": ("float", -60.0, 60.0, 0.0),
}
MISSION = {
    "run_in_m": ("float", 300.0, 20_000.0, 1500.0),
    "end_loiter": ("str", None, None, "stacked"),
    "loiter_stack_m": ("float", 0.0, 2000.0, 150.0),
    "hold_radius_factor": ("float", 1.05, 5.0, 1.1),
}
TOP = {
    "name": ("str", None, None, _REQ),
    "description": ("text", None, None, ""),
    "source": ("text", None, None, ""),
    "origin": ("table", ORIGIN, None, _REQ),
    "space": ("table", SPACE, None, _REQ),
    "terrain": ("table", TERRAIN, None, _REQ),
    "wind_zones": ("table_list", 0, 1000, ()),
    "profiles": ("table_map", PROFILE, None, _REQ),
    "uavs": ("table_list", 1, 1000, _REQ),
    "cost": ("table", COST, None, {}),
    "cooperation": ("table", COOPERATION, None, {}),
    "algorithm": ("table", ALGORITHM, None, {}),
    "flight": ("table", FLIGHT, None, {}),
    "atmosphere": ("table", ATMOSPHERE, None, {}),
    "mission": ("table", MISSION, None, {}),
    "wind": ("table", WIND, None, {}),
    "margins": ("table", MARGINS, None, {}),
    "launch_area": ("table", LAUNCH_AREA, None, OPTIONAL_TABLE),
}
_LIST_ITEMS = {"peaks": PEAK, "wind_zones": WIND_ZONE, "uavs": UAV, "layers": WIND_LAYER}
_MOVED = {"flight": FLIGHT_MOVED}


def schema_default(table: dict, key: str) -> Any:
    """The default of `key` in a schema table: the one place every scenario default is written. The data
    classes below take their field defaults from here (tests/planner/world/test_scenario_keys.py fails on a
    default written a second time)."""
    default = table[key][3]
    if default is None or default is REQ_UNLESS_DEM:
        raise KeyError(f"{key} has no default (required)")
    return default


# ---------------------------------------------------------------- data classes (immutable)


@dataclass(frozen=True)
class Origin:
    lat_deg: float
    lon_deg: float
    base_altitude_msl_m: float  # above mean sea level (orthometric): what frame-0 mission altitudes mean
    # N = ellipsoidal height - AMSL height at the origin (EGM96/EGM2008): used where a height above the
    # WGS84 ellipsoid is written (GeoJSON) or read (an ellipsoidal DEM); 0 takes MSL as the ellipsoid.
    geoid_undulation_m: float = schema_default(ORIGIN, "geoid_undulation_m")


@dataclass(frozen=True)
class Space:
    x_max_m: float
    y_max_m: float
    z_max_m: float


@dataclass(frozen=True)
class Peak:
    x_m: float
    y_m: float
    height_m: float
    x_scale_m: float
    y_scale_m: float


@dataclass(frozen=True)
class Terrain:
    """Eq 6-8. Eq 6 is written for x, y in `datum_unit_m` (km in the paper) and returns about ±3.4
    units; `datum_scale_m` turns that unit into metres and `datum_offset_m` shifts it."""

    a: float
    b: float
    c: float
    d: float
    e: float
    f: float
    g: float
    datum_unit_m: float
    datum_scale_m: float
    datum_offset_m: float
    z0_m: float
    peaks: tuple[Peak, ...]
    # A raster instead of eq 6-8's datum (planner/world/dem.py): Z = DEM + the Gaussian peaks of eq 7.
    dem: DemSurface | None = None


@dataclass(frozen=True)
class WindZone:
    """Eq 9: a sphere. The wind fields are for the flight simulation; the planner avoids the sphere."""

    x_m: float
    y_m: float
    z_m: float
    radius_m: float
    wind_east_mps: float
    wind_north_mps: float
    wind_up_mps: float
    turbulence_severity: int
    taper_m: float

    @property
    def centre_m(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.z_m])


@dataclass(frozen=True)
class Profile:
    """Table 1: the limits of one kind of UAV. `ceiling_m` is measured in the local frame (above the
    base altitude), like every z."""

    name: str
    max_length_m: float
    min_leg_m: float
    max_turn_deg: float
    max_climb_deg: float
    max_dive_deg: float
    ceiling_m: float
    cruise_mps: float
    min_mps: float
    max_mps: float
    min_clearance_m: float
    aircraft: str
    max_bank_deg: float
    # The fastest climb and sink the aircraft flies while it holds its airspeed (the smaller of its
    # autopilot's TECS_CLMB_MAX / TECS_SINK_MAX and the airframe's); inf: not stated, every planned grade
    # is taken as flyable. Only the mission timing uses them (mission.vertical_profile).
    climb_rate_max_mps: float = schema_default(PROFILE, "climb_rate_max_mps")
    sink_rate_max_mps: float = schema_default(PROFILE, "sink_rate_max_mps")


@dataclass(frozen=True)
class Uav:
    name: str
    profile: Profile
    start_m: tuple[float, float, float]
    target_m: tuple[float, float, float]


@dataclass(frozen=True)
class Cost:
    """Eq 12 and 16: weights and threat constants."""

    k1: float
    k2: float
    k3: float
    threat_k_m2: float
    threat_epsilon: float


@dataclass(frozen=True)
class Cooperation:
    """Eq 33-38."""

    early_separation_m: float  # D
    late_separation_m: float  # d
    early_phase_fraction: float  # 0.8 in the paper
    time_coefficient_s: float  # N in eq 38
    leader_candidates: int  # m in Step 4


@dataclass(frozen=True)
class Algorithm:
    """Table 4 and the choices the paper leaves open."""

    population: int  # M
    map_compass_iterations: int  # Nc1max
    landmark_iterations: int  # Nc2max
    map_compass_factor: float  # R
    velocity_limit_m: float  # (vmin, vmax) = ±1.2 km per iteration
    waypoints: int  # including start and target
    lateral_limit_m: float
    c2_max: float
    min_landmark_flock: int


@dataclass(frozen=True)
class FlightChecks:
    """Pass thresholds for the flight validation."""

    max_arrival_spread_s: float
    min_clearance_m: float
    max_time_in_wind_zone_s: float
    background_turbulence_severity: int
    monte_carlo_wind_scale_min: float
    monte_carlo_wind_scale_max: float
    # Monte Carlo: truth's wind speed, direction uniform in forecast ± these
    forecast_error_speed_mps: float = schema_default(FLIGHT, "forecast_error_speed_mps")
    forecast_error_dir_deg: float = schema_default(FLIGHT, "forecast_error_dir_deg")
    max_arrival_error_s: float = schema_default(FLIGHT, "max_arrival_error_s")  # |arrival - planned arrival|


@dataclass(frozen=True)
class Margins:
    """Hard safety margins of the planned legs (docs/model.md: Constraints): the distance of every leg to a
    wind sphere is at least radius + `wind_zone_m`; the cooperative separations are D + `separation_m`
    and d + `separation_m`; d itself between the straight run-outs past the targets (`run_out_s` after the
    arrival, arrivals up to `arrival_skew_s` apart)."""

    wind_zone_m: float = schema_default(MARGINS, "wind_zone_m")
    separation_m: float = schema_default(MARGINS, "separation_m")
    run_out_s: float = schema_default(MARGINS, "run_out_s")  # the straight flight past the targets kept d apart ...
    arrival_skew_s: float = schema_default(MARGINS, "arrival_skew_s")  # ... with arrivals up to this far apart


@dataclass(frozen=True)
class LaunchArea:
    """Where the start phases may go besides the flight space: a rectangle of the local frame (metres)."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    @property
    def box(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max)."""
        return (self.x_min_m, self.x_max_m, self.y_min_m, self.y_max_m)


@dataclass(frozen=True)
class Atmosphere:
    """The ISA atmosphere the missions are written for (planner.world.atmosphere): ISA + ΔT."""

    temperature_offset_k: float = schema_default(ATMOSPHERE, "temperature_offset_k")


@dataclass(frozen=True)
class MissionSettings:
    """How the mission files start and end (mission.hold, mission.end_loiter)."""

    run_in_m: float = schema_default(MISSION, "run_in_m")  # straight run from the hold's gate to the route start
    end_loiter: str = schema_default(MISSION, "end_loiter")  # "stacked" (levels loiter_stack_m apart) or "spread"
    loiter_stack_m: float = schema_default(MISSION, "loiter_stack_m")
    # hold radius over the minimum turn radius at the phase lock's top speed
    hold_radius_factor: float = schema_default(MISSION, "hold_radius_factor")


END_LOITER_MODES = ("stacked", "spread")
DEM_VERTICAL_DATUMS = ("amsl", "ellipsoid")  # what a raster's values are heights above


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    source: str
    origin: Origin
    space: Space
    terrain: Terrain
    wind_zones: tuple[WindZone, ...]
    profiles: tuple[Profile, ...]
    uavs: tuple[Uav, ...]
    cost: Cost
    cooperation: Cooperation
    algorithm: Algorithm
    flight: FlightChecks = field(compare=False)
    atmosphere: Atmosphere = field(default_factory=Atmosphere)
    mission: MissionSettings = field(default_factory=MissionSettings)
    wind: WindForecast = field(
        default_factory=lambda: WindForecast(schema_default(WIND, "from_deg"), schema_default(WIND, "speed_mps"))
    )
    margins: Margins = field(default_factory=Margins)
    launch_area: LaunchArea | None = None  # not stated: the start phases are not bounded but by the terrain


def _fmt_range(lo: Any, hi: Any) -> str:
    return f"[{lo:g}, {hi:g}]"


class _Checker:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, why: str) -> None:
        msg = f"{self.path}: {key}: {why}"
        # One line, whatever the file holds: control characters in keys or values are escaped.
        raise ScenarioError("".join(c if c.isprintable() else repr(c)[1:-1] for c in msg))

    def value(self, key: str, raw: Any, kind: str, lo: Any, hi: Any) -> Any:
        if kind == "text":
            if not isinstance(raw, str):
                self.fail(key, f"must be a string, got {raw!r}")
            return raw
        if kind == "str":
            if not isinstance(raw, str) or not raw.strip():
                self.fail(key, f"must be a non-empty string, got {raw!r}")
            return raw
        if kind == "vec3":
            if not isinstance(raw, list) or len(raw) != 3:
                self.fail(key, f"must be a list of 3 numbers [x, y, z] in metres, got {raw!r}")
            return tuple(self.value(f"{key}[{i}]", v, "float", lo, hi) for i, v in enumerate(raw))
        if kind == "int":
            if isinstance(raw, bool) or not isinstance(raw, int):
                self.fail(key, f"must be an integer in {_fmt_range(lo, hi)}, got {raw!r}")
        elif kind == "float":
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                self.fail(key, f"must be a number in {_fmt_range(lo, hi)}, got {raw!r}")
            try:
                raw = float(raw)
            except OverflowError:  # an integer beyond 1.8e308
                self.fail(
                    key,
                    f"must be a finite number in {_fmt_range(lo, hi)}, got an integer of {len(str(abs(raw)))} digits",
                )
            if not math.isfinite(raw):
                self.fail(key, f"must be a finite number in {_fmt_range(lo, hi)}, got {raw!r}")
        if not lo <= raw <= hi:
            self.fail(key, f"{raw!r} is out of range; allowed {_fmt_range(lo, hi)}")
        return raw

    def table(self, prefix: str, raw: Any, schema: dict) -> dict:
        if not isinstance(raw, dict):
            self.fail(prefix or "(top level)", f"must be a table, got {type(raw).__name__}")
        for key in sorted(set(raw) & set(_MOVED.get(prefix, {}))):
            self.fail(_join(prefix, key), _MOVED[prefix][key])
        unknown = sorted(set(raw) - set(schema))
        if unknown:
            self.fail(_join(prefix, unknown[0]), f"unknown key; allowed keys: {', '.join(sorted(schema))}")
        out = {}
        for key, (kind, lo, hi, default) in schema.items():
            full = _join(prefix, key)
            if key not in raw:
                if default is OPTIONAL_TABLE:  # a table left out as a whole: not stated
                    out[key] = None
                    continue
                if default is None:
                    self.fail(full, "missing required key")
                if default is REQ_UNLESS_DEM:  # checked once the table is read (scenario_from_dict)
                    out[key] = None
                    continue
                if kind == "float" and default == INF:  # an optional limit left unstated: no limit
                    out[key] = INF
                    continue
                raw_value = default
            else:
                raw_value = raw[key]
            if kind == "table":
                out[key] = self.table(full, raw_value, lo)
            elif kind == "table_map":
                if not isinstance(raw_value, dict) or not raw_value:
                    self.fail(full, "must be a table of named sub-tables, e.g. [profiles.fixed_wing]")
                out[key] = {name: self.table(f"{full}.{name}", sub, lo) for name, sub in raw_value.items()}
            elif kind == "table_list":
                if not isinstance(raw_value, list | tuple):
                    self.fail(full, f"must be an array of tables ([[{full}]]), got {type(raw_value).__name__}")
                if not lo <= len(raw_value) <= hi:
                    self.fail(full, f"has {len(raw_value)} entries; allowed {lo} to {hi}")
                item_schema = _LIST_ITEMS[key]
                out[key] = [self.table(f"{full}[{i}]", sub, item_schema) for i, sub in enumerate(raw_value)]
            else:
                out[key] = self.value(full, raw_value, kind, lo, hi)
        return out


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


# ---------------------------------------------------------------- loading


def load_scenario(path: str | Path) -> Scenario:
    """Read, validate and check a scenario file. Raises `ScenarioError` with a one-line message."""
    path = Path(path)
    text = decode_utf8(read_regular_bytes(path, "scenario", "scenario", ScenarioError), path, ScenarioError)
    raw = loads_toml(text, path, ScenarioError)
    return scenario_from_dict(raw, path)


def scenario_from_dict(raw: dict, path: str | Path = "<scenario>") -> Scenario:
    path = Path(path)
    chk = _Checker(path)
    v = chk.table("", raw, TOP)

    t = v["terrain"]
    dem = _dem_surface(t, v, path, chk)
    terrain = Terrain(
        **{k: (0.0 if t[k] is None else t[k]) for k in "abcdefg"},
        datum_unit_m=t["datum_unit_m"],
        datum_scale_m=0.0 if t["datum_scale_m"] is None else t["datum_scale_m"],
        datum_offset_m=t["datum_offset_m"],
        z0_m=t["z0_m"],
        peaks=tuple(Peak(**p) for p in t["peaks"]),
        dem=dem,
    )
    profiles = {}
    for name, p in v["profiles"].items():
        key = f"profiles.{name}"
        if not p["min_mps"] <= p["cruise_mps"] <= p["max_mps"]:
            chk.fail(
                f"{key}.cruise_mps",
                f"{p['cruise_mps']:g} must lie in [min_mps, max_mps] = [{p['min_mps']:g}, {p['max_mps']:g}]",
            )
        if p["min_mps"] >= p["max_mps"]:
            chk.fail(f"{key}.min_mps", f"{p['min_mps']:g} must be below max_mps = {p['max_mps']:g}")
        if p["ceiling_m"] > v["space"]["z_max_m"]:
            chk.fail(
                f"{key}.ceiling_m",
                f"{p['ceiling_m']:g} is above space.z_max_m = "
                f"{v['space']['z_max_m']:g}; allowed [10, {v['space']['z_max_m']:g}]",
            )
        profiles[name] = Profile(name=name, **p)

    space = Space(**v["space"])
    wind_zones = tuple(WindZone(**w) for w in v["wind_zones"])
    fl = v["flight"]
    if fl["monte_carlo_wind_scale_min"] > fl["monte_carlo_wind_scale_max"]:
        chk.fail("flight.monte_carlo_wind_scale_min", "must not exceed flight.monte_carlo_wind_scale_max")
    wind = _wind_forecast(v["wind"], chk)
    alg = Algorithm(**v["algorithm"])
    coop = Cooperation(**v["cooperation"])
    if coop.leader_candidates > alg.population:
        chk.fail(
            "cooperation.leader_candidates",
            f"{coop.leader_candidates} exceeds algorithm.population = {alg.population}; allowed [1, {alg.population}]",
        )

    launch_area = None
    if v["launch_area"] is not None:
        la = v["launch_area"]
        for axis in ("x", "y"):
            if la[f"{axis}_min_m"] >= la[f"{axis}_max_m"]:
                chk.fail(
                    f"launch_area.{axis}_min_m",
                    f"{la[f'{axis}_min_m']:g} must be below launch_area.{axis}_max_m = {la[f'{axis}_max_m']:g}",
                )
        launch_area = LaunchArea(**la)

    ms = v["mission"]
    if ms["end_loiter"] not in END_LOITER_MODES:
        chk.fail("mission.end_loiter", f"{ms['end_loiter']!r} is not allowed; allowed {', '.join(END_LOITER_MODES)}")

    if not SCENARIO_NAME.fullmatch(v["name"]):
        chk.fail(
            "name",
            f"{v['name'][:40]!r} may hold only ASCII letters, digits, spaces and '_-.,()', "
            f"at most {SCENARIO_NAME_MAX} characters",
        )
    uavs = []
    names = set()
    for i, u in enumerate(v["uavs"]):
        key = f"uavs[{i}]"
        if u["name"] in names:
            chk.fail(f"{key}.name", f"duplicate UAV name {u['name']!r}")
        if not UAV_NAME.fullmatch(u["name"]):
            chk.fail(
                f"{key}.name",
                f"{u['name'][:40]!r} may hold only ASCII letters, digits, '-' and '_', "
                f"at most {UAV_NAME_MAX} characters (it names files)",
            )
        names.add(u["name"])
        if u["profile"] not in profiles:
            chk.fail(f"{key}.profile", f"unknown profile {u['profile']!r}; defined: {', '.join(sorted(profiles))}")
        uavs.append(Uav(name=u["name"], profile=profiles[u["profile"]], start_m=u["start_m"], target_m=u["target_m"]))

    scenario = Scenario(
        name=v["name"],
        description=v["description"],
        source=v["source"],
        origin=Origin(**v["origin"]),
        space=space,
        terrain=terrain,
        wind_zones=wind_zones,
        profiles=tuple(profiles.values()),
        uavs=tuple(uavs),
        cost=Cost(**v["cost"]),
        cooperation=coop,
        algorithm=alg,
        flight=FlightChecks(**fl),
        atmosphere=Atmosphere(**v["atmosphere"]),
        mission=MissionSettings(**ms),
        wind=wind,
        margins=Margins(**v["margins"]),
        launch_area=launch_area,
    )
    _check_geometry(scenario, chk)
    return scenario


def _dem_surface(t: dict, v: dict, path: Path, chk: _Checker) -> DemSurface | None:
    """The raster of `terrain.dem` (relative to the scenario file), or None for eq 6-8's terrain."""
    if not t["dem"]:
        for key in ("dem_vertical_datum", "dem_margin_m", "dem_sha256"):
            if t[key] != TERRAIN[key][3]:
                chk.fail(f"terrain.{key}", "applies only to a raster terrain; set terrain.dem too or remove it")
        for key in FORMULA_KEYS:
            if t[key] is None:
                chk.fail(f"terrain.{key}", "missing required key (eq 6's datum relief; or give terrain.dem, a raster)")
        return None
    for key in FORMULA_KEYS:
        if t[key] is not None and t[key] != TERRAIN[key][3]:
            chk.fail(
                f"terrain.{key}",
                "eq 6's datum relief does not apply with terrain.dem (the raster is the datum); remove it",
            )
    if t["dem_vertical_datum"] not in DEM_VERTICAL_DATUMS:
        chk.fail(
            "terrain.dem_vertical_datum",
            f"{t['dem_vertical_datum']!r} is not allowed; allowed {', '.join(DEM_VERTICAL_DATUMS)}",
        )
    if t["dem_sha256"] and not re.fullmatch(r"[0-9a-f]{64}", t["dem_sha256"]):
        chk.fail("terrain.dem_sha256", "must be 64 lowercase hex digits (the raster's SHA-256) or absent")
    if "\0" in t["dem"] or len(t["dem"]) > 1024:
        chk.fail("terrain.dem", "must be a file path of at most 1024 characters")
    from planner.world.dem import load_dem  # imported here: planner.world.dem reads rasters with rasterio

    o, sp = v["origin"], v["space"]
    return load_dem(
        path.parent / t["dem"],
        f"{path}",
        Origin(**o),
        sp["x_max_m"],
        sp["y_max_m"],
        t["dem_margin_m"],
        t["dem_vertical_datum"],
        o["geoid_undulation_m"],
        t["dem_sha256"],
    )


def _wind_forecast(w: dict, chk: _Checker) -> WindForecast:
    layers = tuple(WindLayer(**la) for la in w["layers"])
    for i in range(1, len(layers)):
        if layers[i].alt_msl_m <= layers[i - 1].alt_msl_m:
            chk.fail(
                f"wind.layers[{i}].alt_msl_m",
                f"{layers[i].alt_msl_m:g} must be above the previous "
                f"layer's {layers[i - 1].alt_msl_m:g}; allowed ({layers[i - 1].alt_msl_m:g}, 20000]",
            )
    return WindForecast(from_deg=w["from_deg"], speed_mps=w["speed_mps"], layers=layers)


def _check_geometry(s: Scenario, chk: _Checker) -> None:
    # Imported here: terrain depends on the data classes above.
    from planner.world.terrain import terrain_height_m

    for i, u in enumerate(s.uavs):
        p = u.profile
        for which in ("start_m", "target_m"):
            x, y, z = getattr(u, which)
            key = f"uavs[{i}].{which}"
            if not (0.0 <= x <= s.space.x_max_m and 0.0 <= y <= s.space.y_max_m):
                chk.fail(
                    key,
                    f"({x:g}, {y:g}) lies outside the flight space; allowed x in "
                    f"[0, {s.space.x_max_m:g}], y in [0, {s.space.y_max_m:g}]",
                )
            ground = float(terrain_height_m(s.terrain, np.array([x]), np.array([y]))[0])
            low = ground + p.min_clearance_m
            if z < low:
                chk.fail(
                    key,
                    f"z = {z:g} m lies inside the terrain or below its clearance "
                    f"(ground {ground:.1f} m + min_clearance_m {p.min_clearance_m:g}); "
                    f"allowed [{low:.1f}, {p.ceiling_m:g}]",
                )
            if z > p.ceiling_m:
                chk.fail(
                    key, f"z = {z:g} m is above the ceiling of profile {p.name!r}; allowed [{low:.1f}, {p.ceiling_m:g}]"
                )
            for k, w in enumerate(s.wind_zones):
                dist = math.dist((x, y, z), (w.x_m, w.y_m, w.z_m))
                if dist <= w.radius_m:
                    chk.fail(
                        key,
                        f"({x:g}, {y:g}, {z:g}) lies inside wind_zones[{k}] "
                        f"({dist:.0f} m from its centre, radius {w.radius_m:g} m)",
                    )
                if dist < w.radius_m + s.margins.wind_zone_m:
                    chk.fail(
                        key,
                        f"({x:g}, {y:g}, {z:g}) lies {dist - w.radius_m:.0f} m outside wind_zones[{k}]; "
                        f"allowed at least margins.wind_zone_m = {s.margins.wind_zone_m:g} m outside",
                    )
        direct = math.dist(u.start_m, u.target_m)
        if direct > p.max_length_m:
            chk.fail(
                f"uavs[{i}].target_m",
                f"is {direct:.0f} m from the start, farther than "
                f"profiles.{p.name}.max_length_m = {p.max_length_m:g} allows",
            )
