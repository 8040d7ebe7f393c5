"""The shape of the source: no function in mission_planner/ or flightsim/ longer than
MAX_FUNCTION_LINES, so each one reads as one step (STYLE.md; issue #26)."""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from helpers import ROOT

MAX_FUNCTION_LINES = 80
PACKAGES = ("mission_planner", "flightsim")


def long_functions(source: str, where: str) -> Iterator[str]:
    """Each function (method, nested function) of `source` longer than
    MAX_FUNCTION_LINES, as "where:line name (N lines)"; a function's length runs from its
    `def` line to its last line, decorators left out."""
    for node in ast.walk(ast.parse(source, filename=where)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            assert node.end_lineno is not None
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                yield f"{where}:{node.lineno} {node.name} ({length} lines)"


def test_the_measure_finds_a_long_function_and_passes_a_short_one() -> None:
    body = "".join(f"x{k} = {k}\n" for k in range(MAX_FUNCTION_LINES - 1))
    at_limit = "@decorated\ndef fits():\n" + textwrap.indent(body, "    ")
    over = "class C:\n    async def grown(self):\n" + textwrap.indent(body + "y = 0\n", " " * 8)
    nested = (
        "def outer():\n    def inner():\n"
        + textwrap.indent(body + "y = 0\n", " " * 8)
        + "    return inner\n"
    )
    assert list(long_functions(at_limit, "a.py")) == []
    assert list(long_functions(over, "b.py")) == [f"b.py:2 grown ({MAX_FUNCTION_LINES + 1} lines)"]
    assert list(long_functions(nested, "c.py")) == [
        f"c.py:1 outer ({MAX_FUNCTION_LINES + 3} lines)",
        f"c.py:2 inner ({MAX_FUNCTION_LINES + 1} lines)",
    ]


@pytest.mark.slow
def test_no_function_is_longer_than_80_lines() -> None:
    found = [
        long
        for package in PACKAGES
        for path in sorted((ROOT / package).rglob("*.py"))
        for long in long_functions(path.read_text(encoding="utf-8"), _relative(path))
    ]
    assert not found, (
        f"{len(found)} functions longer than {MAX_FUNCTION_LINES} lines (split each into "
        "named steps):\n" + "\n".join(found)
    )


def _relative(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()
