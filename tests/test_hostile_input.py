"""Issue 16's table, outside the MAVLink link layer: every hostile input it found, run
through the command that choked on it, in-process. Each must keep the exit-code contract
(docs/limits.md): 2 for bad input with the file and the field named, never a traceback,
and no change to the output directory."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from mission_planner import cli, fileio
from mission_planner.mission import builder

from helpers import DATA, MISSIONS, ROOT, paper_data

PAPER = MISSIONS / "paper.yaml"


def uavplan(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


def snapshot(directory: Path) -> dict[str, bytes]:
    return (
        {p.name: p.read_bytes() for p in sorted(directory.iterdir())} if directory.exists() else {}
    )


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A flyable paper plan: plan.json, mission.plan, mission.waypoints, mission.param."""
    out = tmp_path_factory.mktemp("paper")
    assert cli.main(["plan", str(PAPER), "--out", str(out), "--quiet"]) == 0
    return out


def write_yaml(tmp_path: Path, data: Any, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def bad_input(
    capsys: pytest.CaptureFixture[str], *argv: str, names: str, out: Path | None = None
) -> str:
    """Run; assert exit 2 with one error line naming `names`, and `out` unchanged."""
    before = snapshot(out) if out is not None else None
    code, _, err = uavplan(capsys, *argv)
    assert code == 2, err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"uavplan {argv[0]}: error: ") and names in line, line
    if out is not None:
        assert snapshot(out) == before
    return line


# ------------------------------------------------------------------- scenario YAML


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def change(data: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node: Any = data
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        node[int(last) if last.isdigit() else last] = value

    return change


@pytest.mark.parametrize(
    ("change", "names"),
    [
        (_set("frame.home.altitude_m", float("nan")), "frame.home.altitude_m"),
        (_set("frame.home.altitude_m", 1e300), "frame.home.altitude_m"),  # not takeoff
        (_set("vehicle.max_altitude_m", float("inf")), "vehicle.max_altitude_m"),
        (_set("vehicle.max_altitude_m", 1e300), "vehicle.max_altitude_m"),
        (_set("threats.0.radius", float("inf")), "threats[0].radius"),
        (_set("threats.0.center", [1e308, 0]), "threats[0].center[0]"),
        (_set("threats.0.level", 1e308), "threats[0].level"),
        (_set("terrain.peaks.0.height", float("nan")), "terrain.peaks[0].height"),
        (_set("terrain.peaks.0.height", 1e308), "terrain.peaks[0].height"),
        (_set("terrain.peaks.0.spread", [1e-320, 1]), "terrain.peaks[0].spread[0]"),
        (_set("terrain.base.wavelength", 1e-320), "terrain.base.wavelength"),
        (_set("start", [1e300, 0, 30]), "start[0]"),
        (_set("start", [True, 0, 30]), "start"),
        (_set("frame.home.latitude_deg", True), "frame.home.latitude_deg"),
        (_set("planner.seed", 10**400), "planner.seed"),
        (_set("planner.lateral_range", 1e300), "planner.lateral_range"),
        (_set("vehicle.cruise_speed_m_s", 1e-300), "vehicle.cruise_speed_m_s"),
        (_set("frame.metres_per_unit", 1e300), "goal[0]"),
        (_set("mission", {"takeoff": {"altitude_m": 1e300}}), "mission.takeoff.altitude_m"),
        (_set("mission", {"end": {"behaviour": "loiter", "radius_m": 1e300}}), "radius_m"),
        (_set("mission", {"acceptance_radius_m": 1e300}), "mission.acceptance_radius_m"),
    ],
)
def test_numbers_the_schema_let_through_are_refused_by_field(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    change: Callable[[dict[str, Any]], None],
    names: str,
) -> None:
    data = paper_data()
    change(data)
    scenario = write_yaml(tmp_path, data)
    out = tmp_path / "out"
    out.mkdir()
    (out / "plan.json").write_text("{}")  # an earlier run's: must stay as it is
    line = bad_input(capsys, "plan", str(scenario), "--out", str(out), names=names, out=out)
    assert f"{scenario}: " in line and len(line) < 400


_DEEP_MAPPING = (
    b"x:\n" + b"".join(b"  " * i + b"k:\n" for i in range(1000)) + b"  " * 1000 + b"v: 1\n"
)


@pytest.mark.parametrize(
    ("text", "names"),
    [
        (b"name: \xff\n", "not UTF-8 text (byte 6"),
        (b"x: " + b"[" * 1000 + b"]" * 1000 + b"\n", "nested deeper than 100 levels"),
        (_DEEP_MAPPING, "nested deeper than 100 levels"),
        (b"x: " + b"[" * 100000 + b"]" * 100000 + b"\n", "nested deeper than 100 levels"),
        (b"a: &a [*a]\n", "an alias refers to a node that contains it"),
    ],
)
@pytest.mark.slow
def test_hostile_scenario_text_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: bytes, names: str
) -> None:
    scenario = tmp_path / "s.yaml"
    scenario.write_bytes(text)
    bad_input(capsys, "plan", str(scenario), "--out", str(tmp_path / "out"), names=names)
    assert not (tmp_path / "out").exists()


