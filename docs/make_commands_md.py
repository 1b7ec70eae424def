"""Write docs/reference/commands.md from the command line's own `--help` texts (click).

    python docs/make_commands_md.py            # rewrite docs/reference/commands.md
    python docs/make_commands_md.py --check    # exit 1 if it is not what the code says

tests/test_readme.py runs the check, so the page follows every change of an option.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from cmpio.cli import cli  # noqa: E402

PAGE = ROOT / "docs" / "reference" / "commands.md"
WIDTH = 100

INTRO = """# Commands

Generated from the command line's own help by `python docs/make_commands_md.py`; do not edit by hand.
`cmpio COMMAND --help` prints the same. Exit statuses: [exit codes](exit-codes.md); the files each
command writes: [output files](files.md).
"""


def help_text(command: click.Command, name: str, parent: click.Context | None) -> str:
    ctx = click.Context(command, info_name=name, parent=parent, max_content_width=WIDTH, terminal_width=WIDTH)
    return command.get_help(ctx)


def page() -> str:
    parts = [INTRO]
    root = click.Context(cli, info_name="cmpio", max_content_width=WIDTH, terminal_width=WIDTH, **cli.context_settings)
    parts.append("## `cmpio`\n\n```text\n" + cli.get_help(root) + "\n```\n")
    for name in sorted(cli.commands):
        command = cli.commands[name]
        parts.append(f"## `cmpio {name}`\n\n```text\n" + help_text(command, name, root) + "\n```\n")
    return "\n".join(parts)


def main(argv: list[str]) -> int:
    text = page()
    if argv == ["--check"]:
        if not PAGE.exists() or PAGE.read_text(encoding="utf-8") != text:
            print(f"{PAGE} is out of date: run python docs/make_commands_md.py", file=sys.stderr)
            return 1
        return 0
    if argv:
        print(__doc__, file=sys.stderr)
        return 2
    PAGE.parent.mkdir(parents=True, exist_ok=True)
    PAGE.write_text(text, encoding="utf-8")
    print(f"written: {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
