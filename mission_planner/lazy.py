"""Lazy re-exports for the packages' `__init__`: a name is imported from the module that
defines it on first use. Beneath every stage, so a stage's package can re-export its doors
without importing the top-level package (whose doors reach every stage and flightsim)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, names: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """`__getattr__` and `__dir__` for a package that re-exports `names` (name -> module
    defining it) on first use, as scientific Python's lazy loaders do: importing one stage
    does not load every other (numba, JSBSim, plotting) through its package."""
    namespace = sys.modules[package].__dict__

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *names})

    return __getattr__, __dir__
