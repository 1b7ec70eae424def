"""The wind forecast: schema defaults, the keys that moved out of [flight], the direction convention
and the layer interpolation."""

import numpy as np
import pytest

from planner.world.scenario import Margins, ScenarioError, scenario_from_dict
from planner.world.wind import WindForecast, WindLayer, wind_from_deg_speed, wind_vector_mps
from tests.planner.conftest import flat_dict


def load(raw):
    return scenario_from_dict(raw, "w.toml")


def test_defaults_are_calm_and_the_documented_margins():
    s = load(flat_dict())
    assert s.wind == WindForecast() and s.wind.is_calm
    assert s.margins == Margins(wind_zone_m=150.0, separation_m=50.0)
    fl = s.flight
    assert (fl.forecast_error_speed_mps, fl.forecast_error_dir_deg, fl.max_arrival_error_s) == (0.0, 0.0, 3.0)
    assert np.array_equal(s.wind.vector_mps(4000.0), [0.0, 0.0])
    assert not np.signbit(s.wind.vector_mps(4000.0)).any()  # no -0.0 written anywhere


def test_wind_and_margins_tables_are_read():
    raw = flat_dict()
    raw["wind"] = {"from_deg": 270.0, "speed_mps": 3.0}
    raw["margins"] = {"wind_zone_m": 200.0, "separation_m": 0.0}
    raw["flight"] = {"forecast_error_speed_mps": 2.0, "forecast_error_dir_deg": 20.0, "max_arrival_error_s": 5}
    s = load(raw)
    assert s.wind == WindForecast(270.0, 3.0)
    assert s.margins == Margins(200.0, 0.0)
    assert (s.flight.forecast_error_speed_mps, s.flight.forecast_error_dir_deg, s.flight.max_arrival_error_s) == (
        2.0,
        20.0,
        5.0,
    )


@pytest.mark.parametrize("key", ["background_wind_east_mps", "background_wind_north_mps"])
def test_old_background_wind_keys_say_where_they_moved(key):
    raw = flat_dict()
    raw["flight"] = {key: 3.0}
    with pytest.raises(ScenarioError) as err:
        load(raw)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("w.toml: flight." + key)
    assert "[wind] speed_mps and from_deg" in msg


@pytest.mark.parametrize(
    ("table", "key", "value", "fragment"),
    [
        ("wind", "from_deg", 361.0, "wind.from_deg: 361.0 is out of range; allowed [0, 360]"),
        ("wind", "speed_mps", -1.0, "wind.speed_mps: -1.0 is out of range; allowed [0, 60]"),
        ("margins", "wind_zone_m", -1.0, "margins.wind_zone_m: -1.0 is out of range; allowed [0, 10000]"),
        ("margins", "separation_m", 1e5, "margins.separation_m: 100000.0 is out of range; allowed [0, 10000]"),
        ("flight", "forecast_error_speed_mps", 31.0, "allowed [0, 30]"),
        ("flight", "forecast_error_dir_deg", 181.0, "allowed [0, 180]"),
        ("flight", "max_arrival_error_s", -1.0, "allowed [0, 10000]"),
    ],
)
def test_ranges(table, key, value, fragment):
    raw = flat_dict()
    raw[table] = {key: value}
    with pytest.raises(ScenarioError) as err:
        load(raw)
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_layers_must_be_complete_and_rising():
    raw = flat_dict()
    raw["wind"] = {"layers": [{"alt_msl_m": 4000.0, "from_deg": 0.0}]}
    with pytest.raises(ScenarioError, match=r"wind\.layers\[0\]\.speed_mps: missing required key"):
        load(raw)
    raw["wind"] = {
        "layers": [
            {"alt_msl_m": 4000.0, "from_deg": 0.0, "speed_mps": 1.0},
            {"alt_msl_m": 4000.0, "from_deg": 0.0, "speed_mps": 2.0},
        ]
    }
    with pytest.raises(ScenarioError, match=r"wind\.layers\[1\]\.alt_msl_m: 4000 must be above"):
        load(raw)
    raw["wind"] = {"layers": [{"alt_msl_m": 30000.0, "from_deg": 0.0, "speed_mps": 1.0}]}
    with pytest.raises(ScenarioError, match=r"allowed \[-500, 20000\]"):
        load(raw)


