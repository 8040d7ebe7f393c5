"""The verdict line `run`, `validate` and `batch` end with (mission_planner.cli.verdict)."""

from __future__ import annotations

from pathlib import Path

from mission_planner.cli import main
from mission_planner.cli.verdict import SHOWN, not_flyable, verdict
from mission_planner.mission.plan_file import read_plan_json

from helpers import MISSIONS


def test_no_reason_is_a_pass_and_each_reason_is_said_up_to_a_count() -> None:
    assert verdict([]).line == "PASS" and verdict([]).code == 0
    one = verdict(["entered threat 2 for 3.0 s"])
    assert one.line == "FAIL: entered threat 2 for 3.0 s" and one.code == 1
    many = verdict([f"reason {i}" for i in range(SHOWN + 2)])
    assert many.line.endswith("reason 2 (and 2 more)") and "reason 3" not in many.line


def test_a_run_whose_plan_is_not_flyable_says_why_on_its_last_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    argv = ["run", str(MISSIONS / "valley.yaml"), "--generations", "2", "--population", "8"]
    assert main([*argv, "--quiet", "--out", str(tmp_path)]) == 1
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == "FAIL: " + not_flyable(read_plan_json(tmp_path / "plan.json"))
    assert last.startswith(("FAIL: no feasible path", "FAIL: the plan is not flyable: "))
