"""The runtime install (`pip install -e .`, the README's first command) is enough to plan,
export, upload and validate: every third-party module the packages import comes with a
runtime dependency, and an optional extra's only inside the function that needs it. The
test extras are never imported by the packages."""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import re
import sys
import tomllib
from pathlib import Path

from helpers import ROOT

PACKAGES = ("mission_planner", "flightsim")


def _name(requirement: str) -> str:
    return re.split(r"[ <>=!~;\[]", requirement.strip(), maxsplit=1)[0].lower().replace("_", "-")


def _requires(distribution: str, seen: set[str]) -> set[str]:
    """`distribution` and everything it needs (its unconditional requirements), installed."""
    if distribution in seen:
        return seen
    seen.add(distribution)
    try:
        requirements = metadata.requires(distribution) or []
    except metadata.PackageNotFoundError:
        return seen
    for requirement in requirements:
        if "extra ==" not in requirement:
            _requires(_name(requirement), seen)
    return seen


def _imports() -> dict[str, list[tuple[Path, bool]]]:
    """Every top-level module the packages import: where, and whether at module level."""
    found: dict[str, list[tuple[Path, bool]]] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text())
            top = {id(node) for node in tree.body}
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    found.setdefault(name.split(".")[0], []).append((path, id(node) in top))
    return found


def test_the_packages_import_only_the_runtime_dependencies_and_extras_lazily() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    runtime: set[str] = set()
    for requirement in project["dependencies"]:
        _requires(_name(requirement), runtime)
    extras = {
        extra: {_name(r) for r in requirements}
        for extra, requirements in project["optional-dependencies"].items()
    }
    tests = extras.pop("test")
    optional = set().union(*extras.values()) - runtime
    test_only = tests - runtime - optional
    owners = metadata.packages_distributions()
    wrong = []
    for module, places in _imports().items():
        if module in sys.stdlib_module_names or module in PACKAGES:
            continue
        distributions = {d.lower().replace("_", "-") for d in owners.get(module, [module])}
        where = ", ".join(f"{p.relative_to(ROOT)}" for p, _ in places[:2])
        if distributions & test_only:
            wrong.append(f"{module} (a test extra) imported by {where}")
        elif distributions & runtime:
            continue
        elif distributions & optional:
            eager = [p for p, top in places if top]
            if eager:
                wrong.append(f"{module} (an optional extra) imported at module level by {eager[0]}")
        else:
            wrong.append(f"{module} comes with no runtime dependency, imported by {where}")
    assert wrong == []


def test_the_readme_sets_up_the_main_job_with_the_runtime_alone() -> None:
    first = next(
        line.strip()
        for line in (ROOT / "README.md").read_text().splitlines()
        if line.startswith("    python3 -m venv")
    )
    assert "pip install -e . &&" in first and "[test]" not in first
