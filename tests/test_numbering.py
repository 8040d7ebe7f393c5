"""One numbering of threats and zones wherever a person reads one: the threat drawn as T4
in the figures is T4 in the checks, the messages, the verdict and the KML; a place in the
scenario file keeps its list index (`threats[3]`)."""

from __future__ import annotations

from mission_planner.path.ending import failsafe_summary
from mission_planner.path.flyable import CheckEntry, CheckReport
from mission_planner.world.scenario import subject_name, threat_name, zone_name


def _entry(quantity: str, index: int, *, kind: str = "path") -> CheckEntry:
    return CheckEntry(
        kind=kind, index=7, quantity=quantity, value=-5.0, limit=0.0, unit="m",  # type: ignore[arg-type]
        passed=False, threat=index, severity="check" if kind == "path" else "note",
    )  # fmt: skip


def test_the_file_s_fourth_threat_is_t4_and_its_first_zone_z1() -> None:
    assert [threat_name(k) for k in range(4)] == ["T1", "T2", "T3", "T4"]
    assert zone_name(0) == "Z1"
    assert subject_name("fence_rtl_zone_clearance", 2) == "Z3"
    assert subject_name("threat_clearance", 2) == "T3"


def test_the_check_table_and_the_failsafe_note_name_threats_as_the_figures_do() -> None:
    table = CheckReport(entries=(_entry("threat_clearance", 3),)).table()
    assert "threat_clearance T4" in table and "[3]" not in table
    notes = CheckReport(
        entries=(
            _entry("fence_rtl_threat_clearance", 3, kind="failsafe"),
            _entry("fence_rtl_zone_clearance", 0, kind="failsafe"),
        )
    )
    summary = failsafe_summary(notes)
    assert "crosses threat(s) T4" in summary and "crosses zone(s) Z1" in summary
