"""The last line of `run`, `validate` and `batch`: `PASS`, or `FAIL: ` and why, so a person
(or a script reading the last line) knows the outcome without reading the figures above."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from mission_planner.mission.plan_file import PlanDocument

SHOWN = 3  # reasons written out on the line; the rest are counted


@dataclass(frozen=True)
class Verdict:
    reasons: tuple[str, ...] = ()  # none: passed

    @property
    def passed(self) -> bool:
        return not self.reasons

    @property
    def code(self) -> int:
        """The exit code it ends the command with: 0 passed, 1 failed."""
        return 0 if self.passed else 1

    @property
    def line(self) -> str:
        if self.passed:
            return "PASS"
        shown = "; ".join(self.reasons[:SHOWN])
        more = len(self.reasons) - SHOWN
        return f"FAIL: {shown}" + (f" (and {more} more)" if more > 0 else "")


def verdict(reasons: Sequence[str]) -> Verdict:
    return Verdict(tuple(reasons))


def not_flyable(document: PlanDocument) -> str:
    """Why a plan is not flown: infeasible, or its first failed check (and how many)."""
    if document.feasible is not True:
        return "no feasible path found (the plan violates a constraint; plan.json's violation)"
    failed = [c for c in document.checks or () if c.blocking and not c.passed]
    if not failed:
        return "the plan is not flyable"
    first = failed[0]
    more = f" and {len(failed) - 1} more failed checks" if len(failed) > 1 else ""
    return (
        f"the plan is not flyable: {first.kind} {first.index} {first.quantity} "
        f"{first.value:.4g} {first.unit} against {first.limit:.4g}{more}"
    )
