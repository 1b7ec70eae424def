"""Whether the compiled kernels (planner/kernels.py, numba) are used, and their lazy loading.

Importing numba and loading the cached kernels costs 0.6-0.9 s per process (measured: 0.4-0.5 s for
`import numba`, 0.3-0.5 s for the first calls of the cached kernels), so nothing is imported until the
first evaluation asks for a kernel: commands that never plan (`cmpio mission`, `fly`, `replay`) do not
pay it. `CMPIO_KERNELS=0` in the environment selects the numpy reference everywhere, `CMPIO_KERNELS=always`
the kernels for every plan (to measure both ways: benchmarks/startup_bench.py).

The kernels are used only where they pay for their loading (`pays`). A plan's numpy evaluation time
is close to 5 us per unit of work n_uav * evaluations per UAV * (n_uav + 8) -- the path cost grows
with the evaluations, the cooperation checks with the other UAVs -- over 3-24 UAVs and route+cma,
route+cm-pio and cm-pio (measured in-process, warm, 2026-12-24); the kernels take a third to a
ninth of that. Loading them pays from about 200 000 units: the default planner's 10 UAVs (3 UAVs:
0.19 s in numpy, 0.08 s compiled plus 0.7 s of loading), and every CM-PIO plan (3 UAVs: 2.8 s in numpy,
0.4 s compiled). The two give the same plans (the kernels equal the numpy reference to 1e-9,
tests/planner/test_kernels.py; the bundled plans are byte-identical either way,
tests/planner/test_plan_bytes.py).
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib.util
import os
import sys
from collections.abc import Iterator
from types import ModuleType

ENABLED = importlib.util.find_spec("numba") is not None and os.environ.get(
    "CMPIO_KERNELS", "1"
).strip().lower() not in {
    "0",
    "off",
    "no",
    "false",
}

PAYS_FROM_WORK = 200_000  # n_uav * evaluations per UAV * (n_uav + 8), see above
ALWAYS = ENABLED and os.environ.get("CMPIO_KERNELS", "").strip().lower() == "always"  # for measuring

_CHOSEN: contextvars.ContextVar[bool | None] = contextvars.ContextVar("cmpio_kernels_chosen", default=None)


def pays(n_uavs: int, evaluations_per_uav: int) -> bool:
    """Whether a plan of this size is faster with the kernels, their loading included (and they exist)."""
    return ALWAYS or (ENABLED and n_uavs * evaluations_per_uav * (n_uavs + 8) >= PAYS_FROM_WORK)


@contextlib.contextmanager
def choose(use: bool) -> Iterator[None]:
    """Within the block, calls that leave `use_compiled` unset use the kernels iff `use` (and ENABLED)."""
    token = _CHOSEN.set(bool(use) and ENABLED)
    try:
        yield
    finally:
        _CHOSEN.reset(token)


def wanted(use_compiled: bool | None) -> bool:
    """Whether a call uses the kernels: the caller's `use_compiled` when given, else the block's
    `choose`, else ENABLED."""
    if use_compiled is not None:
        return use_compiled
    chosen = _CHOSEN.get()
    return ENABLED if chosen is None else chosen


def loaded() -> bool:
    """Whether the kernels are loaded in this process already (a plan used them: numba's import and start
    are paid), or forced with CMPIO_KERNELS=always; never with CMPIO_KERNELS=0 or without numba. For
    compiled code elsewhere that pays only once numba is in (mission/compiled_gaps.py)."""
    return ENABLED and (ALWAYS or "planner.kernels" in sys.modules)


def kernels() -> ModuleType:
    """planner.kernels, imported on first use."""
    from planner import kernels as k

    return k
