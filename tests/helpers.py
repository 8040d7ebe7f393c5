"""Shared test helpers: paths to the bundled scenarios and the paper scenario as data."""

from __future__ import annotations

import copy
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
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


def run_cli_child(*argv: str, timeout_s: float = 120) -> subprocess.CompletedProcess[str]:
    """`run_cli_forked` with `run_cli`'s result: for the tests of what the CLI says and
    exits with, where a fresh interpreter's start is not what is tested."""
    code, out, err = run_cli_forked(*argv, timeout_s=timeout_s)
    assert code is not None, f"uavplan {' '.join(argv)} still running after {timeout_s} s"
    return subprocess.CompletedProcess(["uavplan", *argv], code, out, err)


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
            try:
                code = cli.main(list(argv))
            except SystemExit as exited:  # argparse's refusals, as the interpreter exits
                code = exited.code if isinstance(exited.code, int) else int(bool(exited.code))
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


# ---------------------------------------------------------------- isolated CLI runs (fuzz)


@dataclass
class Isolated:
    """One `uavplan ARGV` run in a forked child: its exit (None when it was killed at
    its deadline), its stderr, and what escaped `cli.main` if anything did."""

    argv: list[str]
    code: int | None
    stderr: str
    seconds: float
    escaped: str = ""

    @property
    def hang(self) -> bool:
        return self.code is None


def address_space_cap(extra_bytes: int = 4 * 1024**3) -> int:
    """RLIMIT_AS for a forked child: what this interpreter maps now plus `extra_bytes`, so
    an allocation of more (8 GB for a corrupt size) fails in the child, not the machine."""
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024 + extra_bytes
    return extra_bytes


def preload() -> None:
    """Import every module of uavplan here, once, so that forked children inherit them
    instead of importing them again (seconds each on a busy machine)."""
    import importlib
    import pkgutil

    for package in ("mission_planner", "flightsim"):
        root = importlib.import_module(package)
        for module in pkgutil.walk_packages(root.__path__, f"{package}."):
            if module.name.endswith(("__main__", "cli.reference")):  # scripts, run on import
                continue
            try:
                importlib.import_module(module.name)
            except Exception:  # an optional extra (dask): the child imports it if needed
                continue


def run_isolated_many(
    jobs: list[tuple[list[str], Path]],
    *,
    timeout_s: float = 60,
    parallel: int = 2,
    memory_bytes: int | None = None,
) -> list[Isolated]:
    """`cli.main(argv)` for each (argv, cwd) in a forked child of this interpreter (the
    imports are done once, a case costs what it computes), at most `parallel` at once;
    each child has its address space capped (`address_space_cap`), stdin and stdout on
    /dev/null, and is killed at `timeout_s`. The results in the order of `jobs`."""
    preload()
    cap = memory_bytes if memory_bytes is not None else address_space_cap()
    results: list[Isolated | None] = [None] * len(jobs)
    running: dict[int, tuple[int, float, Path]] = {}  # pid: (job index, start, stderr file)
    todo = list(range(len(jobs)))
    scratch = Path(tempfile.mkdtemp(prefix="uavplan-fuzz-"))
    try:
        while todo or running:
            while todo and len(running) < parallel:
                index = todo.pop(0)
                argv, cwd = jobs[index]
                err = scratch / f"{index}.err"
                pid = _fork_cli(argv, cwd, err, cap)
                running[pid] = (index, time.monotonic(), err)
            time.sleep(0.02)
            for pid, (index, started, err) in list(running.items()):
                done, status = os.waitpid(pid, os.WNOHANG)
                elapsed = time.monotonic() - started
                if done == 0 and elapsed < timeout_s:
                    continue
                if done == 0:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    code: int | None = None
                elif os.WIFSIGNALED(status):
                    code = -os.WTERMSIG(status)
                else:
                    code = os.WEXITSTATUS(status)
                text = err.read_text(errors="replace") if err.exists() else ""
                escaped = ""
                if code == 99:  # something left main itself: _fork_cli marked it
                    escaped = text
                results[index] = Isolated(jobs[index][0], code, text, elapsed, escaped)
                del running[pid]
    finally:
        for pid in running:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        shutil.rmtree(scratch, ignore_errors=True)
    return [r for r in results if r is not None]


def _fork_cli(argv: list[str], cwd: Path, err: Path, cap: int) -> int:
    pid = os.fork()
    if pid:
        return pid
    code = 99
    try:
        null = os.open(os.devnull, os.O_RDWR)
        os.dup2(null, 0)
        os.dup2(null, 1)
        fd = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 2)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 - the child's whole life
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
        os.chdir(cwd)
        from mission_planner import cli

        try:
            code = int(cli.main(argv))
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
    except BaseException:
        traceback.print_exc()
        code = 99
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
