"""Every input of every command, given as what a path may point at besides a regular file:
a FIFO (which blocked the read for ever), a directory, a symbolic link that loops, one that
dangles, and a character device. Each must be exit 2 with one line naming the path, within
a timeout (a hang fails), and nothing written (issue #30).

The commands run in a process of their own, forked from this one (helpers.run_cli_forked):
a hang is killed and reported, and no case pays the seconds of a fresh start-up."""

from __future__ import annotations

import json
import os
import shutil
import stat
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from mission_planner import cli

from helpers import MISSIONS, paper_data, run_cli_forked
from sample_documents import validation_json

PAPER = MISSIONS / "paper.yaml"
KINDS = ("fifo", "directory", "loop", "dangling", "device")
HOME = {"latitude_deg": 46.5, "longitude_deg": 7.5, "altitude_m": 500.0}


def make(kind: str, path: Path) -> Path:
    """`path` made into `kind`; skips the test where the kind cannot be made (mknod)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    elif kind == "loop":
        partner = path.with_name(path.name + ".loop")
        os.symlink(partner.name, path)
        os.symlink(path.name, partner)
    elif kind == "dangling":
        os.symlink(path.name + ".nowhere", path)
    elif kind == "device":
        try:
            os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        except (PermissionError, OSError) as exc:
            pytest.skip(f"cannot make a character device here: {exc}")
    else:  # pragma: no cover
        raise ValueError(kind)
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A plan (not flyable: three generations, enough for a file) and its mission files."""
    out = tmp_path_factory.mktemp("run")
    assert cli.main(["plan", str(PAPER), "--generations", "3", "--out", str(out), "--quiet"]) == 1
    assert cli.main(["export", str(out / "plan.json"), "--out", str(out / "mission.plan")]) == 0
    assert (
        cli.main(["export", str(out / "plan.json"), "--out", str(out / "mission.waypoints")]) == 0
    )
    import flightsim.settings  # noqa: F401 -- loaded once here, not in every child

    return out


@dataclass
class Case:
    """One input of one command: `tmp` a fresh folder, `out` an output path that must
    not appear, `bad(name)` the hostile entry (made in `tmp`)."""

    run: Path
    tmp: Path
    kind: str

    @property
    def out(self) -> Path:
        return self.tmp / "out"

    def bad(self, name: str) -> Path:
        return make(self.kind, self.tmp / name)

    def copy(self, name: str) -> Path:
        shutil.copy(self.run / name, self.tmp / name)
        return self.tmp / name

    def scenario(self, **over: Any) -> Path:
        data = paper_data()
        data.update(over)
        path = self.tmp / "s.yaml"
        path.write_text(yaml.safe_dump(data))
        return path


def _dem_scenario(c: Case) -> Path:
    bad = c.bad("dem.tif")
    data = paper_data()
    data["frame"] = {"home": dict(HOME)}
    data["terrain"] = {"dem": bad.name}
    path = c.tmp / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


Argv = tuple[list[str], Path]
SIM = ["--connect", "udpout:127.0.0.1:9"]  # nothing listens: refused before any sending

