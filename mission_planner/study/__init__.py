"""Studies: comparisons of planners over many seeds with their statistics and figures, and
the self-contained report.html of a run."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mission_planner.lazy import lazy_exports

_NAMES: dict[str, str] = {
    "compare": "mission_planner.study.experiments",
    "Comparison": "mission_planner.study.experiments",
    "RunResult": "mission_planner.study.experiments",
    "comparison_table": "mission_planner.study.experiments",
    "write_figures": "mission_planner.study.figures",
    "write_report": "mission_planner.study.report",
}
__all__ = sorted(_NAMES)
__getattr__, __dir__ = lazy_exports(__name__, _NAMES)

if TYPE_CHECKING:
    from mission_planner.study.experiments import (
        Comparison,
        RunResult,
        compare,
        comparison_table,
    )
    from mission_planner.study.figures import write_figures
    from mission_planner.study.report import write_report
