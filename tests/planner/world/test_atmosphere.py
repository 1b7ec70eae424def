"""ISA against the published ICAO Doc 7488 / ISO 2533 table values, and EAS2TAS with a temperature offset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.world.atmosphere import (
    eas2tas,
    eas2tas_at,
    geometric_altitude_m,
    geopotential_altitude_m,
    isa_density_kgpm3,
    isa_pressure_pa,
    isa_temperature_k,
)

# ICAO Doc 7488/3 (= ISO 2533) by geopotential height H: T (K), p (Pa), rho / rho0.
TABLE = [
    (0.0, 288.15, 101_325.0, 1.0),
    (1000.0, 281.65, 89_874.6, 0.9075),
    (5000.0, 255.65, 54_019.9, 0.6009),
    (11_000.0, 216.65, 22_632.1, 0.2971),
    (15_000.0, 216.65, 12_044.6, 0.1581),
    (20_000.0, 216.65, 5_474.89, 0.07187),
]


@pytest.mark.parametrize(("h", "t", "p", "sigma"), TABLE)
def test_isa_matches_the_icao_table(h, t, p, sigma) -> None:
    z = float(geometric_altitude_m(h))  # the functions take geometric altitude
    assert float(isa_temperature_k(z)) == pytest.approx(t, abs=1e-9)
    assert float(isa_pressure_pa(z)) == pytest.approx(p, rel=1e-5)  # the table prints 6 figures
    assert float(isa_density_kgpm3(z)) / 1.225 == pytest.approx(sigma, abs=6e-5)
    assert float(eas2tas(z)) == pytest.approx(1.0 / math.sqrt(sigma), rel=1e-4)


def test_geometric_and_geopotential_heights() -> None:
    assert float(geopotential_altitude_m(5000.0)) == pytest.approx(4996.07, abs=0.01)
    z = np.array([-1000.0, 0.0, 4300.0, 19000.0])
    assert geometric_altitude_m(geopotential_altitude_m(z)) == pytest.approx(z)


def test_eas2tas_at_the_plateau_and_the_loiter_scaling() -> None:
    # The brief's measured ArduPlane loiter scaling: 1.66x at 5 km.
    assert float(eas2tas(5000.0)) ** 2 == pytest.approx(1.66, abs=0.01)
    assert float(eas2tas(4300.0)) == pytest.approx(1.2423, abs=1e-4)


def test_temperature_offset() -> None:
    # Same pressure, warmer air: density down by T / (T + dT), eas2tas up by its square root.
    z, dt = 4500.0, 20.0
    t = float(isa_temperature_k(z))
    assert float(isa_temperature_k(z, dt)) == pytest.approx(t + dt)
    assert float(isa_density_kgpm3(z, dt)) == pytest.approx(float(isa_density_kgpm3(z)) * t / (t + dt))
    assert float(eas2tas(z, dt)) == pytest.approx(float(eas2tas(z)) * math.sqrt((t + dt) / t))
    assert float(eas2tas(z, -30.0)) < float(eas2tas(z))
    assert float(eas2tas(0.0, 0.0)) == pytest.approx(1.0, abs=1e-7)


def test_outside_the_model_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the ISA model"):
        eas2tas(25_000.0)


@given(st.floats(-1900.0, 19_900.0), st.floats(-60.0, 60.0))
def test_the_scalar_eas2tas_is_the_array_one(alt_m, dt_k):
    assert eas2tas_at(alt_m, dt_k) == pytest.approx(float(eas2tas(alt_m, dt_k)), rel=1e-14, abs=0.0)


@pytest.mark.parametrize("alt_m", [-2500.0, 25_000.0, float("nan"), float("inf")])
def test_the_scalar_eas2tas_refuses_what_the_array_one_refuses(alt_m):
    with np.errstate(invalid="ignore"), pytest.raises(ValueError, match="outside the ISA model"):
        eas2tas(alt_m)
    with pytest.raises(ValueError, match="outside the ISA model"):
        eas2tas_at(alt_m)