CASES: dict[str, Callable[[Case], Argv]] = {
    "plan SCENARIO": lambda c: (["plan", str(p := c.bad("s.yaml")), "--out", str(c.out)], p),
    "plan terrain.grid.file": lambda c: (
        [
            "plan",
            str(c.scenario(terrain={"grid": {"origin": [0, 0], "spacing": 10, "file": "g.csv"}})),
            "--out",
            str(c.out),
        ],
        c.bad("g.csv"),
    ),
    "plan zones": lambda c: (
        ["plan", str(c.scenario(zones="z.geojson")), "--out", str(c.out)],
        c.bad("z.geojson"),
    ),
    "plan terrain.dem": lambda c: (
        ["plan", str(_dem_scenario(c)), "--out", str(c.out)],
        c.tmp / "dem.tif",
    ),
    "run SCENARIO": lambda c: (["run", str(p := c.bad("s.yaml")), "--out", str(c.out)], p),
    "check PLAN_JSON": lambda c: (["check", str(p := c.bad("plan.json"))], p),
    "check --scenario": lambda c: (
        ["check", str(c.run / "plan.json"), "--scenario", str(p := c.bad("s.yaml"))],
        p,
    ),
    "export PLAN_JSON": lambda c: (
        ["export", str(p := c.bad("plan.json")), "--out", str(c.tmp / "m.plan")],
        p,
    ),
    "export flight.csv beside PLAN_JSON": lambda c: (
        ["export", str(c.copy("plan.json")), "--out", str(c.tmp / "m.kml")],
        c.bad("flight.csv"),
    ),
    "inspect .plan": lambda c: (["inspect", str(p := c.bad("m.plan"))], p),
    "inspect .waypoints": lambda c: (["inspect", str(p := c.bad("m.waypoints"))], p),
    "validate MISSION": lambda c: (
        ["validate", str(p := c.bad("m.plan")), "--scenario", str(PAPER), "--out", str(c.out)],
        p,
    ),
    "validate --scenario": lambda c: (
        [
            "validate",
            str(c.run / "mission.plan"),
            "--scenario",
            str(p := c.bad("s.yaml")),
            "--out",
            str(c.out),
        ],
        p,
    ),
    "validate --plan": lambda c: (
        [
            "validate",
            str(c.run / "mission.plan"),
            "--scenario",
            str(PAPER),
            "--plan",
            str(p := c.bad("plan.json")),
            "--out",
            str(c.out),
        ],
        p,
    ),
    "validate plan.json beside MISSION": lambda c: (
        ["validate", str(c.copy("mission.plan")), "--scenario", str(PAPER), "--out", str(c.out)],
        c.bad("plan.json"),
    ),
    "upload FILE": lambda c: (["upload", str(p := c.bad("m.plan")), *SIM], p),
    "upload --params": lambda c: (
        ["upload", str(c.run / "mission.plan"), "--params", str(p := c.bad("x.param")), *SIM],
        p,
    ),
    "upload .param beside FILE": lambda c: (
        ["upload", str(c.copy("mission.plan")), *SIM],
        c.bad("mission.param"),
    ),
    "params set --file": lambda c: (
        ["params", "set", "--file", str(p := c.bad("x.param")), *SIM],
        p,
    ),
    "sitl --scenario": lambda c: (["sitl", "--scenario", str(p := c.bad("s.yaml")), *SIM], p),
    "sitl --params": lambda c: (
        ["sitl", "--scenario", str(PAPER), "--params", str(p := c.bad("x.param")), *SIM],
        p,
    ),
    "compare SCENARIO": lambda c: (
        ["compare", str(p := c.bad("s.yaml")), "--seeds", "1", "--out", str(c.out)],
        p,
    ),
    "batch SCENARIO": lambda c: (["batch", str(p := c.bad("s.yaml")), "--out", str(c.out)], p),
    "report DIR": lambda c: (["report", str(p := c.bad("run"))], p),
    "report DIR/plan.json": lambda c: (["report", str(c.tmp)], c.bad("plan.json")),
    "report DIR/validation.json": lambda c: (
        ["report", str(c.tmp)],
        _beside(c, "validation.json", "flight.csv"),
    ),
    "report DIR/flight.csv": lambda c: (
        ["report", str(c.tmp)],
        _beside(c, "flight.csv", "validation.json"),
    ),
}


# A run folder's files as uavplan writes them, for the one made hostile to stand beside.
_PARTNERS = {
    "validation.json": json.dumps(validation_json()),
    "flight.csv": "time_s,x_m,y_m,z_m\n0,0,0,500\n",
}


def _beside(c: Case, bad: str, partner: str) -> Path:
    """`bad` hostile in a run folder whose plan.json and `partner` are regular files."""
    c.copy("plan.json")
    (c.tmp / partner).write_text(_PARTNERS[partner])
    return c.bad(bad)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.slow
