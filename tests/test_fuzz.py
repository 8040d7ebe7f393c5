"""A seeded fuzzer over every file uavplan reads, into every command that reads it: scenario
YAML into `plan`, plan.json into `check` and `export`, `.plan` and `.waypoints` into
`inspect` (and a few into `validate`, which flies). Each case must keep the exit-code
contract (docs/limits.md): 0, 1 or 2, never 3 or a traceback, no hang, and no change to
the output directory on exit 2.

Reproducible: `UAVPLAN_FUZZ_SEED=N` picks the run (the default is fixed), and a failure
names the seed, the case and the mutations, and keeps the input. `UAVPLAN_FUZZ_SCALE=K`
runs K times as many cases.
"""

from __future__ import annotations

import copy
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import pytest
import yaml

from mission_planner import cli

from helpers import MISSIONS, ROOT

SEED = int(os.environ.get("UAVPLAN_FUZZ_SEED", "16"))
SCALE = float(os.environ.get("UAVPLAN_FUZZ_SCALE", "1"))
CASE_TIMEOUT_S = 60

HOSTILE: tuple[Any, ...] = (
    math.nan, math.inf, -math.inf, 1e39, -1e39, 1e300, -1e300, 1e-320, 0, -1, 0.0, -0.0,
    10**400, -(10**400), 2**63, 2**31, 65536, 70000, 256, 91.0, -181.0, 1e9,
    True, False, None, "", "x" * 300, "1e999", "NaN", [], {}, [1e9, 0, 0], [[[[[]]]]],
    {"unknown": 1},
)  # fmt: skip
INSERTS = (b"\xff", b"\x00", b"{", b"[", b"]", b"&a ", b"*a ", b"\t", b"\n", b",", b"'", b"\\",
           b"[" * 5000, b'{"a":' * 3000, b"\xef\xbb\xbf")  # fmt: skip


@dataclass
class Case:
    kind: str
    index: int
    seed: int
    mutations: list[str]


def _walk(rng: random.Random, node: Any) -> tuple[Any, Any] | None:
    """A random (container, key) reached by a random walk from the root."""
    parent: tuple[Any, Any] | None = None
    while isinstance(node, dict | list) and node:
        key = rng.choice(list(node)) if isinstance(node, dict) else rng.randrange(len(node))
        parent = (node, key)
        if rng.random() < 0.2:
            break
        node = node[key]
    return parent


def _deep(depth: int) -> Any:
    value: Any = 1
    for _ in range(depth):
        value = [value]
    return value


def mutate_tree(rng: random.Random, data: Any, notes: list[str]) -> Any:
    data = copy.deepcopy(data)
    for _ in range(rng.randint(1, 3)):
        spot = _walk(rng, data)
        if spot is None:
            continue
        container, key = spot
        what = rng.random()
        if what < 0.6:
            value = rng.choice(HOSTILE)
            container[key] = copy.deepcopy(value)
            notes.append(f"{key!r} = {value!r:.40}")
        elif what < 0.7 and isinstance(container, dict):
            del container[key]
            notes.append(f"del {key!r}")
        elif what < 0.8:
            old = container[key]
            if isinstance(old, int | float) and not isinstance(old, bool):
                container[key] = old * rng.choice((-1, 10, 1e6, 1e-6, 1.0000001))
                notes.append(f"{key!r} scaled")
            else:
                container[key] = [old, old]
                notes.append(f"{key!r} doubled")
        elif what < 0.9:
            container[key] = _deep(rng.choice((50, 101, 150)))
            notes.append(f"{key!r} nested deep")
        elif isinstance(container, list) and container:
            container.extend(container[:1] * rng.choice((1, 100)))
            notes.append(f"{key!r} repeated")
    return data


