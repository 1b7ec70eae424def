"""The project's bytecode cached before a benchmark times whole processes.

Python keeps a module's compiled bytecode in __pycache__ the first time it imports it (pip compiles it
at install time for a regular install), so a user's second and later `cmpio` commands read it instead
of compiling every module again. An environment with PYTHONDONTWRITEBYTECODE=1 never writes it and
pays the compilation in every process (measured here, 24 UAVs: 0.25-0.3 s of a 2.0-2.5 s `cmpio plan`);
`cache_bytecode` writes it once (compileall writes whatever that variable says), so the timed
processes see what a user's do.
"""

from __future__ import annotations

import compileall
import os
from pathlib import Path

PACKAGES = ("cmpio", "planner", "mission", "flightsim", "executors")


def cache_bytecode(root: Path) -> str:
    """Compile the project's packages under root into __pycache__; returns a line saying so."""
    ok = all(compileall.compile_dir(root / name, quiet=1) for name in PACKAGES)
    note = (
        " (PYTHONDONTWRITEBYTECODE is set here: without this every process compiled them)"
        if os.environ.get("PYTHONDONTWRITEBYTECODE")
        else ""
    )
    return f"bytecode: {'cached' if ok else 'NOT all cached'} for {', '.join(PACKAGES)}{note}"