@pytest.mark.parametrize(
    ("from_deg", "east", "north"),
    [
        (270.0, 1.0, 0.0),  # from the west: towards +east
        (90.0, -1.0, 0.0),
        (0.0, 0.0, -1.0),  # from the north: towards -north
        (360.0, 0.0, -1.0),
        (180.0, 0.0, 1.0),
        (225.0, np.sqrt(0.5), np.sqrt(0.5)),  # south-west wind blows towards the north-east
    ],
)
def test_direction_convention_is_meteorological(from_deg, east, north):
    v = WindForecast(from_deg, 10.0).vector_mps(1234.0)
    assert v.shape == (2,)
    assert np.allclose(v, [10.0 * east, 10.0 * north], atol=1e-12)
    back_deg, back_speed = wind_from_deg_speed(v)
    assert np.isclose(back_speed, 10.0) and np.isclose(np.mod(back_deg - from_deg + 180, 360) - 180, 0.0, atol=1e-9)


def test_steady_wind_has_the_shape_of_the_altitudes():
    fc = WindForecast(270.0, 5.0)
    assert fc.vector_mps(np.zeros((3, 4))).shape == (3, 4, 2)
    assert np.allclose(fc.vector_mps(np.array([-100.0, 0.0, 9000.0])), [[5.0, 0.0]] * 3)


def test_layers_interpolate_components_and_hold_outside():
    fc = WindForecast(
        from_deg=90.0,
        speed_mps=30.0,
        layers=(  # the top-level wind is ignored
            WindLayer(1000.0, 270.0, 10.0),  # towards +east 10
            WindLayer(3000.0, 180.0, 20.0),  # towards +north 20
        ),
    )
    alts = np.array([0.0, 1000.0, 1500.0, 2000.0, 3000.0, 8000.0])
    v = fc.vector_mps(alts)
    assert v.shape == (6, 2)
    assert np.allclose(v, [[10, 0], [10, 0], [7.5, 5], [5, 10], [0, 20], [0, 20]], atol=1e-12)
    # row by row == vectorized
    assert np.allclose([fc.vector_mps(float(a)) for a in alts], v, atol=0)
    assert not fc.is_calm


def test_layer_interpolation_through_a_reversal_is_continuous():
    fc = WindForecast(layers=(WindLayer(0.0, 270.0, 10.0), WindLayer(1000.0, 90.0, 10.0)))
    assert np.allclose(fc.vector_mps(500.0), [0.0, 0.0], atol=1e-12)


def test_vector_helper_broadcasts():
    v = wind_vector_mps(np.array([0.0, 90.0]), 2.0)
    assert v.shape == (2, 2) and np.allclose(v, [[0, -2], [-2, 0]], atol=1e-12)


def test_flight_simulation_background_is_the_forecast():
    from flightsim.wind import WindField

    raw = flat_dict()  # base altitude 4000 m MSL
    raw["wind"] = {
        "layers": [
            {"alt_msl_m": 4000.0, "from_deg": 270.0, "speed_mps": 4.0},
            {"alt_msl_m": 5000.0, "from_deg": 270.0, "speed_mps": 12.0},
        ]
    }
    s = load(raw)
    wf = WindField.from_scenario(s, turbulence=False)
    xyz = np.array([[0.0, 0.0, -50.0], [0.0, 0.0, 500.0], [0.0, 0.0, 2000.0]])
    wind, _, _ = wf.sample(xyz)
    assert np.allclose(wind, [[4, 0, 0], [8, 0, 0], [12, 0, 0]])
    assert np.allclose([wf.sample_point(*p)[:3] for p in xyz], wind)
    raw["wind"] = {"from_deg": 0.0, "speed_mps": 3.0}
    steady = WindField.from_scenario(load(raw), wind_scale=2.0)
    assert np.allclose(steady.sample(xyz)[0], [[0, -6, 0]] * 3)
