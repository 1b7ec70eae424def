"""Each vehicle's GPS UTC, the common clock of the operation.

SYSTEM_TIME gives a vehicle's UTC (`time_unix_usec`, from its GPS) beside its boot clock
(`time_boot_ms`), so every message stamped with `time_boot_ms` (GLOBAL_POSITION_INT, ATTITUDE, ...)
can be put on UTC: utc = time_boot_ms / 1000 + offset. Real vehicles' GPS clocks agree to well under a
millisecond, so equal UTC stamps are the same instant for the whole fleet whatever the links delay.
SITL vehicles started with the same `--start-time` share a simulated UTC that runs at their speed-up;
each simulates its own world, so equal stamps are again the same simulated instant, however unevenly a
loaded machine runs them. The host's wall clock is used only for link age (how long a link has been
silent), never to time the flight.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

MIN_VALID_UNIX_S = 1_500_000_000.0  # 2017: a vehicle without GPS time reports 0 (or its boot clock)


@dataclass
class VehicleClock:
    offset_s: float | None = None  # utc - time_boot
    last_utc_s: float | None = None
    _samples: list[tuple[float, float]] = field(default_factory=list)  # (wall, utc), the last few

    def system_time(self, time_unix_usec: int, time_boot_ms: int, wall_s: float | None = None) -> None:
        utc = time_unix_usec / 1e6
        if utc < MIN_VALID_UNIX_S:
            return
        self.offset_s = utc - time_boot_ms / 1000.0
        self.last_utc_s = utc
        self._samples.append((time.monotonic() if wall_s is None else wall_s, utc))
        del self._samples[:-20]

    @property
    def valid(self) -> bool:
        return self.offset_s is not None

    def utc(self, time_boot_ms: int) -> float | None:
        return None if self.offset_s is None else time_boot_ms / 1000.0 + self.offset_s

    def rate(self) -> float:
        """Vehicle seconds per wall second over the last SYSTEM_TIMEs (1 for a real vehicle, about the
        speed-up for SITL); 1 until two samples 1 s of wall time apart."""
        if len(self._samples) < 2:
            return 1.0
        (w0, u0), (w1, u1) = self._samples[0], self._samples[-1]
        return (u1 - u0) / (w1 - w0) if w1 - w0 > 1.0 else 1.0

    def utc_now(self, wall_s: float | None = None) -> float | None:
        """This vehicle's UTC now, extrapolated from its last SYSTEM_TIME at its clock rate."""
        if not self._samples:
            return None
        w, u = self._samples[-1]
        return u + self.rate() * ((time.monotonic() if wall_s is None else wall_s) - w)


def skews_s(clocks: dict[str, VehicleClock], wall_s: float | None = None) -> dict[str, float]:
    """Each vehicle's UTC minus the fleet's median UTC at one host instant (NaN without GPS time)."""
    now = {n: c.utc_now(wall_s) for n, c in clocks.items()}
    known = sorted(v for v in now.values() if v is not None)
    if not known:
        return {n: math.nan for n in clocks}
    mid = known[len(known) // 2] if len(known) % 2 else 0.5 * (known[len(known) // 2 - 1] + known[len(known) // 2])
    return {n: (math.nan if v is None else v - mid) for n, v in now.items()}
