"""Imports point one way (README, Layout): planner ← mission ← flightsim ← cmpio; executors imports none of
them; inside planner, the world and files rooms import nothing of the planning. Every import of every
product module is read from its source, those inside functions included (a lazy import is still a
dependency), so a module that reaches the wrong way fails here with its line."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planner", "mission", "flightsim", "executors", "cmpio")
# What a module of each room may import of the project (its own room always).
FLOOR = {"planner.world", "planner.files"}
PLANNER = {"planner", *FLOOR}
ALLOWED = {
    "planner.world": FLOOR,
    "planner.files": FLOOR,
    "planner": PLANNER,
    "mission": {*PLANNER, "mission"},
    "flightsim": {*PLANNER, "mission", "flightsim", "executors"},
    "executors": {"executors"},
    "cmpio": {*PLANNER, "mission", "flightsim", "executors", "cmpio"},
}


def room(module: str) -> str:
    for r in ("planner.world", "planner.files"):
        if module == r or module.startswith(r + "."):
            return r
    return module.split(".")[0]


def modules() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def project_imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import of a project package in the file."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            # `from planner import compiled` imports planner.compiled; `from planner.world import x` the room
            names = [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        found += [(node.lineno, n) for n in names if n.split(".")[0] in PACKAGES]
    return found


def test_the_rooms_are_found():
    rooms = {room(".".join(p.relative_to(ROOT).with_suffix("").parts)) for p in modules()}
    assert rooms == set(ALLOWED)


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_one_way(path: Path):
    own = room(".".join(path.relative_to(ROOT).with_suffix("").parts))
    wrong = [
        f"{path.relative_to(ROOT)}:{line}: imports {name} ({room(name)}), not allowed in {own}"
        for line, name in project_imports(path)
        if room(name) not in ALLOWED[own]
    ]
    assert not wrong, "\n".join(wrong)


def test_a_wrong_way_import_is_caught(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from mission.export import export\n", encoding="utf-8")
    ((line, name),) = project_imports(f)
    assert (line, name) == (2, "mission.export.export")
    assert room(name) not in ALLOWED["planner.world"] and room(name) not in ALLOWED["planner"]
