"""How fast `uavplan` answers: the start-up of `--version`, `--help`, a command's own
`--help` and `inspect FILE`, each beside `python -c pass` timed in the same run (so the
ratio, not the machine, is the figure). Targets: `--version` and `--help` within 0.3 s,
`inspect` within 0.8 s. Medians of --repeat fresh processes, wall time.
Run: .venv/bin/python bench/cli.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLAN = ROOT / "tests" / "data" / "qgc-ardupilot-plane.plan"
CASES: dict[str, tuple[str, ...]] = {
    "python -c pass": ("-c", "pass"),
    "uavplan --version": ("-m", "mission_planner", "--version"),
    "uavplan --help": ("-m", "mission_planner", "--help"),
    "uavplan plan --help": ("-m", "mission_planner", "plan", "--help"),
    "uavplan inspect FILE": ("-m", "mission_planner", "inspect", str(PLAN)),
}
TARGETS_S = {"uavplan --version": 0.3, "uavplan --help": 0.3, "uavplan inspect FILE": 0.8}


def seconds(arguments: tuple[str, ...]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, *arguments], cwd=ROOT, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    repeat = parser.parse_args().repeat
    times = {name: [] for name in CASES}  # interleaved, so a busy moment hits every case
    for _ in range(repeat):
        for name, arguments in CASES.items():
            times[name].append(seconds(arguments))
    base = statistics.median(times["python -c pass"])
    print(f"{'command':24s} {'median s':>9s} {'x python':>9s}  target")
    for name, values in times.items():
        median = statistics.median(values)
        target = TARGETS_S.get(name)
        verdict = (
            "" if target is None else f"<= {target} s: {'met' if median <= target else 'MISSED'}"
        )
        print(f"{name:24s} {median:9.3f} {median / base:9.1f}  {verdict}")


if __name__ == "__main__":
    main()
