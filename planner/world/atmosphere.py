"""ISA atmosphere (ICAO Doc 7488/3, 1993; ISO 2533:1975) up to 20 km, with a temperature offset.

Constants are the standard's: sea level T0 = 288.15 K, p0 = 101 325 Pa, rho0 = 1.225 kg/m³,
g0 = 9.80665 m/s², R = 287.05287 J/(kg·K), troposphere lapse rate 6.5 K per km of geopotential height
up to the tropopause at 11 000 m (T = 216.65 K), isothermal above (to 20 km). The standard's
altitudes are geopotential; a geometric altitude z is converted with the Earth radius of the
standard, h = r0·z / (r0 + z), r0 = 6 356 766 m.

ISA+ΔT (`temperature_offset_k`): the temperature is ISA + ΔT at every altitude while the pressure is
the ISA pressure of the altitude (the altitude is read as a pressure altitude, the usual convention
for performance work); the density follows from the gas law. ΔT = 0 is the standard atmosphere.

`eas2tas(alt, ΔT) = sqrt(rho0 / rho)`: true airspeed = equivalent airspeed · eas2tas.
"""

from __future__ import annotations

import math

import numpy as np

T0_K = 288.15
P0_PA = 101_325.0
RHO0_KGPM3 = 1.225
G0_MPS2 = 9.80665
R_JPKGK = 287.05287
LAPSE_KPM = 0.0065
TROPOPAUSE_GEOPOTENTIAL_M = 11_000.0
T11_K = T0_K - LAPSE_KPM * TROPOPAUSE_GEOPOTENTIAL_M  # 216.65 K
EARTH_RADIUS_M = 6_356_766.0  # ISO 2533's r0 for geopotential height
MAX_ALTITUDE_M = 20_000.0  # the isothermal layer ends at 20 km geopotential
MIN_ALTITUDE_M = -2_000.0  # the standard's table starts at -2 km

_EXPONENT = G0_MPS2 / (R_JPKGK * LAPSE_KPM)  # 5.25588
_P11_PA = P0_PA * (T11_K / T0_K) ** _EXPONENT


def geopotential_altitude_m(alt_m: np.ndarray | float) -> np.ndarray:
    """Geopotential height of a geometric altitude above mean sea level."""
    z = np.asarray(alt_m, dtype=float)
    return EARTH_RADIUS_M * z / (EARTH_RADIUS_M + z)


def geometric_altitude_m(geopotential_m: np.ndarray | float) -> np.ndarray:
    """Inverse of `geopotential_altitude_m` (the standard's tables are by geopotential height)."""
    h = np.asarray(geopotential_m, dtype=float)
    return EARTH_RADIUS_M * h / (EARTH_RADIUS_M - h)


def _checked_geopotential(alt_amsl_m: np.ndarray | float) -> np.ndarray:
    h = geopotential_altitude_m(alt_amsl_m)
    if np.any(~np.isfinite(h)) or np.any(h < MIN_ALTITUDE_M) or np.any(h > MAX_ALTITUDE_M):
        raise ValueError(
            f"altitude {alt_amsl_m!r} m AMSL is outside the ISA model; allowed "
            f"[{MIN_ALTITUDE_M:g}, {MAX_ALTITUDE_M:g}] m geopotential"
        )
    return h


def isa_temperature_k(alt_amsl_m: np.ndarray | float, temperature_offset_k: float = 0.0) -> np.ndarray:
    """Static air temperature at a geometric altitude AMSL, ISA + ΔT."""
    h = _checked_geopotential(alt_amsl_m)
    t_isa = np.where(h <= TROPOPAUSE_GEOPOTENTIAL_M, T0_K - LAPSE_KPM * h, T11_K)
    return t_isa + temperature_offset_k


def isa_pressure_pa(alt_amsl_m: np.ndarray | float) -> np.ndarray:
    """Static pressure at a geometric altitude AMSL (ISA; independent of ΔT, see the module docstring)."""
    h = _checked_geopotential(alt_amsl_m)
    tropo = P0_PA * (1.0 - LAPSE_KPM * h / T0_K) ** _EXPONENT
    strato = _P11_PA * np.exp(-G0_MPS2 * (h - TROPOPAUSE_GEOPOTENTIAL_M) / (R_JPKGK * T11_K))
    return np.where(h <= TROPOPAUSE_GEOPOTENTIAL_M, tropo, strato)


def isa_density_kgpm3(alt_amsl_m: np.ndarray | float, temperature_offset_k: float = 0.0) -> np.ndarray:
    """Air density from the gas law, rho = p / (R·T)."""
    return isa_pressure_pa(alt_amsl_m) / (R_JPKGK * isa_temperature_k(alt_amsl_m, temperature_offset_k))


def eas2tas(alt_amsl_m: np.ndarray | float, temperature_offset_k: float = 0.0) -> np.ndarray:
    """TAS / EAS = sqrt(rho0 / rho): about 1.24 at 4.3 km, 1.29 at 5 km in the standard atmosphere."""
    return np.sqrt(RHO0_KGPM3 / isa_density_kgpm3(alt_amsl_m, temperature_offset_k))


def eas2tas_at(alt_amsl_m: float, temperature_offset_k: float = 0.0) -> float:
    """`eas2tas` of one altitude, in plain floats: the flight engine asks it twice per control step, where
    the array version's checks cost a third of a Monte Carlo run. The same formulas (equal to the array
    version within a few ulp, tests/planner/world/test_atmosphere.py)."""
    z = float(alt_amsl_m)
    h = EARTH_RADIUS_M * z / (EARTH_RADIUS_M + z)
    if not MIN_ALTITUDE_M <= h <= MAX_ALTITUDE_M:  # also false for NaN
        raise ValueError(
            f"altitude {alt_amsl_m!r} m AMSL is outside the ISA model; allowed "
            f"[{MIN_ALTITUDE_M:g}, {MAX_ALTITUDE_M:g}] m geopotential"
        )
    if h <= TROPOPAUSE_GEOPOTENTIAL_M:
        t_isa = T0_K - LAPSE_KPM * h
        p = P0_PA * (1.0 - LAPSE_KPM * h / T0_K) ** _EXPONENT
    else:
        t_isa = T11_K
        p = _P11_PA * math.exp(-G0_MPS2 * (h - TROPOPAUSE_GEOPOTENTIAL_M) / (R_JPKGK * T11_K))
    rho = p / (R_JPKGK * (t_isa + temperature_offset_k))
    return math.sqrt(RHO0_KGPM3 / rho)
