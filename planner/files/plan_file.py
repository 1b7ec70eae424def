"""plan.json: its format constants and its one reader, used by every command that reads a plan.

`planner/plan.py` writes it (`PlanResult.to_dict`); the plan folder's reader (`PlanFolder.plan`,
planner/files/folder.py) reads it with `check_plan` for every command (`cmpio mission`, `fly`, `replay`,
`execute`), so that a damaged plan.json gets the same one-line answer from all of them. It checks what does not
depend on the scenario: the format and version, the mode and the common arrival time, `feasible` and
`reasons`, and per UAV a name, a `feasible` flag and at least two finite waypoints within MAX_COORD_M of
the origin (a finite but absurd coordinate, -1e308, once made the replay's figures draw forever). What
does depend on the scenario (the UAV names, start and target, speeds) is checked by the reader's caller.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from planner.files.safe_read import is_finite_number

PLAN_FORMAT = "cmpio-plan"
PLAN_VERSION = 2
# Version 1 called the per-iteration curve `best_fitness_per_iteration`; it holds the penalised
# objective (fitness plus constraint penalties), hence the rename. A version 1 plan is still read: the
# reader gives it the new key.
READABLE_VERSIONS = (1, 2)
RENAMED_KEYS = {1: {"best_fitness_per_iteration": "best_objective_per_iteration"}}
MODES = ("cooperative", "independent")
MAX_COORD_M = 250_000.0  # the largest flight space (200 km, scenario.space) and its holds, with room
MAX_ARRIVAL_S = 1e7


class PlanFileError(Exception):
    """A plan.json that is not one cmpio wrote (one line, naming the file and the key)."""


def _fail(path: Path, key: str, why: str) -> PlanFileError:
    return PlanFileError(f"{path}: {key}: {why}")


def check_plan(plan: Any, path: Path) -> dict[str, Any]:
    """`plan` if it is a plan.json cmpio wrote (see the module docstring), else PlanFileError."""
    if not isinstance(plan, dict):
        raise PlanFileError(f"{path}: must hold a JSON object, got {type(plan).__name__}")
    if plan.get("format") != PLAN_FORMAT:
        raise _fail(path, "format", f"expected {PLAN_FORMAT!r}, got {plan.get('format')!r}")
    version = plan.get("version")
    if type(version) is not int or version not in READABLE_VERSIONS:
        raise _fail(path, "version", f"expected {PLAN_VERSION} (or 1), got {version!r}")
    if plan.get("mode") not in MODES:
        raise _fail(path, "mode", f"expected one of {', '.join(MODES)}, got {plan.get('mode')!r}")
    if not isinstance(plan.get("feasible"), bool):
        raise _fail(path, "feasible", f"must be true or false, got {plan.get('feasible')!r}")
    t = plan.get("arrival_time_s")
    if plan["mode"] == "cooperative" and not (is_finite_number(t) and 1e-3 <= t <= MAX_ARRIVAL_S):
        raise _fail(path, "arrival_time_s", f"must be a finite number in [0.001, {MAX_ARRIVAL_S:g}], got {t!r}")
    if plan["mode"] == "independent" and t is not None:
        raise _fail(path, "arrival_time_s", "must be null in independent mode")
    reasons = plan.get("reasons", [])
    if not isinstance(reasons, list) or not all(isinstance(r, str) for r in reasons):
        raise _fail(path, "reasons", "must be a list of sentences")
    uavs = plan.get("uavs")
    if not isinstance(uavs, list) or not uavs:
        raise _fail(path, "uavs", "must be a non-empty list of UAV plans")
    seen: set[str] = set()
    for i, u in enumerate(uavs):
        key = f"uavs[{i}]"
        if not isinstance(u, dict) or not isinstance(u.get("name"), str) or not u["name"]:
            raise _fail(path, f"{key}.name", "missing or not a string")
        if u["name"] in seen:
            raise _fail(path, f"{key}.name", f"duplicate UAV {u['name']!r}")
        seen.add(u["name"])
        for old, new in RENAMED_KEYS.get(version, {}).items():
            if old in u and new not in u:
                u[new] = u.pop(old)
        if not isinstance(u.get("feasible", True), bool):
            raise _fail(path, f"{key}.feasible", f"must be true or false, got {u.get('feasible')!r}")
        wps = u.get("waypoints_m")
        if not isinstance(wps, list) or len(wps) < 2:
            raise _fail(path, f"{key}.waypoints_m", "must be a list of at least 2 points [x, y, z] (start ... target)")
        for j, w in enumerate(wps):
            if not isinstance(w, list) or len(w) != 3 or not all(is_finite_number(c) for c in w):
                raise _fail(path, f"{key}.waypoints_m[{j}]", f"must be [x, y, z], finite metres, got {w!r}"[:200])
            if max(abs(c) for c in w) > MAX_COORD_M:
                raise _fail(
                    path,
                    f"{key}.waypoints_m[{j}]",
                    f"a coordinate of {max(abs(c) for c in w):.3g} m; allowed within ±{MAX_COORD_M:g} m of "
                    "the origin (the largest flight space)",
                )
    return plan


def read_plan_file(path: str | Path, error: type[Exception]) -> dict[str, Any]:
    """The checked content of the plan.json at `path`; `error` (one line) for anything else. Read through
    the folder's one reader (planner/files/folder.py), which is what every command uses."""
    from planner.files.folder import PlanFolder

    path = Path(path)
    if path.name != "plan.json":
        raise error(f"{path}: a plan file is called plan.json")
    return PlanFolder(path.parent, error).plan()


def check_scenario_beside(plan: dict[str, Any], path: Path, scenario: bytes | None) -> None:
    """A plan records the SHA-256 of the scenario.toml written beside it (`cmpio plan` writes both in one
    batch): a plan.json next to another scenario.toml (a copy, an edit, a write cut short) is refused
    instead of being read against a scenario it was not made from. `scenario`: that file's bytes, None
    if there is none."""
    digest = plan.get("scenario_sha256")
    if digest is None:  # a plan.json from before the key, or one written by a test
        return
    if not isinstance(digest, str) or len(digest) != 64:
        raise _fail(path, "scenario_sha256", "must be the SHA-256 (64 hex digits) of the scenario it was made from")
    if scenario is None:
        return  # the callers that need the scenario say it is missing
    if hashlib.sha256(scenario).hexdigest() != digest:
        raise _fail(
            path,
            "scenario_sha256",
            f"planned from another scenario than {path.parent / 'scenario.toml'} (edited or copied in since, or a "
            "write cut short); run `cmpio plan` again",
        )
