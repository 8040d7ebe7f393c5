"""The library's face: the documented API runs, and the layout tells the road's truth."""

from __future__ import annotations

import ast
import importlib
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import mission_planner as mp

from helpers import ROOT
from peers import free_udp_port, sitl_process

PACKAGE = ROOT / "mission_planner"
STAGES = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())


def test_version_comes_from_the_package_metadata() -> None:
    from importlib.metadata import version

    assert mp.__version__ == version("uavplan")
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "--version"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert (proc.returncode, proc.stdout.strip()) == (0, f"uavplan {mp.__version__}")


def test_every_documented_name_resolves_and_unknown_ones_do_not() -> None:
    for name in mp.__all__:
        assert getattr(mp, name) is not None, name
    assert set(mp.__all__) <= set(dir(mp))
    with pytest.raises(AttributeError, match="no attribute 'plann'"):
        mp.plann  # noqa: B018


@pytest.mark.parametrize("stage", [s for s in STAGES if s != "cli"])
def test_each_stage_package_exports_its_doors(stage: str) -> None:
    package = importlib.import_module(f"mission_planner.{stage}")
    assert package.__all__, stage
    for name in package.__all__:
        assert getattr(package, name) is not None, f"{stage}.{name}"


def _layered_modules() -> set[str]:
    """The modules of mission_planner the import contract gives a layer (pyproject.toml's
    `layers` contract, run by lint-imports; docs/architecture.md)."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    (contract,) = [c for c in config["tool"]["importlinter"]["contracts"] if c["id"] == "layers"]
    names = {n.strip().strip("()") for layer in contract["layers"] for n in re.split("[|:]", layer)}
    return {n.removeprefix("mission_planner.") for n in names if n.startswith("mission_planner.")}


def test_every_module_beside_the_stage_packages_has_its_layer() -> None:
    """A new module or stage is placed in the layers before it lands, so the contract
    checks what it imports (a module no layer names is checked by nothing)."""
    present = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__"} | set(STAGES)
    layered = _layered_modules()
    assert present <= layered, present - layered
    assert {"world", "planning", "path", "mission", "link", "study", "cli"} <= present


def _module_level_imports(path: Path) -> set[str]:
    """Modules a file imports when it is imported (not inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If):  # `if TYPE_CHECKING:` imports nothing at run time
            continue
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_mission_planner_never_imports_flightsim_at_module_level() -> None:
    offenders = [
        str(path.relative_to(ROOT))
        for path in PACKAGE.rglob("*.py")
        if any(n.split(".")[0] == "flightsim" for n in _module_level_imports(path))
    ]
    assert offenders == []


def test_importing_the_package_and_its_stages_loads_neither_jsbsim_nor_numba() -> None:
    code = (
        "import sys, mission_planner, mission_planner.world.scenario, "
        "mission_planner.mission.formats, mission_planner.link, mission_planner.cli; "
        "print(sorted(m for m in ('flightsim', 'jsbsim', 'numba') if m in sys.modules))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert proc.stdout.strip() == "[]"


def _api_example() -> str:
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1, "docs/api.md holds one Python example"
    return blocks[0]


@pytest.mark.slow
def test_the_docs_api_example_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    port = free_udp_port()
    (tmp_path / "missions").symlink_to(ROOT / "missions")
    (tmp_path / "out").mkdir()
    previous = Path.cwd()
    with sitl_process(ROOT / "missions" / "paper.yaml", f"udpout:127.0.0.1:{port}"):
        os.chdir(tmp_path)
        try:
            example = compile(_api_example(), "docs/api.md", "exec")
            exec(example, {"CONNECT": f"udpin:127.0.0.1:{port}"})
        finally:
            os.chdir(previous)
    out = capsys.readouterr().out
    assert re.search(r"cross-track p95 \d+\.\d m, passed True", out), out
    assert "verified" in out, out
    assert (tmp_path / "out" / "mission.plan").is_file()
