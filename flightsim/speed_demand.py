"""The airspeed demand as ArduPlane's TECS forms it from the commanded EAS (ArduPlane AP_TECS.cpp
`update_pitch_throttle`, `_update_speed_demand`).

- The command is an equivalent airspeed (DO_CHANGE_SPEED, AIRSPEED_CRUISE, the ground station's
  speed commands); TECS demands TAS = EAS · EAS2TAS at the *current* altitude, so a climbing leg
  speeds up in TAS at constant EAS (the mission timing uses each leg's mean altitude for that).
- The TAS demand is limited to [AIRSPEED_MIN, AIRSPEED_MAX] · EAS2TAS.
- It moves towards a new value at most at 0.5·TECS_CLMB_MAX·g/TAS up (half the largest specific
  energy rate, the margin TECS keeps for the height loop) and at about 0.9·TECS_SINK_MIN·g/TAS down
  (the descent limit of recent AP_TECS versions, simplified to one constant factor: the timing cannot
  tell the details apart, the hold's speed steps are a few m/s).
The rate of the demand (`rate_mps2`) is the TECS kinetic-energy feed-forward.
"""

from __future__ import annotations

from planner.world.atmosphere import eas2tas_at

G_MPS2 = 9.80665


class SpeedDemand:
    """Rate-limited TAS demand. `update` once per control step."""

    def __init__(
        self,
        clmb_max_mps: float,
        sink_min_mps: float,
        dt_s: float,
        temperature_offset_k: float = 0.0,
        min_eas_mps: float | None = None,
        max_eas_mps: float | None = None,
        min_tas_mps: float = 0.0,
        max_tas_mps: float = 1e9,
    ) -> None:
        self.ste_dot_max = clmb_max_mps * G_MPS2
        self.ste_dot_min = sink_min_mps * G_MPS2
        self.dt = dt_s
        self.dtemp = temperature_offset_k
        self.min_eas, self.max_eas = min_eas_mps, max_eas_mps
        self.min_tas, self.max_tas = min_tas_mps, max_tas_mps
        self.tas_dem_mps: float | None = None
        self.rate_mps2 = 0.0
        self.eas2tas = 1.0

    def target_tas_mps(self, eas_mps: float, alt_amsl_m: float, eas2tas: float | None = None) -> float:
        """EAS -> TAS at the current altitude, within the airspeed limits (EAS from the .parm, else the
        profile's TAS limits). `eas2tas`: eas2tas_at(alt_amsl_m, ΔT) when the caller has it already."""
        k = eas2tas_at(alt_amsl_m, self.dtemp) if eas2tas is None else eas2tas
        self.eas2tas = k
        tas = eas_mps * k
        if self.min_eas is not None and self.max_eas is not None:
            return min(max(tas, self.min_eas * k), self.max_eas * k)
        return min(max(tas, self.min_tas), self.max_tas)

    def update(self, eas_mps: float, alt_amsl_m: float, tas_state_mps: float, eas2tas: float | None = None) -> float:
        if eas2tas is None:
            target = self.target_tas_mps(eas_mps, alt_amsl_m)
        else:  # target_tas_mps written out: called per aircraft and control step
            self.eas2tas = eas2tas
            tas = eas_mps * eas2tas
            # min(max(tas, lo), hi) as min and max decide (the second argument only if strictly beyond)
            if self.min_eas is not None and self.max_eas is not None:
                lo, hi = self.min_eas * eas2tas, self.max_eas * eas2tas
            else:
                lo, hi = self.min_tas, self.max_tas
            v = lo if lo > tas else tas
            target = hi if hi < v else v
        if self.tas_dem_mps is None:  # first call: start on the demand (the aircraft is trimmed at it)
            self.tas_dem_mps = target
            self.rate_mps2 = 0.0
            return target
        v = 3.0 if tas_state_mps < 3.0 else tas_state_mps  # max(tas, 3)
        up, down = 0.5 * self.ste_dot_max / v, 0.9 * self.ste_dot_min / v
        prev = self.tas_dem_mps
        if target - prev > up * self.dt:
            self.tas_dem_mps, self.rate_mps2 = prev + up * self.dt, up
        elif target - prev < -down * self.dt:
            self.tas_dem_mps, self.rate_mps2 = prev - down * self.dt, -down
        else:
            self.tas_dem_mps = target
            self.rate_mps2 = (target - prev) / self.dt
        return self.tas_dem_mps
