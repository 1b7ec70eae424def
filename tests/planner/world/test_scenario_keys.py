"""The scenario key table of docs/reference/scenario-keys.md is generated from the loader's schema: one
definition of every key's type, range and default (the README had drifted: `[[uavs]].name` was described
as the scenario name)."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

from planner.world import scenario as sc
from planner.world.scenario_keys import BEGIN, END, MEANINGS, TABLES, reference_table, rows
from planner.world.wind import WindForecast

PAGE = Path(__file__).resolve().parents[3] / "docs" / "reference" / "scenario-keys.md"


def test_the_reference_page_table_is_the_generated_one():
    text = PAGE.read_text(encoding="utf-8")
    inside = text[text.index(BEGIN) + len(BEGIN) : text.index(END)].strip()
    assert inside == reference_table(), (
        "run: python -m planner.world.scenario_keys --write docs/reference/scenario-keys.md"
    )


def test_every_key_has_a_meaning_and_every_meaning_a_key():
    keys = {(r[0], r[1]) for r in rows()}
    assert set(MEANINGS) == keys
    assert all(MEANINGS[k].strip() for k in keys)


def test_every_schema_table_the_loader_reads_is_in_the_reference():
    documented = {id(t) for _, t in TABLES[1:]}
    nested = [v[1] for v in sc.TOP.values() if v[0] in ("table", "table_map")] + list(sc._LIST_ITEMS.values())
    assert all(id(t) in documented for t in nested)
    assert {k for k, v in sc.TOP.items() if not v[0].startswith("table")} == set(TABLES[0][1])


def test_the_table_says_what_the_loader_checks():
    r = {(a, b): (kind, allowed, default) for a, b, kind, allowed, default, _ in rows()}
    assert r[("origin", "lat_deg")] == ("float", "[-89, 89]", "required")
    assert r[("algorithm", "population")] == ("int", "[4, 100000]", "`50`")
    assert r[("mission", "end_loiter")] == ("str", '`"stacked"`, `"spread"`', '`"stacked"`')
    assert r[("profiles.NAME", "climb_rate_max_mps")][2] == "unstated (no limit)"


# The data classes whose fields mirror a schema table (issue 30: every default written once).
MIRRORS = (
    (sc.Origin, sc.ORIGIN),
    (sc.Profile, sc.PROFILE),
    (sc.FlightChecks, sc.FLIGHT),
    (sc.Margins, sc.MARGINS),
    (sc.Atmosphere, sc.ATMOSPHERE),
    (sc.MissionSettings, sc.MISSION),
    (WindForecast, sc.WIND),
)


def test_every_data_class_default_is_the_schema_default():
    for cls, table in MIRRORS:
        for f in dataclasses.fields(cls):
            if f.default is dataclasses.MISSING or f.name not in table:
                continue
            assert f.default == table[f.name][3], (
                f"{cls.__name__}.{f.name}: {f.default!r} != schema {table[f.name][3]!r}"
            )
    assert sc.Scenario.__dataclass_fields__["wind"].default_factory() == WindForecast()


def _literal(node: ast.AST) -> bool:
    if isinstance(node, ast.UnaryOp):
        return _literal(node.operand)
    if isinstance(node, ast.Attribute):  # math.inf
        return True
    return isinstance(node, ast.Constant) and node.value is not None


def test_no_scenario_default_is_written_outside_the_schema():
    """The data classes of planner/world/scenario.py take each default from the schema (`schema_default`); a
    number or string written as a field default is a second copy that can drift."""
    tree = ast.parse(Path(sc.__file__).read_text(encoding="utf-8"))
    second = []
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        for stmt in cls.body:
            if isinstance(stmt, ast.AnnAssign) and stmt.value is not None and _literal(stmt.value):
                second.append(f"{cls.name}.{ast.unparse(stmt.target)} = {ast.unparse(stmt.value)}")
    assert not second, f"defaults written outside the schema: {second}"