def mutate_bytes(rng: random.Random, raw: bytes, notes: list[str]) -> bytes:
    out = bytearray(raw)
    for _ in range(rng.randint(1, 4)):
        at = rng.randrange(len(out) + 1)
        what = rng.random()
        if what < 0.3 and out:
            out[min(at, len(out) - 1)] = rng.randrange(256)
            notes.append(f"byte {at} flipped")
        elif what < 0.5:
            del out[at:]
            notes.append(f"truncated at {at}")
            break
        elif what < 0.8:
            out[at:at] = rng.choice(INSERTS)
            notes.append(f"inserted at {at}")
        else:
            end = min(len(out), at + rng.randrange(1, 200))
            out[at:at] = out[at:end] * rng.choice((1, 2, 50))
            notes.append(f"duplicated {at}..{end}")
    return bytes(out)


def text_of(kind: str, data: Any) -> bytes:
    if kind == "scenario":
        return yaml.safe_dump(data, sort_keys=False).encode()
    if kind == "waypoints":
        return data.encode()
    return json.dumps(data).encode()  # NaN and Infinity as JSON must not hold them


def snapshot(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


class Hang(Exception):
    pass


@contextmanager
def deadline(seconds: int) -> Iterator[None]:
    def alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The inputs the cases mutate: a paper scenario and what `plan` wrote for it."""
    out = tmp_path_factory.mktemp("base")
    scenario = yaml.safe_load((MISSIONS / "paper.yaml").read_text())
    assert cli.main(["plan", str(MISSIONS / "paper.yaml"), "--out", str(out), "--quiet"]) == 0
    return {
        "dir": out,
        "scenario": scenario,
        "plan_json": json.loads((out / "plan.json").read_text()),
        "plan": json.loads((out / "mission.plan").read_text()),
        "waypoints": (out / "mission.waypoints").read_text(),
    }


def _waypoints_tree(text: str) -> list[list[str]]:
    return [line.split("\t") for line in text.splitlines()]


def make_input(case: Case, base: dict[str, Any], directory: Path) -> Path:
    rng = random.Random(case.seed)
    source = base["plan_json" if case.kind == "plan_json" else case.kind]
    if case.kind == "waypoints":
        rows = mutate_tree(rng, _waypoints_tree(source), case.mutations)
        raw = "\n".join(
            "\t".join(str(c) for c in row) if isinstance(row, list) else str(row) for row in rows
        ).encode()
    else:
        raw = text_of(case.kind, mutate_tree(rng, source, case.mutations))
    if rng.random() < 0.25:
        raw = mutate_bytes(rng, raw, case.mutations)
    name = {"scenario": "s.yaml", "plan_json": "plan.json", "plan": "m.plan"}.get(
        case.kind, "m.waypoints"
    )
    path = directory / name
    path.write_bytes(raw)
    return path


def run_case(
    case: Case, argv: Callable[[Path, Path], list[str]], base: dict[str, Any], tmp: Path
) -> None:
    work = tmp / f"{case.kind}-{case.index}"
    work.mkdir()
    path = make_input(case, base, work)
    out = work / "out"
    out.mkdir()
    for name in ("plan.json", "mission.plan", "mission.waypoints", "mission.param"):
        (out / name).write_bytes((base["dir"] / name).read_bytes())
    before = snapshot(out)
    args = argv(path, out)
    stderr = _Capture()
    problem = None
    try:
        with deadline(CASE_TIMEOUT_S), stderr:
            code: Any = cli.main(args)
    except BaseException as exc:  # a hang, or something main let escape
        code, problem = None, f"{type(exc).__name__}: {exc}"
    err = stderr.text
    if problem is None and code not in (0, 1, 2):
        problem = f"exit {code}"
    if problem is None and "Traceback" in err:
        problem = "a traceback"
    if problem is None and code == 2 and snapshot(out) != before:
        problem = "exit 2 changed the output directory"
    if problem is not None:
        pytest.fail(
            f"{problem}: uavplan {' '.join(args)}\n  reproduce: UAVPLAN_FUZZ_SEED={SEED} "
            f"(case {case.kind} {case.index}, seed {case.seed}); mutations: "
            f"{'; '.join(case.mutations)}\n  input kept at {path}\n  stderr: {err[-2000:]}",
            pytrace=False,
        )


class _Capture:
    """stdout to nothing and stderr kept, at the file-descriptor level of sys.std*."""

    def __enter__(self) -> None:
        import io

        self._out, self._err = sys.stdout, sys.stderr
        self._buffer = io.StringIO()
        sys.stdout, sys.stderr = io.StringIO(), self._buffer

    def __exit__(self, *exc: object) -> None:
        sys.stdout, sys.stderr = self._out, self._err
        self.text = self._buffer.getvalue()


def cases(kind: str, count: int) -> list[Case]:
    salt = {"scenario": 1, "plan_json": 2, "plan": 3, "waypoints": 4}[kind]
    return [
        Case(kind=kind, index=i, seed=SEED * 1_000_003 + salt * 100_003 + i, mutations=[])
        for i in range(max(1, int(count * SCALE)))
    ]


COMMANDS: dict[str, tuple[str, int, Callable[[Path, Path], list[str]]]] = {
    # name: (input kind, cases, argv)
    "plan": (
        "scenario",
        150,
        lambda p, out: [
            "plan",
            str(p),
            "--out",
            str(out),
            "--quiet",
            "--generations",
            "1",
            "--population",
            "5",
        ],
    ),
    "check": ("plan_json", 120, lambda p, out: ["check", str(p)]),
    "export": (
        "plan_json",
        250,
        lambda p, out: ["export", str(p), "--out", str(out / "export.waypoints")],
    ),
    "inspect-plan": ("plan", 1200, lambda p, out: ["inspect", str(p)]),
    "inspect-waypoints": ("waypoints", 1200, lambda p, out: ["inspect", str(p)]),
}


@pytest.mark.timeout(900)
@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.slow
def test_the_exit_code_contract_holds_for_mutated_inputs(
    command: str, base: dict[str, Any], tmp_path: Path
) -> None:
    kind, count, argv = COMMANDS[command]
    started = time.monotonic()
    todo = cases(kind, count)
    for case in todo:
        run_case(case, argv, base, tmp_path)
    print(f"{command}: {len(todo)} cases in {time.monotonic() - started:.1f} s, seed {SEED}")


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_validate_keeps_the_contract_for_a_few_mutated_missions(
    base: dict[str, Any], tmp_path: Path
) -> None:
    """validate flies what it accepts: a few cases only."""
    scenario = str(MISSIONS / "paper.yaml")
    for kind in ("plan", "waypoints"):
        for case in cases(kind, 3):
            run_case(
                case,
                lambda p, out: [
                    "validate",
                    str(p),
                    "--scenario",
                    scenario,
                    "--out",
                    str(out),
                    "--quiet",
                    "--plan",
                    str(base["dir"] / "plan.json"),
                ],
                base,
                tmp_path,
            )


@pytest.mark.slow
def test_a_handful_in_subprocesses(base: dict[str, Any], tmp_path: Path) -> None:
    """The same contract where the interpreter itself runs: no traceback at exit either."""
    for kind, command in (("scenario", "plan"), ("plan_json", "export"), ("plan", "inspect")):
        for case in cases(kind, 2):
            path = make_input(case, base, tmp_path)
            argv = [sys.executable, "-m", "mission_planner", command, str(path)]
            if command in ("plan", "export"):
                out = tmp_path / f"out-{kind}-{case.index}"
                argv += ["--out", str(out / "m.plan" if command == "export" else out)]
            if command == "plan":
                argv += ["--quiet", "--generations", "1", "--population", "5"]
            done = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=300)
            assert done.returncode in (0, 1, 2), (case, done.stderr)
            assert "Traceback" not in done.stderr, (case, done.stderr)
