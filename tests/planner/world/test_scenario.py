"""Scenario loading: every kind of bad input gives its own one-line ScenarioError."""

import copy
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.world.scenario import ScenarioError, load_scenario, scenario_from_dict
from tests.planner.conftest import PAPER, ROOT, flat_dict


def test_bundled_scenarios_load():
    names = set()
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        s = load_scenario(path)
        names.add(s.name)
        assert s.uavs
    assert "plateau_3uav_paper" in names


def test_paper_scenario_matches_the_tables(paper):
    assert [(p.x_m, p.y_m, p.height_m) for p in paper.terrain.peaks] == [
        (5000, 4000, 800),
        (11500, 9000, 1500),
        (5000, 16000, 1200),
        (15000, 16000, 700),
    ]
    assert [(w.x_m, w.y_m, w.z_m, w.radius_m) for w in paper.wind_zones] == [
        (6000, 14000, 800, 1000),
        (15000, 12000, 600, 500),
    ]
    p = paper.uavs[0].profile
    assert (p.max_turn_deg, p.max_length_m, p.min_leg_m, p.ceiling_m, p.max_climb_deg) == (120, 50000, 200, 1200, 80)
    assert (p.cruise_mps, p.min_mps, p.max_mps) == (50, 40, 60)
    assert (
        paper.algorithm.population,
        paper.algorithm.map_compass_iterations,
        paper.algorithm.landmark_iterations,
        paper.algorithm.waypoints,
    ) == (50, 100, 50, 11)
    assert (paper.cost.k1, paper.cost.k2, paper.cost.k3) == (0.4, 0.2, 0.4)
    assert (
        paper.cooperation.early_separation_m,
        paper.cooperation.late_separation_m,
        paper.cooperation.time_coefficient_s,
    ) == (500, 100, 300)


def bad(raw, fragment):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(raw, "bad.toml")
    msg = str(err.value)
    assert msg.startswith("bad.toml: ")
    assert "\n" not in msg
    assert fragment in msg, msg
    return msg


def test_unknown_key():
    raw = flat_dict()
    raw["space"]["z_max_km"] = 3
    msg = bad(raw, "space.z_max_km: unknown key")
    assert "allowed keys" in msg


def test_missing_key():
    raw = flat_dict()
    del raw["origin"]["lat_deg"]
    bad(raw, "origin.lat_deg: missing required key")


def test_wrong_type():
    raw = flat_dict()
    raw["algorithm"]["population"] = 20.5
    bad(raw, "algorithm.population: must be an integer in [4, 100000]")
    raw = flat_dict()
    raw["uavs"][0]["start_m"] = [0, 1]
    bad(raw, "uavs[0].start_m: must be a list of 3 numbers")


def test_out_of_range():
    raw = flat_dict()
    raw["profiles"]["p"]["max_turn_deg"] = 270
    bad(raw, "profiles.p.max_turn_deg: 270.0 is out of range; allowed [1, 180]")


def test_climb_and_sink_rates_are_optional_limits():
    import math

    p = scenario_from_dict(flat_dict(), "ok.toml").uavs[0].profile
    assert math.isinf(p.climb_rate_max_mps) and math.isinf(p.sink_rate_max_mps)  # unstated: no limit
    raw = flat_dict()
    raw["profiles"]["p"]["climb_rate_max_mps"] = 13.0
    assert scenario_from_dict(raw, "ok.toml").uavs[0].profile.climb_rate_max_mps == 13.0
    raw["profiles"]["p"]["sink_rate_max_mps"] = 0.0
    bad(raw, "profiles.p.sink_rate_max_mps: 0.0 is out of range; allowed [0.5, 100]")
    raw["profiles"]["p"]["sink_rate_max_mps"] = float("inf")
    bad(raw, "profiles.p.sink_rate_max_mps: must be a finite number in [0.5, 100]")


def test_inconsistent_speeds():
    raw = flat_dict()
    raw["profiles"]["p"]["cruise_mps"] = 70
    bad(raw, "profiles.p.cruise_mps: 70 must lie in [min_mps, max_mps] = [40, 60]")


def test_start_inside_terrain(paper_dict):
    raw = copy.deepcopy(paper_dict)
    raw["uavs"][0]["start_m"] = [0.0, 0.0, 0.0]  # Table 5 as printed
    bad(raw, "uavs[0].start_m: z = 0 m lies inside the terrain")


def test_target_inside_wind_zone(paper_dict):
    raw = copy.deepcopy(paper_dict)
    raw["uavs"][1]["target_m"] = [6000.0, 14000.0, 1100.0]
    bad(raw, "uavs[1].target_m: (6000, 14000, 1100) lies inside wind_zones[0]")


def test_target_too_far():
    raw = flat_dict()
    raw["profiles"]["p"]["max_length_m"] = 5000
    bad(raw, "uavs[0].target_m: is 9000 m from the start, farther than profiles.p.max_length_m = 5000 allows")


