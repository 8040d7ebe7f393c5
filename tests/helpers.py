"""Shared test helpers: paths to the bundled scenarios and the paper scenario as data."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
DATA = Path(__file__).resolve().parent / "data"
BUNDLED = sorted(MISSIONS.glob("*.yaml"))


def paper_data() -> dict[str, Any]:
    return copy.deepcopy(yaml.safe_load((MISSIONS / "paper.yaml").read_text()))


def run_cli(*argv: str, timeout_s: float = 300) -> subprocess.CompletedProcess[str]:
    """`uavplan ARGV` in a process of its own, from the repository's root."""
    return subprocess.run(
        [sys.executable, "-m", "mission_planner", *argv],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=timeout_s,
    )
