"""How a profile's parameter table is written: one parameter a mission relies on, under
the names a firmware has given it (newest first) and the scale of each."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Rule = Literal["at_least", "at_most", "at_most_positive", "equal", "has_bits"]


@dataclass(frozen=True, kw_only=True)
class ParamKind:
    """One parameter a mission relies on, as a firmware names it."""

    key: str
    names: tuple[str, ...]  # newest first
    scales: tuple[float, ...]  # the value under names[i] is value * scales[i]
    rule: Rule
    why: str


def kinds(*of: ParamKind) -> dict[str, ParamKind]:
    """A parameter table, by key."""
    return {kind.key: kind for kind in of}


# Why both firmwares need the airspeed limits.
SPEED_WHY = "the mission's DO_CHANGE_SPEED (equivalent airspeed) is ignored outside the limits"
