"""The documentation that is generated from the code is up to date."""

from __future__ import annotations

import re

from mission_planner.cli import command_reference

from helpers import ROOT


def test_command_reference_is_current() -> None:
    documented = (ROOT / "docs" / "commands.md").read_text()
    assert documented == command_reference(), (
        "docs/commands.md is stale: python -m mission_planner.cli.reference > docs/commands.md"
    )


def test_readme_opens_with_the_two_commands() -> None:
    readme = (ROOT / "README.md").read_text()
    lines = readme.splitlines()
    commands = [line.strip() for line in lines if line.startswith("    python3 -m venv")]
    assert commands[0].endswith("uavplan run missions/paper.yaml --out out/paper")
    setup = 'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && '
    assert commands[1].startswith(setup) and commands[1].endswith("python -m pytest")
    ci = (ROOT / ".ci" / "run").read_text()
    # CI runs exactly the README's test command, after its own setup.
    assert ci.rstrip().splitlines()[-1] == commands[1].removeprefix(setup)


def _slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading: lower case, punctuation but `-` and `_`
    dropped, each space a hyphen."""
    text = heading.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(markdown: str) -> set[str]:
    found: set[str] = set()
    fenced = False
    for line in markdown.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and line.startswith("#"):
            slug = _slug(line.lstrip("#"))
            n = 0
            while (f"{slug}-{n}" if n else slug) in found:
                n += 1
            found.add(f"{slug}-{n}" if n else slug)
    return found


LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_every_link_in_the_docs_points_at_a_file_and_heading_that_exist() -> None:
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        text = page.read_text()
        for target in LINK.findall(text):
            if re.match(r"[a-z]+:", target):  # https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            file = (page.parent / path).resolve() if path else page
            if not file.exists():
                broken.append(f"{page.name}: {target} (no such file)")
            elif anchor and file.suffix == ".md" and anchor not in _anchors(file.read_text()):
                broken.append(f"{page.name}: {target} (no such heading)")
    assert broken == []
