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
ZONES_HOME = {"latitude_deg": 46.55, "longitude_deg": 7.55, "altitude_m": 500.0}


def paper_data() -> dict[str, Any]:
    return copy.deepcopy(yaml.safe_load((MISSIONS / "paper.yaml").read_text()))


def run_cli(
    *argv: str, timeout_s: float = 300, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """`uavplan ARGV` in a process of its own, from the repository's root."""
    return subprocess.run(
        [sys.executable, "-m", "mission_planner", *argv],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=timeout_s,
        env=env,
    )


def zones_field(name: str, **over: Any) -> dict[str, Any]:
    """The zone tests' field (tests/test_zones.py, test_zones_flight.py): home in the
    Bernese Oberland, east then north-east to the goal over one synthetic peak, no
    take-off; `over` replaces top-level sections."""
    data: dict[str, Any] = {
        "name": name,
        "frame": {"home": dict(ZONES_HOME)},
        "start": [0.0, 0.0, 900.0],
        "goal": [4000.0, 4000.0, 900.0],
        "terrain": {"peaks": [{"center": [2000, -3000], "height": 300, "spread": [800, 800]}]},
        "vehicle": {
            "cruise_speed_m_s": 45,
            "max_bank_deg": 30,
            "max_turn_deg": 60,
            "max_climb_deg": 4,
            "max_dive_deg": 6,
            "min_agl_m": 100,
            "max_altitude_m": 2000,
            "threat_margin_m": 100,
        },
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {"waypoints": 6, "population": 40, "generations": 150, "lateral_range": 2500},
        "mission": {"takeoff": {"enabled": False}},
    }
    data.update(over)
    return data


def run_cli_forked(
    *argv: str, timeout_s: float = 120, before: Any = None
) -> tuple[int | None, str, str]:
    """`uavplan ARGV` in a child process forked from this one: its own process (a hang
    is killed at `timeout_s` and reported as None), without the seconds of start-up a
    fresh interpreter spends importing numba and scipy. `before()` runs in the child
    first (to drop privileges, say). (exit code or None, stdout, stderr)."""
    import os
    import selectors
    import signal
    import time

    from mission_planner import cli

    out_r, out_w = os.pipe()
    err_r, err_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, report the code, never return into pytest
        code = 99
        try:
            os.close(out_r)
            os.close(err_r)
            os.dup2(out_w, 1)
            os.dup2(err_w, 2)
            sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
            sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
            if before is not None:
                before()
            code = cli.main(list(argv))
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    os.close(out_w)
    os.close(err_w)
    chunks: dict[int, list[bytes]] = {out_r: [], err_r: []}
    selector = selectors.DefaultSelector()
    for fd in chunks:
        selector.register(fd, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout_s
    hung = False
    while selector.get_map():
        left = deadline - time.monotonic()
        if left <= 0:
            hung = True
            os.kill(pid, signal.SIGKILL)
            break
        for key, _ in selector.select(timeout=left):
            data = os.read(key.fd, 65536)
            if data:
                chunks[key.fd].append(data)
            else:
                selector.unregister(key.fd)
    selector.close()
    _, status = os.waitpid(pid, 0)
    for fd in chunks:
        os.close(fd)
    out, err = (b"".join(chunks[fd]).decode(errors="replace") for fd in (out_r, err_r))
    return (None if hung else os.waitstatus_to_exitcode(status)), out, err
