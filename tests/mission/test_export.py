"""export_missions end to end: files per UAV, read back by pymavlink, timing, refusals."""

from __future__ import annotations

import itertools
import json
import math
import os
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

os.environ["MAVLINK20"] = "1"

from pymavlink import mavwp

from mission.circles import Circle
from mission.export import SPEED_HOLD_FRACTION, _long_route_warning, export_missions
from mission.items import (
    DO_CHANGE_SPEED,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    NAV_LOITER_UNLIM,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    MissionError,
)
from mission.parm import parse_parm
from mission.reader import read_mission, read_schedule
from planner.world.atmosphere import eas2tas
from planner.world.geodesy import geodetic_to_local
from planner.world.scenario import load_scenario
from planner.world.terrain import terrain_height_m
from tests.mission.plans import PAPER_TOML, SCENARIOS, dogleg_paths, write_plan_dir

# Scenarios whose synthetic last legs (dogleg_paths) converge on their targets, which the planner's run-outs
# keep d apart: C1 and C2 break d on their end loiters even arriving together, refused without
# allow_infeasible.
CONVERGING_SYNTHETIC = ("converging_5uav",)


def _plan(tmp_path: Path, toml: Path = PAPER_TOML, **kw) -> Path:
    scenario = load_scenario(toml)
    paths = kw.pop("paths", None) or dogleg_paths(scenario)
    return write_plan_dir(tmp_path / "run", toml, paths, scenario=scenario, **kw)


def _local_waypoints(path: Path, origin) -> np.ndarray:
    """NAV_WAYPOINT positions after home (route start S, interior, target) of a .waypoints file, via
    pymavlink, in the local frame."""
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    home = loader.wp(0)
    rows = []
    for i in range(loader.count()):
        m = loader.wp(i)
        if i > 0 and m.command == NAV_WAYPOINT:
            alt = m.z + (home.z if m.frame == FRAME_GLOBAL_RELATIVE_ALT else 0.0)
            rows.append([m.x, m.y, alt])
    return geodetic_to_local(origin, np.array(rows))


@pytest.mark.parametrize("toml", SCENARIOS, ids=[p.stem for p in SCENARIOS])
@pytest.mark.parametrize("alt_frame", ["relative", "amsl"])
def test_bundled_scenarios_load_in_pymavlink_and_reproduce_the_plan(tmp_path, toml, alt_frame) -> None:
    folder = _plan(tmp_path, toml)
    # The grids' launch sites are so close that their holds fit the planner's first legs (tests/cli:
    # test_plan_missions_agree), not every synthetic one: written with warnings, the format is the same.
    crowded = toml.stem.startswith("grid_") or toml.stem in CONVERGING_SYNTHETIC
    written = export_missions(folder, alt_frame=alt_frame, allow_infeasible=crowded)
    plan = json.loads((folder / "plan.json").read_text())
    scenario = load_scenario(toml)
    assert [p.name for p in written] == [
        f"{u['name']}{ext}" for u in plan["uavs"] for ext in (".waypoints", ".plan", ".schedule.json", ".parm")
    ]
    for u in plan["uavs"]:
        wpl = folder / f"{u['name']}.waypoints"
        intended = read_mission(wpl)
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(wpl)) == len(intended.items)
        for item in intended.items:
            m = loader.wp(item.seq)
            got = (
                m.seq,
                m.current,
                m.frame,
                m.command,
                m.param1,
                m.param2,
                m.param3,
                m.param4,
                m.x,
                m.y,
                m.z,
                m.autocontinue,
            )
            assert got == pytest.approx(tuple(item.__dict__.values()), abs=1e-9)
        back = _local_waypoints(wpl, scenario.origin)
        assert np.max(np.linalg.norm(back - np.array(u["waypoints_m"]), axis=1)) < 0.05
        assert read_mission(folder / f"{u['name']}.plan") == intended
        frames = {it.frame for it in intended.items[1:] if it.command != DO_CHANGE_SPEED}
        assert frames == {FRAME_GLOBAL_RELATIVE_ALT if alt_frame == "relative" else FRAME_GLOBAL}


