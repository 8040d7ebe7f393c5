"""One error hierarchy (#26): every exception class of uavplan is of exactly one of the four
kinds, one CLI table gives each kind its exit code, and the real CLI ends with that code for
a bad input of each kind (docs/limits.md)."""

from __future__ import annotations

import ast
import importlib
import pkgutil
import resource
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
import yaml

from mission_planner import cli
from mission_planner.cli import BUG_EXIT_CODE, EXIT_CODES, exit_code, main
from mission_planner.errors import (
    ExecutionError,
    FlightError,
    InputError,
    LinkError,
    UavplanError,
)
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import write_mission
from mission_planner.world.scenario_file import load_scenario
from mission_planner.world.zones import read_zones

from handmade import paper_zigzag_m
from helpers import MISSIONS, ROOT, paper_data
from peers import free_udp_port

KINDS = (InputError, LinkError, FlightError, ExecutionError)
PACKAGES = ("mission_planner", "flightsim")
# Not errors: SIGTERM raised where the process is, a BaseException like KeyboardInterrupt
# (exit 143, docs/limits.md).
SIGNALS = {cli.Terminated}
SCRIPTS = {"mission_planner.__main__", "mission_planner.cli.reference"}  # importing runs them


def _modules() -> Iterator[ModuleType]:
    for package in PACKAGES:
        root = importlib.import_module(package)
        yield root
        for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
            if info.name not in SCRIPTS:
                yield importlib.import_module(info.name)


def _exception_classes() -> list[type[BaseException]]:
    return [
        value
        for module in _modules()
        for value in vars(module).values()
        if isinstance(value, type)
        and issubclass(value, BaseException)
        and value.__module__ == module.__name__
    ]


def _private(cls: type) -> bool:
    return cls.__name__.startswith("_")


def test_every_exception_class_is_of_exactly_one_kind() -> None:
    classes = _exception_classes()
    names = {cls.__qualname__ for cls in classes}
    # The walk reaches every corner: a vacuous list would pass anything.
    assert {"TrimError", "TasksFailed", "TransferError", "ScenarioError", "NotFinite"} <= names
    stray = [
        f"{cls.__module__}.{cls.__qualname__}: {[k.__name__ for k in KINDS if issubclass(cls, k)]}"
        for cls in classes
        if cls is not UavplanError
        and cls not in SIGNALS
        and not _private(cls)
        and sum(issubclass(cls, kind) for kind in KINDS) != 1
    ]
    assert stray == []


