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

import pytest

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


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported_at_module_level() -> set[str]:
    """The package modules some package module imports at module level (`from a.b import c`
    counts for a.b and a.b.c)."""
    eager: set[str] = set()
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.parse(path.read_text()).body:
                if isinstance(node, ast.Import):
                    eager.update(a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    eager.add(node.module)
                    eager.update(f"{node.module}.{a.name}" for a in node.names)
    return eager


@pytest.mark.slow
def test_the_packages_import_only_the_runtime_dependencies_and_extras_lazily() -> None:
    """An extra is imported inside the function that needs it, or at the top of a module
    that is itself only ever imported inside functions (the compare figures' module)."""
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
    eager_modules = _imported_at_module_level()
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
            eager = [p for p, top in places if top and _module_name(p) in eager_modules]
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


def _without_matplotlib() -> None:
    """In the child: matplotlib as the runtime install has it, absent."""
    sys.modules["matplotlib"] = None  # type: ignore[assignment]  # import raises ImportError
    sys.modules.pop("mission_planner.study.figures", None)


def test_compare_without_the_figures_extra_refuses_its_figures_and_writes_its_tables(
    tmp_path: Path,
) -> None:
    from helpers import MISSIONS, run_cli_forked

    out = tmp_path / "out"
    argv = [str(MISSIONS / "paper.yaml"), "--algorithms", "de", "--seeds", "1"]
    argv += ["--generations", "5", "--workers", "1", "--quiet", "--out", str(out)]
    code, _, err = run_cli_forked("compare", *argv, before=_without_matplotlib)
    assert code == 2
    assert 'pip install "uavplan[figures]"; or pass --no-figures' in err
    assert "--no-figures" in err.splitlines()[0]
    assert not out.exists()  # refused before the first run
    code, _, err = run_cli_forked("compare", *argv, "--no-figures", before=_without_matplotlib)
    assert (code, err) == (0, "")
    assert sorted(p.name for p in out.iterdir()) == ["compare.json", "compare.md"]