@pytest.mark.parametrize("toml", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_schedules_predict_arrival_from_the_eas_items(tmp_path, toml) -> None:
    folder = _plan(tmp_path, toml)
    crowded = toml.stem.startswith("grid_")  # holds fit the planner's first legs, not every synthetic one
    export_missions(folder, allow_infeasible=crowded or toml.stem in CONVERGING_SYNTHETIC)
    plan = json.loads((folder / "plan.json").read_text())
    scenario = load_scenario(toml)
    profiles = {u.name: u.profile for u in scenario.uavs}
    for u in plan["uavs"]:
        s = read_schedule(folder / f"{u['name']}.schedule.json")
        p = profiles[u["name"]]
        long_route = SPEED_HOLD_FRACTION * s["arrival_time_s"] > scenario.flight.max_arrival_error_s
        # (the synthetic doglegs are not the planner's: they may pass over a wind zone, which only its fence says)
        # nor the end loiters' arrival skew (converging_5uav's targets 300 m from one centre), nor a crowded
        # grid's holds and end loiters for synthetic legs
        timing = [
            w
            for w in s["warnings"]
            if not w.startswith("geofence: ")
            and "on their end loiters" not in w
            and not (crowded and w.startswith(("hold circles and run-ins of", "end loiters of")))
        ]
        assert s["feasible"] is True and timing == (
            [_long_route_warning(s["arrival_time_s"], scenario)] if long_route else []
        )
        assert s["arrival_time_s"] == pytest.approx(plan["arrival_time_s"], abs=1e-3)
        assert abs(s["predicted_arrival_s"] - plan["arrival_time_s"]) < 0.05
        assert all(p.min_mps <= leg["speed_tas_mps"] <= p.max_mps for leg in s["legs"])
        # TAS = EAS * eas2tas at the leg's mean altitude (ISA, the scenario's offset).
        for leg in s["legs"]:
            ratio = float(eas2tas(leg["mean_alt_amsl_m"], scenario.atmosphere.temperature_offset_k))
            assert leg["speed_tas_mps"] == pytest.approx(leg["speed_eas_mps"] * ratio, abs=1e-3)
        # Fly-by turns cut the corners: the flown path is shorter than the polyline.
        assert s["flown_length_m"] < s["polyline_length_m"]
        etas = [w["eta_s"] for w in s["waypoints"]]
        assert etas == sorted(etas) and etas[0] == 0.0
        assert etas[-1] == s["predicted_arrival_s"]
        # The mission's route speed items are the legs' EAS where it changes, the release item the first.
        mission = read_mission(folder / f"{u['name']}.waypoints")
        st = s["start"]
        assert mission.items[st["release_seq"]].param2 == s["legs"][0]["speed_eas_mps"]
        route_items = [it.param2 for it in mission.items[st["route_start_seq"] :] if it.command == DO_CHANGE_SPEED]
        eas = [leg["speed_eas_mps"] for leg in s["legs"]]
        changes = [b for a, b in itertools.pairwise(eas) if a != b]
        assert route_items == changes
        # Every commanded EAS inside the .parm's airspeed range.
        parm = parse_parm((folder / f"{u['name']}.parm").read_bytes(), "parm")
        speeds = [it.param2 for it in mission.items if it.command == DO_CHANGE_SPEED]
        assert all(parm["AIRSPEED_MIN"] <= v <= parm["AIRSPEED_MAX"] for v in speeds)
        assert parm["AIRSPEED_MIN"] == math.floor(parm["AIRSPEED_MIN"]) and parm["NAVL1_LIM_BANK"] == 0
        assert parm["WP_LOITER_RAD"] == s["loiter"]["radius_written_m"] == abs(mission.items[-1].param3)


def test_independent_mode_uses_cruise_and_own_arrival(tmp_path) -> None:
    folder = _plan(tmp_path, mode="independent")
    export_missions(folder)
    s = read_schedule(folder / "UAV1.schedule.json")
    assert s["mode"] == "independent"
    cruise = load_scenario(PAPER_TOML).uavs[0].profile.cruise_mps
    assert all(abs(leg["speed_tas_mps"] - cruise) < 0.01 for leg in s["legs"])
    assert s["predicted_arrival_s"] == pytest.approx(s["arrival_time_s"], abs=1e-3)


def test_mission_layout_home_takeoff_hold_release_start_route_loiter(tmp_path) -> None:
    folder = _plan(tmp_path)
    export_missions(folder)
    scenario = load_scenario(PAPER_TOML)
    u = scenario.uavs[0]
    m = read_mission(folder / "UAV1.waypoints")
    s = read_schedule(folder / "UAV1.schedule.json")
    cmds = [it.command for it in m.items]
    n_interior = len(dogleg_paths(scenario)["UAV1"]) - 2
    route = [c for c in cmds[6:-1] if c != DO_CHANGE_SPEED]
    assert cmds[:6] == [NAV_WAYPOINT, NAV_TAKEOFF, DO_CHANGE_SPEED, NAV_LOITER_UNLIM, DO_CHANGE_SPEED, NAV_WAYPOINT]
    assert route == [NAV_WAYPOINT] * (n_interior + 1) and cmds[-1] == NAV_LOITER_UNLIM
    st = s["start"]
    assert (st["hold_seq"], st["release_seq"], st["route_start_seq"], s["loiter"]["seq"]) == (3, 4, 5, len(cmds) - 1)
    home = m.items[0]
    ground = float(terrain_height_m(scenario.terrain, np.array([0.0]), np.array([0.0]))[0])
    assert home.frame == FRAME_GLOBAL and home.current == 1
    assert home.alt_m == pytest.approx(scenario.origin.base_altitude_msl_m + ground, abs=1e-6)
    takeoff = m.items[1]
    # the takeoff climbs to the hold altitude: S's, or higher where the way from the launch site to the
    # hold needs it (mission.hold); the run-in then descends to S
    hold_z = s["start"]["hold_centre_m"][2]
    assert hold_z >= u.start_m[2] and s["start"]["gate_m"][2] == hold_z
    assert takeoff.alt_m + m.home_alt_amsl_m == pytest.approx(4000.0 + hold_z, abs=1e-5)
    for speed in (m.items[2], m.items[4]):
        assert (speed.frame, speed.param1, speed.param3) == (2, 0.0, -1.0)
    radii = [it.param2 for it in m.items if it.command == NAV_WAYPOINT][1:]
    assert all(20.0 <= r <= 255.0 and r == int(r) for r in radii)
    # The hold: at the schedule's centre and altitude; the gate lies on it, run_in_m before S.
    hold = m.items[3]
    centre = geodetic_to_local(scenario.origin, np.array([[hold.lat_deg, hold.lon_deg,
                                                           hold.alt_m + m.home_alt_amsl_m]]))[0]  # fmt: skip
    assert centre == pytest.approx(st["hold_centre_m"], abs=0.01)
    assert math.dist(st["gate_m"][:2], st["hold_centre_m"][:2]) == pytest.approx(st["hold_radius_m"], abs=0.01)
    assert math.dist(st["gate_m"][:2], u.start_m[:2]) == pytest.approx(st["run_in_m"], abs=0.01)  # horizontal
    assert abs(hold.param3) == st["hold_radius_written_m"] and (hold.param3 > 0) == (st["hold_direction"] == "cw")
    assert st["release_time_s"] == -st["run_in_s"] < 0 and st["start_time_utc"] is None
    assert "MISSION_SET_CURRENT 4" in st["operator"] and "UAV1.parm" in st["operator"]
    loiter = m.items[-1]
    centre = geodetic_to_local(scenario.origin, np.array([[loiter.lat_deg, loiter.lon_deg,
                                                           loiter.alt_m + m.home_alt_amsl_m]]))[0]  # fmt: skip
    assert centre == pytest.approx(s["loiter"]["centre_m"], abs=0.01)
    assert math.dist(s["loiter"]["centre_m"][:2], u.target_m[:2]) == pytest.approx(s["loiter"]["radius_m"], abs=0.01)


def test_end_loiters_of_the_bundled_scenario_are_stacked(tmp_path) -> None:
    folder = _plan(tmp_path)
    export_missions(folder)
    levels = [read_schedule(folder / f"UAV{i}.schedule.json")["loiter"]["centre_m"][2] for i in (1, 2, 3)]
    assert levels == [1000.0, 1150.0, 850.0]  # targets at 1000 m, ceiling 1200 m, loiter_stack_m 150


def test_schedule_v2_round_trip_and_start_time(tmp_path) -> None:
    folder = _plan(tmp_path)
    when = (datetime.now(UTC) + timedelta(hours=2)).replace(microsecond=0)
    export_missions(folder, start_time_utc=when.isoformat())
    s = read_schedule(folder / "UAV2.schedule.json")
    assert s["version"] == 2 and s["start"]["start_time_utc"] == when.strftime("%Y-%m-%dT%H:%M:%SZ")
    assert set(s["start"]) == {
        "hold_seq", "release_seq", "route_start_seq", "hold_centre_m", "hold_radius_m", "hold_radius_written_m",
        "hold_direction", "gate_m", "run_in_m", "run_in_s", "release_time_s", "hold_speed_eas_mps",
        "hold_speed_range_eas_mps", "start_time_utc", "operator",
    }  # fmt: skip
    assert set(s["loiter"]) == {"seq", "centre_m", "radius_m", "radius_written_m", "direction"}
    # A version-1 schedule is refused with the way out.
    old = json.loads((folder / "UAV2.schedule.json").read_text())
    old["version"] = 1
    (folder / "old.schedule.json").write_text(json.dumps(old))
    with pytest.raises(MissionError, match=r"version: expected 2, got 1; .* run `cmpio mission .*` again"):
        read_schedule(folder / "old.schedule.json")
    broken = json.loads((folder / "UAV2.schedule.json").read_text())
    del broken["start"]["gate_m"]
    (folder / "broken.schedule.json").write_text(json.dumps(broken))
    with pytest.raises(MissionError, match=r"start\.gate_m: missing required key"):
        read_schedule(folder / "broken.schedule.json")


def test_start_time_in_the_past_or_without_zone_is_refused(tmp_path) -> None:
    folder = _plan(tmp_path)
    past = "2020-01-01T00:00:00Z"
    msg = _refused(folder, rf"--start-time: '{past}' must be in the future", start_time_utc=past)
    assert "\n" not in msg
    _refused(folder, "has no time zone", start_time_utc="2999-01-01T00:00:00")
    _refused(folder, "is not an ISO-8601 time", start_time_utc="tomorrow")


def test_hold_circles_too_close_are_stacked_or_refused_or_warned(tmp_path, monkeypatch) -> None:
    # UAV2 started 900 m from UAV1 and run-ins of 300-900 m: whichever sides and run-ins, their holds
    # come closer than D = 500 m (+ the 50 m margin) at the starts' altitude, so one is stacked a level
    # (d + margin = 150 m) above the other or held further back (4 or 6 run-ins).
    import mission.export
    import mission.hold

    toml = tmp_path / "close.toml"
    toml.write_text(
        PAPER_TOML.read_text().replace("start_m = [0.0, 2000.0, 300.0]", "start_m = [0.0, 900.0, 300.0]")
        + "\n[mission]\nrun_in_m = 300.0\n"
    )
    scenario = load_scenario(toml)
    folder = write_plan_dir(tmp_path / "run", toml, dogleg_paths(scenario), scenario=scenario)
    export_missions(folder)
    h1, h2 = (read_schedule(folder / f"UAV{k}.schedule.json")["start"] for k in (1, 2))
    dz = abs(h1["hold_centre_m"][2] - h2["hold_centre_m"][2])
    assert dz >= 150.0 - 1e-6 or max(h1["run_in_m"], h2["run_in_m"]) > 900.0
    # Without levels and with only the run-ins of 1/4 to 3: refused (or written with warnings).
    monkeypatch.setattr(mission.export, "MAX_HOLD_LEVELS", 0)
    monkeypatch.setattr(mission.hold, "RUN_IN_MULTIPLES", (1, 0.5, 2, 0.25, 3))
    folder = write_plan_dir(tmp_path / "run2", toml, dogleg_paths(scenario), scenario=scenario)
    msg = _refused(
        folder,
        r"scenario\.toml: mission\.run_in_m: hold circles and run-ins of UAV1 and UAV2 \(their entries "
        r"included\) come \d+ m close",
    )
    assert "early_separation_m + margins.separation_m = 500 + 50 m" in msg and "--allow-infeasible" in msg
    export_missions(folder, allow_infeasible=True)
    s = read_schedule(folder / "UAV1.schedule.json")
    assert any("hold circles and run-ins of UAV1 and UAV2" in w for w in s["warnings"])


def test_end_loiters_that_break_d_arriving_together_are_refused_or_warned(tmp_path) -> None:
    # converging_5uav with synthetic last legs converging on its targets: no stacked combination of
    # directions and levels (all of them tried, 5 UAVs) keeps C1 and C2 d apart in the first minute even
    # arriving at the same instant. Once only a warning (JSBSim, 96 UAVs: such a pair flown 99.93 m apart).
    toml = Path(__file__).resolve().parents[2] / "scenarios" / "converging_5uav.toml"
    folder = _plan(tmp_path, toml)
    msg = _refused(
        folder,
        r"scenario\.toml: mission\.end_loiter: C1 and C2 come \d+ m close in the first 60 s on their end "
        r"loiters even if they arrive at the same instant \(d = 100 m\)",
    )
    assert "--allow-infeasible" in msg
    export_missions(folder, allow_infeasible=True)
    for name in ("C1", "C2"):
        s = read_schedule(folder / f"{name}.schedule.json")
        assert any("C1 and C2 come" in w and "even if they arrive at the same instant" in w for w in s["warnings"])


def test_px4_writes_no_parm(tmp_path) -> None:
    folder = _plan(tmp_path)
    written = export_missions(folder, firmware="px4")
    assert not any(p.suffix == ".parm" for p in written)
    s = read_schedule(folder / "UAV1.schedule.json")
    assert s["parameter_file"] is None and ".parm" not in s["start"]["operator"]


def test_px4_sets_firmware_type_and_keeps_waypoints_layout(tmp_path) -> None:
    folder = _plan(tmp_path)
    export_missions(folder)
    ardu = (folder / "UAV1.waypoints").read_bytes()
    export_missions(folder, firmware="px4")
    plan = json.loads((folder / "UAV1.plan").read_text())
    assert plan["mission"]["firmwareType"] == 12
    assert (folder / "UAV1.waypoints").read_bytes() == ardu


def test_plan_file_has_every_key_qgc_requires(tmp_path) -> None:
    folder = _plan(tmp_path)
    export_missions(folder)
    plan = json.loads((folder / "UAV2.plan").read_text())
    assert plan["fileType"] == "Plan" and plan["version"] == 1 and plan["groundStation"]
    fence = plan["geoFence"]  # as QGroundControl's GeoFenceController, QGCFencePolygon and QGCFenceCircle save it
    assert set(fence) == {"circles", "polygons", "version"} and fence["version"] == 2
    assert [set(p) for p in fence["polygons"]] == [{"inclusion", "polygon", "version"}]
    assert all(set(c) == {"circle", "inclusion", "version"} and set(c["circle"]) == {"center", "radius"}
               for c in fence["circles"])  # fmt: skip
    assert plan["rallyPoints"] == {"points": [], "version": 2}
    m = plan["mission"]
    assert m["version"] == 2 and m["firmwareType"] == 3 and m["vehicleType"] == 1
    assert m["cruiseSpeed"] == read_schedule(folder / "UAV2.schedule.json")["legs"][0]["speed_eas_mps"]
    assert len(m["plannedHomePosition"]) == 3
    for it in m["items"]:
        assert set(it) == {"autoContinue", "command", "doJumpId", "frame", "params", "type"}
        assert it["type"] == "SimpleItem" and len(it["params"]) == 7


def test_output_is_deterministic(tmp_path) -> None:
    folder = _plan(tmp_path)
    first = {p.name: p.read_bytes() for p in export_missions(folder)}
    second = {p.name: p.read_bytes() for p in export_missions(folder)}
    assert first == second


# ---------------------------------------------------------------- refusals: one line, nothing written


def _written(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name not in ("plan.json", "scenario.toml"))


def _refused(folder: Path, match: str, **kw) -> str:
    with pytest.raises(MissionError, match=match) as err:
        export_missions(folder, **kw)
    msg = str(err.value)
    assert "\n" not in msg
    assert _written(folder) == []
    return msg


def test_missing_plan_json(tmp_path) -> None:
    (tmp_path / "empty").mkdir()
    _refused(tmp_path / "empty", r"plan\.json: no such file")


def test_garbled_plan_json(tmp_path) -> None:
    folder = _plan(tmp_path)
    (folder / "plan.json").write_text('{"format": "cmpio-plan", "uavs": [')
    _refused(folder, r"plan\.json: line 1 column \d+: not valid JSON")


def test_plan_json_with_nan(tmp_path) -> None:
    folder = _plan(tmp_path)
    text = (folder / "plan.json").read_text().replace('"arrival_time_s": ', '"arrival_time_s": NaN, "x": ', 1)
    (folder / "plan.json").write_text(text)
    _refused(folder, "NaN is not allowed")


def test_wrong_format_and_bad_waypoint(tmp_path) -> None:
    folder = _plan(tmp_path)
    plan = json.loads((folder / "plan.json").read_text())
    plan["uavs"][1]["waypoints_m"][2] = [1.0, "two", 3.0]
    (folder / "plan.json").write_text(json.dumps(plan))
    _refused(folder, r"uavs\[1\]\.waypoints_m\[2\]: must be \[x, y, z\], finite metres")


def test_infeasible_plan_needs_allow_infeasible(tmp_path) -> None:
    folder = _plan(tmp_path, feasible=False)
    msg = _refused(folder, "infeasible")
    assert "--allow-infeasible" in msg
    export_missions(folder, allow_infeasible=True)
    s = read_schedule(folder / "UAV1.schedule.json")
    assert s["feasible"] is False and s["reasons"]


def test_plan_speed_outside_profile_is_refused(tmp_path) -> None:
    p = load_scenario(PAPER_TOML).uavs[1].profile
    folder = _plan(tmp_path, speeds={"UAV2": p.max_mps + 10.0})
    msg = _refused(folder, rf"uavs\[1\]\.speed_mps: {p.max_mps + 10.0:g} m/s is outside profile '{p.name}'")
    assert f"[{p.min_mps:g}, {p.max_mps:g}]" in msg


def test_arrival_time_needing_too_fast_a_speed_is_refused(tmp_path) -> None:
    p = load_scenario(PAPER_TOML).uavs[0].profile
    folder = _plan(tmp_path, arrival_time_s=300.0, speeds={n: p.cruise_mps for n in ("UAV1", "UAV2", "UAV3")})
    msg = _refused(folder, "needs more than max_mps")
    assert "--allow-infeasible" in msg and f"[{p.min_mps:g}, {p.max_mps:g}]" in msg
    export_missions(folder, allow_infeasible=True)
    s = read_schedule(folder / "UAV1.schedule.json")
    assert s["feasible"] is False
    assert all(p.max_mps - 0.02 <= leg["speed_tas_mps"] <= p.max_mps for leg in s["legs"])  # clamped
    assert s["predicted_arrival_s"] > 300.0


def test_waypoint_above_ceiling_is_refused_and_nothing_written(tmp_path) -> None:
    scenario = load_scenario(PAPER_TOML)
    paths = dogleg_paths(scenario)
    paths["UAV3"][2][2] = 1300.0  # ceiling 1200 m above the base altitude
    folder = _plan(tmp_path, paths=paths)
    _refused(folder, r"UAV3\.waypoints: item \d+: alt_m: 1300\.0 m above the base altitude is above the ceiling")


def test_plan_not_starting_at_the_scenario_start(tmp_path) -> None:
    scenario = load_scenario(PAPER_TOML)
    paths = dogleg_paths(scenario)
    paths["UAV1"][0] = [5.0, 0.0, 300.0]
    _refused(_plan(tmp_path, paths=paths), r"uavs\[0\]\.waypoints_m\[0\]: .* is not the scenario's start")


def test_vertical_leg_is_refused(tmp_path) -> None:
    scenario = load_scenario(PAPER_TOML)
    paths = dogleg_paths(scenario)
    paths["UAV1"].insert(2, [paths["UAV1"][1][0], paths["UAV1"][1][1], 700.0])
    _refused(_plan(tmp_path, paths=paths), r"uavs\[0\]\.waypoints_m: UAV1: leg 1 .* horizontally")


def test_bad_options(tmp_path) -> None:
    folder = _plan(tmp_path)
    _refused(folder, "alt_frame: 'agl' is not allowed", alt_frame="agl")
    _refused(folder, "firmware: 'inav' is not allowed", firmware="inav")


def test_missing_scenario_is_a_mission_error(tmp_path) -> None:
    folder = _plan(tmp_path)
    (folder / "scenario.toml").unlink()
    _refused(folder, "no such scenario file")


def test_turn_angles_match_the_geometry(tmp_path) -> None:
    # A right-angle dog leg: the schedule reports a 90 degree turn and the fly-by switch distance r.
    scenario = load_scenario(PAPER_TOML)
    # East first: a hold south of a northbound start would lie in the hill there.
    paths = {"UAV1": [[0.0, 0.0, 300.0], [20000.0, 0.0, 1000.0], [20000.0, 19800.0, 1000.0]]}
    folder = _plan(tmp_path, paths=paths, arrival_time_s=39800.0 / 50.0)
    export_missions(folder)
    s = read_schedule(folder / "UAV1.schedule.json")
    wp = s["waypoints"][1]
    v = s["legs"][1]["speed_tas_mps"]
    r = v**2 / (9.80665 * math.tan(math.radians(scenario.uavs[0].profile.max_bank_deg)))
    assert wp["turn_deg"] == pytest.approx(90.0, abs=1e-6)
    assert wp["fly_by_switch_m"] == pytest.approx(r, abs=2e-3)
    # r > 255 m: ArduPlane's cap; the turn is scheduled as a late turn and reported.
    assert wp["acceptance_radius_m"] == wp["switch_distance_m"] == 255.0
    assert wp["late_turn_extra_m"] > 0
    assert any("late turn" in w for w in s["warnings"])
    assert abs(s["predicted_arrival_s"] - s["arrival_time_s"]) < 0.5


def test_parm_range_covers_every_speed_the_mission_and_the_phase_lock_command(tmp_path) -> None:
    from mission.parm import parse_parm

    folder = _plan(tmp_path)
    export_missions(folder)
    for sched_path in folder.glob("*.schedule.json"):
        s = read_schedule(sched_path)
        parm = parse_parm((folder / s["parameter_file"]).read_bytes(), "parm")
        lo, hi = parm["AIRSPEED_MIN"], parm["AIRSPEED_MAX"]
        band = s["start"]["hold_speed_range_eas_mps"]
        speeds = [leg["speed_eas_mps"] for leg in s["legs"]] + [s["start"]["hold_speed_eas_mps"], *band]
        assert all(lo <= v <= hi for v in speeds), (sched_path.name, lo, hi, speeds)
        assert band[0] < s["legs"][0]["speed_eas_mps"] < band[1]


def test_missions_of_another_plan_are_refused(tmp_path) -> None:
    from flightsim.errors import FlightError
    from flightsim.fly import fly_plan_dir
    from mission.reader import plan_digest

    folder = _plan(tmp_path)
    export_missions(folder)
    s = read_schedule(folder / "UAV1.schedule.json", plan_digest(folder))
    assert s["plan_sha256"] == plan_digest(folder)
    # a re-plan (here: the same plan, other bytes) that did not rewrite the missions
    plan = json.loads((folder / "plan.json").read_text())
    plan["seed"] = 12345
    (folder / "plan.json").write_text(json.dumps(plan))
    with pytest.raises(MissionError, match=r"UAV1\.schedule\.json: plan_sha256: written for another plan\.json"):
        read_schedule(folder / "UAV1.schedule.json", plan_digest(folder))
    with pytest.raises(FlightError, match=r"run `cmpio mission .*` to write the missions of this plan"):
        fly_plan_dir(folder, progress=False)


@pytest.mark.parametrize(
    "key, value", [("arrival_time_s", 1.7e308), ("predicted_arrival_s", -1e9), ("flown_length_m", 1e12)]
)
def test_absurd_schedule_numbers_are_refused(tmp_path, key, value) -> None:
    folder = _plan(tmp_path)
    export_missions(folder)
    s = json.loads((folder / "UAV1.schedule.json").read_text())
    s[key] = value
    (folder / "UAV1.schedule.json").write_text(json.dumps(s))
    with pytest.raises(MissionError, match=rf"UAV1\.schedule\.json: {key}: .* is out of range; allowed"):
        read_schedule(folder / "UAV1.schedule.json")


def test_a_route_longer_than_the_autopilots_speed_hold_allows_is_warned_about() -> None:
    sc = load_scenario(PAPER_TOML.parent / "crosswind_75km.toml")
    allowed = sc.flight.max_arrival_error_s
    edge_s = allowed / SPEED_HOLD_FRACTION
    assert _long_route_warning(edge_s - 1.0, sc) is None
    text = _long_route_warning(1524.4, sc)
    assert text is not None and "4.6 s off T" in text and "--keep-schedule" in text
    assert _long_route_warning(float("inf"), sc) is None  # an infeasible route has its own reason


@pytest.mark.parametrize("toml", SCENARIOS, ids=lambda p: p.stem)
def test_no_climb_out_comes_within_d_of_another_uavs_hold(tmp_path, toml) -> None:
    # headwind_69n's seed-1 plan once held UAV2 4.5 km back, beyond UAV1's hold: its climb-out crossed
    # UAV1's hold circle and came 92 m from UAV1 in ArduPlane SITL.
    from tests.mission.test_hold import _climb_out_vs_ring_m

    folder = _plan(tmp_path, toml)
    export_missions(folder, allow_infeasible=True)
    scenario = load_scenario(toml)
    d_m = scenario.cooperation.early_separation_m
    starts = {}
    for u in scenario.uavs:
        st = read_schedule(folder / f"{u.name}.schedule.json")["start"]
        starts[u.name] = (
            np.array(u.start_m),
            Circle(tuple(st["hold_centre_m"]), st["hold_radius_m"], st["hold_direction"]),
        )
    step_m = scenario.cooperation.late_separation_m + scenario.margins.separation_m
    names = list(starts)
    for a, (s_a, hold_a) in starts.items():
        for b, (_, hold_b) in starts.items():
            # b's hold is occupied at a's climb-out when b launched first (plan order), and reached
            # unless it is a level (step_m) or more above a's
            if names.index(b) < names.index(a) and hold_b.centre_m[2] < hold_a.centre_m[2] + step_m:
                assert _climb_out_vs_ring_m(s_a, hold_a, hold_b) >= d_m - 3.0, (a, b)
