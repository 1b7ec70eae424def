"""The README stays a short manual that works: its links and the docs' links lead somewhere, its commands
parse, the scenarios it names exist, and the generated reference pages say what the code says."""

from __future__ import annotations

import re
import shlex
import unicodedata
from pathlib import Path

import click
import pytest

from cmpio.cli import cli

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").rglob("*.md"))]
# The two commands of the quick start, exactly (CI runs the second).
QUICK_START = (
    "pip install -e . && cmpio run scenarios/plateau_3uav.toml --out runs/plateau",
    'pip install -e ".[test]" && pytest',
)

FENCE = re.compile(r"^(```|~~~)")
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
INLINE_CODE = re.compile(r"`[^`\n]+`")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def prose(text: str) -> str:
    """`text` without its fenced code blocks (their lines blanked, so line numbers stay)."""
    out, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line.strip()):
            fenced = not fenced
            out.append("")
            continue
        out.append("" if fenced else line)
    return "\n".join(out)


def code_blocks(text: str) -> list[str]:
    blocks, current, fenced = [], [], False
    for line in text.splitlines():
        if FENCE.match(line.strip()):
            if fenced:
                blocks.append("\n".join(current))
                current = []
            fenced = not fenced
            continue
        if fenced:
            current.append(line)
    return blocks


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: markup dropped, lower case, punctuation removed, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = text.replace("`", "").replace("*", "").strip().lower()
    kept = []
    for ch in text:
        if ch in " -_" or unicodedata.category(ch)[0] in "LN":
            kept.append(ch)
    return "".join(kept).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    result = set()
    for line in prose(page.read_text(encoding="utf-8")).splitlines():
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        result.add(base if n == 0 else f"{base}-{n}")
    return result


def links(page: Path) -> list[str]:
    text = INLINE_CODE.sub("", prose(page.read_text(encoding="utf-8")))
    return LINK.findall(text)


def test_the_readme_is_short_and_undated():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    assert not re.findall(r"\b\d{4}-\d{2}-\d{2}\b", text), "dates go to CHANGELOG.md or docs/validation.md"
    hashes = [w for w in re.findall(r"\b[0-9a-f]{7,40}\b", text) if re.search(r"\d", w) and re.search("[a-f]", w)]
    assert not hashes, f"commit hashes go to CHANGELOG.md or docs/validation.md: {hashes}"


def test_the_quick_start_commands_are_there():
    text = README.read_text(encoding="utf-8")
    for command in QUICK_START:
        assert command in text


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_leads_somewhere(page: Path):
    broken = []
    for target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto: ...
            continue
        path_part, _, anchor = target.partition("#")
        dest = (page.parent / path_part).resolve() if path_part else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not broken, f"{page.relative_to(ROOT)}: {broken}"


def cmpio_commands_in_blocks(text: str) -> list[list[str]]:
    """Every `cmpio ...` command of the shell blocks, as argument lists (after `cmpio`)."""
    commands = []
    for block in code_blocks(text):
        for line in block.splitlines():
            line = line.split(" #", 1)[0].strip()
            for part in re.split(r"&&|\|\||;|\|", line):
                if part.strip().startswith("cmpio "):
                    commands.append(shlex.split(part)[1:])
    return commands


def parse(args: list[str]) -> None:
    """Parse `cmpio ARGS` as click would, without running the command: options, choices, ranges, arguments."""
    while args and args[0] in ("--debug",):
        args = args[1:]
    assert args, "cmpio without a command"
    if args[0] in ("-h", "--help", "--version"):
        return
    name, rest = args[0], args[1:]
    assert name in cli.commands, f"cmpio {name}: no such command"
    command = cli.commands[name]
    parent = click.Context(cli, info_name="cmpio", **cli.context_settings)
    try:
        command.make_context(name, list(rest), parent=parent)
    except click.UsageError as err:  # BadParameter, NoSuchOption, MissingParameter ...
        raise AssertionError(f"cmpio {shlex.join(args)}: {err.format_message()}") from None


def test_every_command_of_the_readme_parses():
    commands = cmpio_commands_in_blocks(README.read_text(encoding="utf-8"))
    assert len(commands) >= 6
    for args in commands:
        parse(args)


@pytest.mark.parametrize("page", sorted((ROOT / "docs").rglob("*.md")), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_command_of_the_docs_parses(page: Path):
    for args in cmpio_commands_in_blocks(page.read_text(encoding="utf-8")):
        parse(args)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_option_the_text_names_exists(page: Path):
    """Inline `cmpio SUBCOMMAND ... --option` in the text: the command and its options exist."""
    text = prose(page.read_text(encoding="utf-8"))
    for code in re.findall(r"`(cmpio [^`]+)`", text):
        words = code.split()[1:]
        while words and words[0] == "--debug":
            words = words[1:]
        if not words or words[0].isupper() or words[0].startswith("<"):  # `cmpio COMMAND ...`
            continue
        assert words[0] in cli.commands, code
        command = cli.commands[words[0]]
        known = {opt for p in command.params for opt in (*p.opts, *p.secondary_opts)} | {"-h", "--help"}
        for w in words[1:]:
            if w.startswith("-"):
                assert w.split("=")[0] in known, f"{code}: {w} is not an option of cmpio {words[0]}"


def test_the_scenarios_the_readme_names_exist():
    text = README.read_text(encoding="utf-8")
    named = set(re.findall(r"scenarios/[\w./-]+\.(?:toml|tif)", text))
    assert "scenarios/minimal.toml" in named
    missing = sorted(n for n in named if not (ROOT / n).is_file())
    assert not missing


def test_the_minimal_scenario_loads_and_is_small():
    from planner.world.scenario import load_scenario

    path = ROOT / "scenarios" / "minimal.toml"
    assert len(path.read_text(encoding="utf-8").splitlines()) <= 60
    scenario = load_scenario(path)
    assert len(scenario.uavs) == 2


def test_the_command_reference_is_the_generated_one():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_commands_md", ROOT / "docs" / "make_commands_md.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.PAGE.read_text(encoding="utf-8") == module.page(), "run: python docs/make_commands_md.py"


def test_the_scenario_key_reference_is_the_generated_one():
    from planner.world.scenario_keys import BEGIN, END, reference_table

    text = (ROOT / "docs" / "reference" / "scenario-keys.md").read_text(encoding="utf-8")
    inside = text[text.index(BEGIN) + len(BEGIN) : text.index(END)].strip()
    assert inside == reference_table(), (
        "run: python -m planner.world.scenario_keys --write docs/reference/scenario-keys.md"
    )


def test_nothing_points_outside_the_product():
    """The product never refers to a neighbouring checkout or a shared folder of the machine it was made on."""
    needles = ("../" + "shared", "/work/" + "shared")
    suffixes = {".md", ".py", ".toml", ".sh", ".cfg", ".txt", ".json"}
    skip = {".git", ".venv", ".venv-ci", "runs", "__pycache__", "cmpio.egg-info"}
    found = []
    for path in ROOT.rglob("*"):
        if any(part in skip for part in path.relative_to(ROOT).parts) or not path.is_file():
            continue
        if path.suffix not in suffixes or path.stat().st_size > 2_000_000:
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        found += [f"{path.relative_to(ROOT)}: {n}" for n in needles if n in text]
    assert not found
