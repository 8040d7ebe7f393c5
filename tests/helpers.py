"""Shared test helpers: paths to the bundled scenarios and the paper scenario as data."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
DATA = Path(__file__).resolve().parent / "data"
BUNDLED = sorted(MISSIONS.glob("*.yaml"))


def paper_data() -> dict[str, Any]:
    return copy.deepcopy(yaml.safe_load((MISSIONS / "paper.yaml").read_text()))