def test_an_input_that_is_not_a_regular_file_is_refused_by_name(
    run_dir: Path, tmp_path: Path, case: str, kind: str
) -> None:
    c = Case(run=run_dir, tmp=tmp_path, kind=kind)
    argv, named = CASES[case](c)
    if kind == "directory" and case == "report DIR":
        pytest.skip("a directory is what report takes")
    before = sorted(p.name for p in tmp_path.iterdir())
    code, _, err = run_cli_forked(*argv, timeout_s=120)
    assert code is not None, f"{case}: hung on a {kind}"
    assert code == 2, f"{case} ({kind}): exit {code}: {err}"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    # Named as given, or (a DEM's or a zones file's path, made absolute at load) resolved.
    assert str(named) in err or os.path.realpath(named) in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    assert not c.out.exists()


# ------------------------------------------------------------------ what the files hold

BINARY = b"\x00\xff\xfe binary \x80\x81\n"


def _report_dir(c: Case, **files: bytes) -> list[str]:
    c.copy("plan.json")
    for name, text in _PARTNERS.items():
        (c.tmp / name).write_text(text)
    for name, data in files.items():
        (c.tmp / name.replace("_", ".")).write_bytes(data)
    return ["report", str(c.tmp)]


def _gis(c: Case, flight: bytes) -> list[str]:
    c.copy("plan.json")
    (c.tmp / "flight.csv").write_bytes(flight)
    return ["export", str(c.tmp / "plan.json"), "--out", str(c.tmp / "m.kml")]


CONTENTS: dict[str, tuple[Callable[[Case], list[str]], str, str]] = {
    "report: binary flight.csv": (
        lambda c: _report_dir(c, flight_csv=BINARY),
        "flight.csv",
        "not UTF-8 text (byte 1",
    ),
    "report: binary validation.json": (
        lambda c: _report_dir(c, validation_json=BINARY),
        "validation.json",
        "not UTF-8 text (byte 1",
    ),
    "report: validation.json not JSON": (
        lambda c: _report_dir(c, validation_json=b"{nope"),
        "validation.json",
        "invalid JSON",
    ),
    "report: validation.json NaN": (
        lambda c: _report_dir(c, validation_json=b'{"x": NaN}'),
        "validation.json",
        "numbers must be finite",
    ),
    "export kml: binary flight.csv": (lambda c: _gis(c, BINARY), "flight.csv", "not UTF-8"),
    "export kml: flight.csv without its columns": (
        lambda c: _gis(c, b"a,b\n1,2\n"),
        "flight.csv",
        "header lacks column(s) latitude_deg",
    ),
    "export kml: flight.csv with a word for a number": (
        lambda c: _gis(c, b"latitude_deg,longitude_deg,altitude_m\n47.0,8.5,oops\n"),
        "flight.csv: line 2",
        "expected numbers",
    ),
}


@pytest.mark.parametrize("case", list(CONTENTS))
def test_a_run_file_that_is_not_what_uavplan_wrote_is_refused_by_name(
    run_dir: Path, tmp_path: Path, case: str
) -> None:
    """report's and export's reads of a run's own files (flight.csv, validation.json,
    plan.json): a binary flight.csv was UnicodeDecodeError, exit 3."""
    build, names, says = CONTENTS[case]
    argv = build(Case(run=run_dir, tmp=tmp_path, kind="regular"))
    code, _, err = run_cli_forked(*argv)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert f"{tmp_path / names}" in err and says in err, err
    assert not (tmp_path / "report.html").exists() and not (tmp_path / "m.kml").exists()


@pytest.mark.parametrize("name", ["flight.csv", "validation.json"])
def test_a_run_file_beyond_its_limit_is_refused_unread(
    run_dir: Path, tmp_path: Path, name: str
) -> None:
    from mission_planner.limits import MAX_FLIGHT_CSV_BYTES, MAX_VALIDATION_BYTES

    c = Case(run=run_dir, tmp=tmp_path, kind="regular")
    argv = _report_dir(c)
    limit = MAX_FLIGHT_CSV_BYTES if name == "flight.csv" else MAX_VALIDATION_BYTES
    os.truncate(tmp_path / name, limit + 1)  # sparse: nothing of it is read
    code, _, err = run_cli_forked(*argv)
    assert code == 2 and f"{tmp_path / name}: larger than {limit // 2**20} MB" in err, err