def test_an_alias_bomb_in_a_field_that_takes_its_values_is_refused_unbuilt(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Nine rows of nine ... of numbers: a height grid of 9^8 values from 1 kB of text."""
    data = paper_data()
    del data["terrain"]
    lines = ["r0: &r0 [0, 0, 0, 0, 0, 0, 0, 0, 0]"]
    lines += [f"r{i}: &r{i} [" + ", ".join([f"*r{i - 1}"] * 9) + "]" for i in range(1, 8)]
    text = "\n".join(lines) + "\n" + yaml.safe_dump(data)
    text += "terrain:\n  grid: {spacing: 1, heights: *r7}\n"
    scenario = tmp_path / "bomb.yaml"
    scenario.write_text(text)
    bad_input(capsys, "plan", str(scenario), "--out", str(tmp_path), names="aliases")


# ------------------------------------------------------------------------ plan.json


def _plan_json(planned: Path, tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    data = json.loads((planned / "plan.json").read_text())
    change(data)
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("command", ["check", "export"])
@pytest.mark.parametrize(
    ("change", "names"),
    [
        (_set("waypoints_enu_m.1", [1e9, 0, 300]), "waypoints_enu_m"),  # check grew past 23 GB
        (_set("waypoints_enu_m.1.0", True), "waypoints_enu_m: [1][0]: expected a number"),
        (
            _set("scenario_spec.frame.home.altitude_m", 1e300),
            "scenario_spec: frame.home.altitude_m",
        ),
        (_set("seed", 10**400), "seed: integer out of range"),
        (_set("scenario_spec.terrain.peaks.0.spread", [0.01, 0.01]), "spread[0]"),
    ],
)
@pytest.mark.slow
def test_hostile_plan_json_is_refused_by_key(
    planned: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    command: str,
    change: Callable[[dict[str, Any]], None],
    names: str,
) -> None:
    path = _plan_json(planned, tmp_path, change)
    extra = ["--out", str(tmp_path / "m.plan")] if command == "export" else []
    bad_input(capsys, command, str(path), *extra, names=names)
    assert not (tmp_path / "m.plan").exists()


@pytest.mark.parametrize(
    ("text", "names"),
    [
        (b'{"cost": "\xff"}', "not UTF-8 text (byte 10"),
        (b"[" * 100000 + b"]" * 100000, "nested deeper than 100 levels"),
        (b'{"a": ' * 100000 + b"1" + b"}" * 100000, "nested deeper than 100 levels"),
        (b'{"seed": 1' + b"0" * 5000 + b"}", "plan.json"),  # more digits than int() takes
        (b'{"cost": NaN}', "NaN is not a number plan.json may hold"),
    ],
)
@pytest.mark.parametrize("command", ["check", "export"])
def test_hostile_plan_json_text_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: bytes, names: str, command: str
) -> None:
    path = tmp_path / "plan.json"
    path.write_bytes(text)
    extra = ["--out", str(tmp_path / "m.plan")] if command == "export" else []
    bad_input(capsys, command, str(path), *extra, names=names)


# ---------------------------------------------------------- .plan and .waypoints files


def _mission_plan(planned: Path, tmp_path: Path, change: Callable[[dict[str, Any]], None]) -> Path:
    data = json.loads((planned / "mission.plan").read_text())
    change(data)
    path = tmp_path / "m.plan"
    path.write_text(json.dumps(data))
    return path


def _item(key: str, value: Any, index: int = 2) -> Callable[[dict[str, Any]], None]:
    return _set(f"mission.items.{index}.{key}", value)


@pytest.mark.parametrize(
    ("change", "names"),
    [
        (_item("command", -1), "mission.items[2].command: expected an integer from 0 to 65535"),
        (_item("command", 70000), "mission.items[2].command"),
        (_item("frame", 256), "mission.items[2].frame: expected an integer from 0 to 255"),
        (_item("params.6", 1e39), "mission.items[2].params[6]: 1e+39 is beyond"),
        (_item("params.4", True), "mission.items[2].params[4]: expected a number or null"),
        (_item("params.4", 91.0), "latitude 91.0"),
        (_item("params.4", None), "latitude nan"),  # a NaN latitude travelled as 0
        (_set("mission.plannedHomePosition.2", 1e39), "plannedHomePosition[2]"),
        (_set("mission.vehicleType", 10**20), "mission.vehicleType"),
        (_set("geoFence.circles.0.circle.radius", 1e39), "geoFence.circles[0].circle.radius"),
    ],
)
def test_inspect_refuses_what_no_vehicle_can_hold(
    planned: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    change: Callable[[dict[str, Any]], None],
    names: str,
) -> None:
    bad_input(capsys, "inspect", str(_mission_plan(planned, tmp_path, change)), names=names)


@pytest.mark.parametrize(
    ("column", "value", "names"),
    [
        (3, "70000", "field 4 (command): expected an integer from 0 to 65535"),
        (3, "-1", "field 4 (command)"),
        (2, "256", "field 3 (frame): expected an integer from 0 to 255"),
        (10, "1e39", "field 11 (altitude): 1e39 is beyond"),
        (9, "1e999", "field 10 (longitude)"),
        (3, "9" * 400, "field 4 (command)"),
    ],
)
def test_waypoints_rows_beyond_mavlink_are_refused(
    planned: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    column: int,
    value: str,
    names: str,
) -> None:
    lines = (planned / "mission.waypoints").read_text().splitlines()
    fields = lines[4].split("\t")
    fields[column] = value
    lines[4] = "\t".join(fields)
    path = tmp_path / "m.waypoints"
    path.write_text("\n".join(lines) + "\n")
    bad_input(capsys, "inspect", str(path), names=f"line 5: {names}")


def test_an_unknown_command_is_shown_by_inspect_and_refused_by_validate(
    planned: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """validate exited 0 for command 9999: it dropped the item silently."""
    path = _mission_plan(planned, tmp_path, _item("command", 9999))
    code, out, _ = uavplan(capsys, "inspect", str(path))
    assert code == 0 and "note: seq 3: command 9999 is not a MAV_CMD" in out
    bad_input(
        capsys,
        "validate",
        str(path),
        "--scenario",
        str(PAPER),
        "--out",
        str(tmp_path / "v"),
        "--quiet",
        names="seq 3: command 9999 is not a MAV_CMD",
    )
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize(
    ("mission", "names"),
    [
        # Seattle's Mission Planner sample against the paper scenario in Zurich.
        (DATA / "mission-planner.waypoints", "km from the scenario's home"),
        # QGroundControl's AltitudeMode 3 without the AMSL altitude: NaN.
        (DATA / "qgc-ardupilot-plane.plan", "altitude nan is not a place to fly to"),
    ],
)
def test_validate_refuses_the_projects_own_foreign_missions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], mission: Path, names: str
) -> None:
    out = tmp_path / "v"
    argv = ["validate", str(mission), "--scenario", str(PAPER), "--out", str(out), "--quiet"]
    line = bad_input(capsys, *argv, names=names)
    assert f"{mission}: items[" in line and not out.exists()


@pytest.mark.parametrize(
    ("change", "names"),
    [
        (_item("params.6", 1e39, 3), "params[6]: 1e+39 is beyond"),
        (_item("params.4", 91.0, 3), "latitude 91.0"),
        (_item("params.5", 13.0, 3), "km from the scenario's home"),  # 340 km east
    ],
)
def test_validate_refuses_positions_it_cannot_fly(
    planned: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    change: Callable[[dict[str, Any]], None],
    names: str,
) -> None:
    path = _mission_plan(planned, tmp_path, change)
    out = tmp_path / "v"
    argv = ["validate", str(path), "--scenario", str(PAPER), "--out", str(out), "--quiet"]
    bad_input(capsys, *argv, names=names)


def test_a_txt_holding_qgc_wpl_is_read(
    planned: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """ArduPilot's and Mission Planner's usual name for a QGC WPL 110 file."""
    path = tmp_path / "mission.txt"
    path.write_bytes((planned / "mission.waypoints").read_bytes())
    code, out, _ = uavplan(capsys, "inspect", str(path))
    assert code == 0 and "waypoints file" in out
    path.write_text("not a mission\n")
    bad_input(capsys, "inspect", str(path), names="expected .plan or .waypoints")


# ----------------------------------------------------------------- exit-code contract


def test_a_bug_is_one_line_and_exit_3_with_the_traceback_under_v(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from mission_planner.cli import inspect

    def broken(args: Any) -> int:
        raise ZeroDivisionError("a bug of ours")

    monkeypatch.setattr(inspect, "run", broken)
    assert cli.main(["inspect", "x.plan"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError: a bug of ours" in err
    assert "Traceback" not in err and "-v shows the traceback" in err
    assert cli.main(["-v", "inspect", "x.plan"]) == 3
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError" in err


def test_a_closed_pipe_ends_quietly(planned: Path, tmp_path: Path) -> None:
    """`uavplan inspect ... | head -1` on a mission whose table outgrows the pipe: no
    BrokenPipeError, no traceback, exit 1."""
    rows = (planned / "mission.waypoints").read_text().splitlines()
    body = rows[2].split("\t")[1:]
    big = [rows[0], rows[1], *("\t".join([str(i), *body]) for i in range(1, 5000))]
    path = tmp_path / "big.waypoints"
    path.write_text("\n".join(big) + "\n")
    script = f"{sys.executable} -m mission_planner inspect {path} | head -1"
    done = subprocess.run(
        ["bash", "-o", "pipefail", "-c", script], capture_output=True, text=True, cwd=ROOT
    )
    assert done.stdout.count("\n") == 1 and done.stderr == "", done.stderr
    assert done.returncode == 1


# ------------------------------------------------------------------ outputs as a set


def test_a_failing_plan_json_write_leaves_the_previous_set_whole(
    planned: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """The new mission files used to stand beside the old plan.json, and validate then
    scored against the stale one."""
    out = tmp_path / "out"
    out.mkdir()
    for name in ("plan.json", "mission.plan", "mission.waypoints", "mission.param"):
        (out / name).write_text(f"old {name}\n")
    before = snapshot(out)
    real = fileio.json_text

    def failing(data: Any) -> str:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(builder, "json_text", failing)
    with pytest.raises(OSError, match="No space left"):
        builder.write_plan_outputs(_document(planned), out)
    assert snapshot(out) == before  # no .tmp either: the snapshot lists every file
    monkeypatch.setattr(builder, "json_text", real)
    written = builder.write_plan_outputs(_document(planned), out)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in written)


def _document(planned: Path) -> Any:
    from mission_planner.mission.plan_file import read_plan_json

    return read_plan_json(planned / "plan.json")


_SLOW_WRITE = """
import sys, time, pathlib
from mission_planner import cli, fileio
real = fileio.os.fsync
def slow(fd):
    pathlib.Path(sys.argv[2]).touch()  # now inside a write
    time.sleep(60)
fileio.os.fsync = slow
sys.exit(cli.main(["plan", sys.argv[1], "--out", sys.argv[3], "--quiet"]))
"""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.slow
def test_a_signal_mid_write_leaves_the_previous_set_and_no_temporary(
    planned: Path, tmp_path: Path, sig: signal.Signals
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    for name in ("plan.json", "mission.plan", "mission.waypoints", "mission.param"):
        (out / name).write_bytes((planned / name).read_bytes())
    before = snapshot(out)
    writing = tmp_path / "writing"
    child = subprocess.Popen(
        [sys.executable, "-c", _SLOW_WRITE, str(PAPER), str(writing), str(out)],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not writing.exists():
        assert child.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    assert any(p.name.endswith(".tmp") for p in out.iterdir())  # caught mid-write
    child.send_signal(sig)
    _, err = child.communicate(timeout=60)
    assert child.returncode == (143 if sig == signal.SIGTERM else 130), err
    assert "Traceback" not in err
    assert snapshot(out) == before


def test_a_temporary_a_kill_9_left_is_removed_by_the_next_write(
    planned: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    left = out / f".plan.json.{dead}.abc123.tmp"
    left.write_text("half a plan")
    mine = out / f".plan.json.{os.getpid()}.def456.tmp"  # a live process's: kept
    mine.write_text("being written")
    builder.write_plan_outputs(_document(planned), out)
    assert not left.exists() and mine.exists()


@pytest.mark.parametrize(
    ("signal_exception", "words", "code"),
    [(KeyboardInterrupt(), "interrupted", 130), (cli.Terminated(15), "terminated", 143)],
)
def test_a_signal_inside_compiled_code_is_its_exit_code_not_a_bug(
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    signal_exception: BaseException,
    words: str,
    code: int,
) -> None:
    # numba's compiled code, interrupted by the handler's exception, raises SystemError
    # ("... returned a result with an exception set") with the signal's as its context.
    def interrupted_in_a_kernel(args: object) -> int:
        try:
            raise signal_exception
        except BaseException as inner:
            raise SystemError("CPUDispatcher returned a result with an exception set") from inner

    from mission_planner.cli import inspect

    monkeypatch.setattr(inspect, "run", interrupted_in_a_kernel)  # registered by main
    assert cli.main(["inspect", "x.plan"]) == code
    assert capsys.readouterr().err.strip().endswith(words)
