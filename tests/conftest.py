"""How the suite is shared among pytest-xdist's workers (the README's test command runs
`-n auto --dist loadgroup`, from pyproject.toml).

- A test that uses a module-scoped fixture (a flight flown once for the whole file, say)
  runs on the worker that runs the rest of its file, so that the fixture is computed once.
- Every other test goes to whichever worker is free. Many of the MAVLink and SITL tests
  mostly wait for a peer or a lossy link, so one worker more than the machine has cores
  keeps the cores busy while they wait.
- The files with the most tests marked slow are handed out first, so that their long
  tests do not start last and leave the other workers idle at the end. A file's tests
  stay together, in their order (a single process sets up each module's fixtures once).
"""

from __future__ import annotations

import os

import pytest

SHARED_SCOPES = ("module", "package", "class")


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
    slow: dict[str, int] = {}
    for item in items:
        slow[str(item.path)] = slow.get(str(item.path), 0) + bool(item.get_closest_marker("slow"))
    items.sort(key=lambda item: -slow[str(item.path)])  # stable: a file stays in order
    for item in items:
        if _shares_a_fixture(item) and not item.get_closest_marker("xdist_group"):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else ""))
