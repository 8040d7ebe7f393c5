"""bench/generalisation.py runs end to end at a tiny size and writes its table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT


@pytest.mark.slow
def test_generalisation_bench_runs_tiny(tmp_path: Path) -> None:
    out = tmp_path / "g.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "generalisation.py"), "--families", "rings,valley",
         "--instances", "1", "--seeds", "2", "--budget-scale", "0.05", "--out", str(out)],
        capture_output=True, text=True, check=False, cwd=ROOT, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    results = json.loads(out.read_text())
    assert [r["family"] for r in results] == ["rings", "valley"]
    for r in results:
        assert set(r["algorithms"]) == {"de", "cde", "lshade", "default"}
        assert r["route_time_s"] > 0
        assert all(a["runs"] == 2 for a in r["algorithms"].values())
    table = out.with_suffix(".md").read_text()
    assert "| rings | 1 |" in table and "| valley | 1 |" in table
