"""The scenario key table of docs/reference/scenario-keys.md is generated from the loader's schema: one
definition of every key's type, range and default (the README had drifted: `[[uavs]].name` was described
as the scenario name)."""

from __future__ import annotations

from pathlib import Path

from planner import scenario as sc
from planner.scenario_keys import BEGIN, END, MEANINGS, TABLES, reference_table, rows

PAGE = Path(__file__).resolve().parents[2] / "docs" / "reference" / "scenario-keys.md"


def test_the_reference_page_table_is_the_generated_one():
    text = PAGE.read_text(encoding="utf-8")
    inside = text[text.index(BEGIN) + len(BEGIN) : text.index(END)].strip()
    assert inside == reference_table(), "run: python -m planner.scenario_keys --write docs/reference/scenario-keys.md"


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