def _raises_a_kind(tree: ast.Module, name: str, module: ModuleType) -> bool:
    """Whether `tree` has an `except` naming `name` whose body raises an error of a kind."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ExceptHandler) and node.type is not None:
            caught = node.type.elts if isinstance(node.type, ast.Tuple) else [node.type]
            if any(isinstance(c, ast.Name) and c.id == name for c in caught):
                raised = [
                    getattr(module, n.exc.func.id, None)
                    for n in node.body
                    if isinstance(n, ast.Raise)
                    and isinstance(n.exc, ast.Call)
                    and isinstance(n.exc.func, ast.Name)
                ]
                return any(isinstance(r, type) and issubclass(r, KINDS) for r in raised)
    return False


def test_a_private_exception_never_leaves_its_module() -> None:
    # A private class (`_KmlRefused`: raised inside expat's handlers, where the parser's
    # position is not known) is a signal inside one module, not an error of the tool. The
    # test knows it never escapes from the source: no other module names it, so nothing
    # else could catch it, and its own module catches it and raises a kind in its place.
    sources = {
        path: path.read_text() for package in PACKAGES for path in (ROOT / package).rglob("*.py")
    }
    private = [cls for cls in _exception_classes() if _private(cls)]
    assert [cls.__name__ for cls in private] == ["_KmlRefused"]
    for cls in private:
        home = ROOT / Path(*cls.__module__.split(".")).with_suffix(".py")
        assert [p for p, text in sources.items() if cls.__name__ in text] == [home]
        module = sys.modules[cls.__module__]
        assert _raises_a_kind(ast.parse(sources[home]), cls.__name__, module), cls
    # Nor is the base raised itself: every error says which kind it is.
    assert not [p for p, text in sources.items() if "raise UavplanError(" in text]


def test_a_private_exception_reaches_the_user_as_its_kind(tmp_path: Path) -> None:
    kml = tmp_path / "zones.kml"
    kml.write_text('<?xml version="1.0"?>\n<!DOCTYPE kml [<!ENTITY a "b">]>\n<kml/>\n')
    with pytest.raises(InputError, match=r"zones.kml: line 2, column \d+: a DOCTYPE declaration"):
        read_zones(kml)


def test_the_cli_table_maps_each_kind_to_its_code() -> None:
    assert {InputError: 2, LinkError: 1, FlightError: 1, ExecutionError: 1} == EXIT_CODES
    assert BUG_EXIT_CODE == 3
    for kind, code in EXIT_CODES.items():
        assert exit_code(kind("x")) == code
    # The base is no kind: raising it would be our bug, as any other exception is.
    assert exit_code(UavplanError("x")) == exit_code(ValueError("x")) == 3
    assert not any(hasattr(cls, "exit_code") for cls in _exception_classes())


def test_the_doors_refuse_a_bad_value_as_its_kind_naming_it() -> None:
    from flightsim.fly import LocalProjection
    from flightsim.montecarlo import run_monte_carlo
    from mission_planner.geo import GeoFrame
    from mission_planner.mission.formats.param_file import NotFinite, format_param_file
    from mission_planner.path.fillet import fillet_path
    from mission_planner.planning.cost import Problem
    from mission_planner.planning.optimize.de import DifferentialEvolution
    from mission_planner.study.experiments import Budget, run_one

    scenario = load_scenario(MISSIONS / "paper.yaml")
    problem = Problem.from_scenario(scenario)
    mission = build_mission_from(scenario, paper_zigzag_m(scenario))
    legs = [[0, 0, 100], [500, 0, 100], [500, 500, 100]]
    home = GeoFrame(latitude_deg=46.5, longitude_deg=7.5)
    rng = np.random.default_rng(1)
    doors = [  # (the call, its kind, the field it names)
        (lambda: fillet_path(legs, turn_radius_m=50, spacing_m=0), InputError, "spacing_m"),
        (lambda: fillet_path(legs, turn_radius_m=-1), InputError, "turn_radius_m"),
        (lambda: fillet_path([[0, 0, 0]], turn_radius_m=50), InputError, "waypoints_enu_m"),
        (lambda: run_monte_carlo(mission, scenario, scenario.simulation, 0), InputError, "flights"),
        (
            lambda: DifferentialEvolution(problem, rng=rng, population=3),
            InputError,
            "population",
        ),
        (lambda: run_one(problem, "simplex", 1, Budget(generations=1)), InputError, "algorithm"),
        (lambda: format_param_file({"A": float("nan")}), InputError, "A"),
        # 1,000 km about home: the flight's cubic projection is metres off, not centimetres.
        (lambda: LocalProjection(home, _xy(-1e6), _xy(1e6)), FlightError, None),
    ]
    for call, kind, field in doors:
        with pytest.raises(kind) as refused:
            call()
        assert refused.value.field == field and refused.value.problem, refused.value
    assert issubclass(NotFinite, InputError)


def _xy(value: float) -> np.ndarray:
    return np.array([value, value])


def _one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and "internal error" not in err, err
    return lines[0]


def test_bad_input_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "bad.yaml"
    data = paper_data()
    data["vehicle"]["cruise_speed_m_s"] = "fast"
    scenario.write_text(yaml.safe_dump(data))
    assert main(["plan", str(scenario), "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert f"{scenario}: vehicle.cruise_speed_m_s" in line


@pytest.mark.slow
def test_a_link_with_no_vehicle_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    url = f"udpin:127.0.0.1:{free_udp_port()}"  # nobody sends there
    argv = ["download", "--connect", url, "--timeout", "0.1", "--out", str(tmp_path / "x.plan")]
    assert main(argv) == 1
    assert "no heartbeat from a vehicle" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "x.plan").exists()


def _slow_paper(tmp_path: Path) -> tuple[Path, Path]:
    """A scenario flown legs-only at 40 m/s (a short flight, test_monte_carlo) and its mission."""
    data = paper_data()
    data["simulation"]["guidance"] = "fillet"
    data["vehicle"].update(cruise_speed_m_s=40, max_dive_deg=5)  # what the c172p holds at 40
    scenario = tmp_path / "paper.yaml"
    scenario.write_text(yaml.safe_dump(data))
    loaded = load_scenario(scenario)
    mission = tmp_path / "mission.plan"
    write_mission(build_mission_from(loaded, paper_zigzag_m(loaded)), mission)
    return scenario, mission


@pytest.mark.slow
def test_a_flight_that_cannot_be_flown_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    scenario, mission = _slow_paper(tmp_path)
    # A wind across the first leg as strong as the airspeed: JSBSim has no trim to start from.
    argv = ["validate", str(mission), "--scenario", str(scenario), "--quiet"]
    argv += ["--wind-speed", "40", "--wind-from", "90", "--out", str(tmp_path / "out")]
    assert main(argv) == 1
    assert "wind is too strong for" in _one_error_line(capsys.readouterr().err)
    assert not (tmp_path / "out" / "validation.json").exists()


def _files_of_at_most(limit: int) -> None:
    """In the child: a write beyond `limit` bytes fails with EFBIG, as on a full disk."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # else the kernel kills the writer
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))


@pytest.mark.slow
def test_a_write_the_file_system_fails_exits_1(tmp_path: Path) -> None:
    scenario, mission = _slow_paper(tmp_path)
    out = tmp_path / "out"
    argv = ["validate", str(mission), "--scenario", str(scenario), "--quiet", "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-m", "mission_planner", *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        preexec_fn=lambda: _files_of_at_most(4096),  # flight.csv is larger
        check=False,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr
    assert "cannot write: File too large (nothing was replaced" in done.stderr.splitlines()[-1]
    assert not out.exists() or not any(out.iterdir())
