"""How the suite is shared among pytest-xdist's workers (the README's test command runs
`-n auto --dist loadgroup`, from pyproject.toml).

- A test that uses a module-scoped fixture (a flight flown once for the whole file, say)
  runs on the worker that runs the rest of its file, so that the fixture is computed once.
- Every other test goes to whichever worker is free. Many of the MAVLink and SITL tests
  mostly wait for a peer or a lossy link, so one worker more than the machine has cores
  keeps the cores busy while they wait.
- A flight several files read (`paper_run`) is a session fixture, flown once: every test
  of those files runs on one worker.
- The files with the most tests marked slow are handed out first, so that their long
  tests do not start last and leave the other workers idle at the end. A file's tests
  stay together, in their order (a single process sets up each module's fixtures once).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SHARED_SCOPES = ("module", "package", "class")
SHARED_RUNS = ("paper_run",)  # the session fixtures below: their files share one worker
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """`uavplan run` on the bundled paper mission, in a process of its own: plan, check,
    export, fly, score and report. (The output directory, what it printed.) Read it;
    copy it before changing anything."""
    out = tmp_path_factory.mktemp("paper")
    done = subprocess.run(
        [sys.executable, "-m", "mission_planner", "run", "missions/paper.yaml", "--out",
         str(out), "--quiet"],
        capture_output=True, text=True, timeout=900, check=False, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return out, done.stdout


def pytest_xdist_auto_num_workers(config: pytest.Config) -> int:
    """`-n auto`: the cores this process may use, plus one for the waiting tests."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return cores + 1


def _shares_a_fixture(item: pytest.Item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(d.scope in SHARED_SCOPES for defs in info.name2fixturedefs.values() for d in defs)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    runs = {
        str(item.path): name
        for item in items
        for name in SHARED_RUNS
        if name in getattr(item, "fixturenames", ())
    }
    slow: dict[str, int] = {}
    for item in items:
        slow[str(item.path)] = slow.get(str(item.path), 0) + bool(item.get_closest_marker("slow"))
    items.sort(key=lambda item: -slow[str(item.path)])  # stable: a file stays in order
    for item in items:
        if item.get_closest_marker("xdist_group"):
            continue
        if str(item.path) in runs:
            item.add_marker(pytest.mark.xdist_group(runs[str(item.path)]))
        elif _shares_a_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else ""))