def test_start_outside_space_and_above_ceiling():
    raw = flat_dict()
    raw["uavs"][0]["start_m"] = [-10.0, 0.0, 300.0]
    bad(raw, "lies outside the flight space")
    raw = flat_dict()
    raw["uavs"][0]["target_m"] = [9000.0, 1000.0, 1500.0]
    bad(raw, "is above the ceiling")


def test_unknown_profile_and_duplicate_name():
    raw = flat_dict()
    raw["uavs"][0]["profile"] = "nope"
    bad(raw, "uavs[0].profile: unknown profile 'nope'")
    raw = flat_dict()
    raw["uavs"][1]["name"] = "A"
    bad(raw, "uavs[1].name: duplicate UAV name 'A'")


def test_file_level_errors(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    p = tmp_path / "broken.toml"
    p.write_text("name = \n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
    p.write_bytes(b"\xff\xfe")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="is a folder"):
        load_scenario(tmp_path)


scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True),
    st.text(max_size=5),
    st.lists(st.integers(), max_size=4),
)


@st.composite
def mutated(draw):
    raw = tomllib.loads(PAPER.read_text())
    for _ in range(draw(st.integers(1, 4))):
        table = raw
        path = []
        while isinstance(table, dict) and table:
            key = draw(st.sampled_from(sorted(table)))
            path.append(key)
            if isinstance(table[key], dict) and draw(st.booleans()):
                table = table[key]
                continue
            if isinstance(table[key], list) and table[key] and isinstance(table[key][0], dict) and draw(st.booleans()):
                table = table[key][draw(st.integers(0, len(table[key]) - 1))]
                continue
            action = draw(st.sampled_from(["replace", "delete", "add"]))
            if action == "replace":
                table[key] = draw(scalars)
            elif action == "delete":
                del table[key]
            else:
                table[draw(st.text(min_size=1, max_size=6))] = draw(scalars)
            break
    return raw


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_random_malformed_scenarios_only_raise_scenario_error(raw):
    try:
        scenario_from_dict(raw, "fuzz.toml")
    except ScenarioError as err:
        assert "\n" not in str(err)
        assert str(err).startswith("fuzz.toml: ")


def test_atmosphere_and_mission_tables_default_and_load():
    s = scenario_from_dict(flat_dict(), "ok.toml")
    assert s.atmosphere.temperature_offset_k == 0.0
    assert (s.mission.run_in_m, s.mission.end_loiter, s.mission.loiter_stack_m, s.mission.hold_radius_factor) == (
        1500.0,
        "stacked",
        150.0,
        1.1,
    )
    raw = flat_dict()
    raw["atmosphere"] = {"temperature_offset_k": 15}
    raw["mission"] = {"run_in_m": 2500.0, "end_loiter": "spread", "loiter_stack_m": 0, "hold_radius_factor": 2}
    s = scenario_from_dict(raw, "ok.toml")
    assert s.atmosphere.temperature_offset_k == 15.0 and s.mission.end_loiter == "spread"
    assert (s.mission.run_in_m, s.mission.hold_radius_factor) == (2500.0, 2.0)


@pytest.mark.parametrize(("table", "key", "value", "fragment"), [
    ("atmosphere", "temperature_offset_k", 61.0, "temperature_offset_k: 61.0 is out of range; allowed [-60, 60]"),
    ("mission", "run_in_m", 200.0, "mission.run_in_m: 200.0 is out of range; allowed [300, 20000]"),
    ("mission", "end_loiter", "circle", "mission.end_loiter: 'circle' is not allowed; allowed stacked, spread"),
    ("mission", "loiter_stack_m", -1.0, "mission.loiter_stack_m: -1.0 is out of range; allowed [0, 2000]"),
    ("mission", "hold_radius_factor", 1.0, "mission.hold_radius_factor: 1.0 is out of range; allowed [1.05, 5]"),
    ("mission", "hold_m", 1.0, "mission.hold_m: unknown key"),
])  # fmt: skip
def test_atmosphere_and_mission_keys_are_checked(table, key, value, fragment):
    raw = flat_dict()
    raw[table] = {key: value}
    bad(raw, fragment)


hostile_scalars = st.one_of(
    scalars,
    st.integers(-(10**400), 10**400),
    st.just(10**309),
    st.just(float("inf")),
    st.text(alphabet="$\\{}\n\t\x00", max_size=6),
    st.recursive(st.integers(), lambda kids: st.lists(kids, max_size=2), max_leaves=40),
)


@st.composite
def hostile(draw):
    raw = draw(mutated())
    table = raw
    while isinstance(table, dict) and table:  # one more value, anywhere, of the hostile kind
        key = draw(st.sampled_from(sorted(table)))
        if isinstance(table[key], dict) and draw(st.booleans()):
            table = table[key]
            continue
        table[key] = draw(hostile_scalars)
        break
    return raw


@pytest.mark.slow
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(hostile())
def test_a_thousand_hostile_scenarios_only_raise_scenario_error(raw):
    try:
        scenario_from_dict(raw, "fuzz.toml")
    except ScenarioError as err:
        assert "\n" not in str(err)
        assert str(err).startswith("fuzz.toml: ")
