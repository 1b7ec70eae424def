"""Whether the compiled kernels (planner/kernels.py, numba) are used, and their lazy loading.

Importing numba and loading the cached kernels costs about 0.9 s per process (measured: 0.4 s for
`import numba`, 0.5 s for the first call of the cached cost kernel), so nothing is imported until the
first evaluation asks for a kernel: commands that never plan (`cmpio mission`, `fly`, `replay`) do not
pay it. `CMPIO_KERNELS=0` in the environment selects the numpy reference everywhere.
"""

from __future__ import annotations

import importlib.util
import os
from types import ModuleType

ENABLED = importlib.util.find_spec("numba") is not None and os.environ.get(
    "CMPIO_KERNELS", "1"
).strip().lower() not in {
    "0",
    "off",
    "no",
    "false",
}


def wanted(use_compiled: bool | None) -> bool:
    """Whether a call uses the kernels: the caller's `use_compiled` when given, else ENABLED."""
    return ENABLED if use_compiled is None else use_compiled


def kernels() -> ModuleType:
    """planner.kernels, imported on first use."""
    from planner import kernels as k

    return k
