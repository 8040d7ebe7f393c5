"""What an output path may point at (issue #30): a regular file or a new name, in a
directory we may write. A device, FIFO, socket or directory where a file goes (or a file
where a directory goes), a link to one of those, a link that dangles or loops, a directory
we may not write: exit 2 naming the option and the path, before anything is written. A
file system that fails the write (full): exit 1, and a set of files stays whole.

Most commands run forked from this process (helpers.run_cli_forked): their own process,
without the start-up. Those that must start afresh (signals at start-up, privileges
dropped at exec) run as `python -m mission_planner`."""

from __future__ import annotations

import contextlib
import ctypes
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from mission_planner import cli, fileio
from mission_planner.errors import OutputError

from helpers import MISSIONS, ROOT, run_cli_forked

PAPER = MISSIONS / "paper.yaml"
NULL = os.makedev(1, 3)
SIM = ["--connect", "udpout:127.0.0.1:9"]  # nothing listens: refused before any sending


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A flyable paper plan and its flight: plan.json, mission.*, validation.json, flight.csv."""
    out = tmp_path_factory.mktemp("paper")
    assert cli.main(["plan", str(PAPER), "--out", str(out), "--quiet"]) == 0
    assert cli.main(["validate", str(out / "mission.plan"), "--scenario", str(PAPER),
                     "--out", str(out), "--quiet"]) == 0  # fmt: skip
    return out


def device(path: Path) -> Path:
    """A character device like /dev/null at `path`; skips where mknod is not permitted."""
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, NULL)
    except OSError as exc:
        pytest.skip(f"cannot make a character device here: {exc}")
    return path


def listing(folder: Path) -> dict[str, tuple[int, int, bytes | None]]:
    """Every entry under `folder`: its type and device number, a regular file's bytes."""
    found: dict[str, tuple[int, int, bytes | None]] = {}
    for path in sorted(folder.rglob("*")):
        info = path.lstat()
        data = path.read_bytes() if stat.S_ISREG(info.st_mode) else None
        found[str(path.relative_to(folder))] = (stat.S_IFMT(info.st_mode), info.st_rdev, data)
    return found


def refused(argv: list[str], folder: Path, *, names: str) -> str:
    """Run; exit 2, one line naming `names`, and nothing under `folder` changed."""
    before = listing(folder)
    code, _, err = run_cli_forked(*argv, timeout_s=120)
    assert code == 2, f"exit {code}: {err}"
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert names in err, err
    assert listing(folder) == before
    return err


# ------------------------------------------------------------------ one output file


def _kinds(folder: Path, name: str) -> Iterator[tuple[str, Path, str]]:
    """(kind, path, what the refusal says) for each thing an output file must not be."""
    yield "device", device(folder / f"dev-{name}"), "a character device, expected a regular file"
    os.mkfifo(folder / f"fifo-{name}")
    yield "fifo", folder / f"fifo-{name}", "a FIFO (named pipe), expected a regular file"
    (folder / f"dir-{name}").mkdir()
    yield "directory", folder / f"dir-{name}", "a directory, expected a regular file"
    os.symlink("/dev/null", folder / f"null-{name}")
    yield "link to a device", folder / f"null-{name}", "a symbolic link to a character device"
    os.symlink("nowhere", folder / f"dangling-{name}")
    yield "dangling link", folder / f"dangling-{name}", "a symbolic link to nothing (it dangles)"
    os.symlink(f"loop-{name}", folder / f"loop-{name}")
    yield "looping link", folder / f"loop-{name}", "a symbolic link that loops"


EXPORTS = {
    "plan": ("m.plan", []),
    "waypoints": ("m.waypoints", []),
    "--format plan, no suffix": ("m", ["--format", "plan"]),
    "--format waypoints, no suffix": ("m", ["--format", "waypoints"]),
    "kml": ("m.kml", []),
    "geojson": ("m.geojson", []),
}


@pytest.mark.parametrize("export", list(EXPORTS))
@pytest.mark.slow
def test_export_writes_no_device_fifo_directory_or_bad_link(
    planned: Path, tmp_path: Path, export: str
) -> None:
    name, options = EXPORTS[export]
    for _, path, says in _kinds(tmp_path, name):
        argv = ["export", str(planned / "plan.json"), *options, "--out", str(path)]
        refused(argv, tmp_path, names=f"{path}: --out: {says}")
    if os.stat(tmp_path / f"dev-{name}").st_rdev != NULL:  # pragma: no cover
        raise AssertionError("the device was replaced")


def test_the_mission_files_parameter_file_is_checked_before_either_is_written(
    planned: Path, tmp_path: Path
) -> None:
    """export writes FILE and FILE.param: a device as the .param refuses both."""
    param = device(tmp_path / "m.param")
    refused(["export", str(planned / "plan.json"), "--out", str(tmp_path / "m.plan")],
            tmp_path, names=f"{param}: --out: a character device")  # fmt: skip
    refused(["export", str(planned / "plan.json"), "--format", "plan", "--out", str(param)],
            tmp_path, names="the mission file would be its own .param file")  # fmt: skip


@pytest.mark.parametrize(
    "argv",
    [
        ["download", *SIM, "--out", "{}.plan"],
        ["download", *SIM, "--out", "{}.waypoints"],
        ["params", "pull", *SIM, "--out", "{}"],
        ["upload", "MISSION", *SIM, "--tlog", "{}"],
    ],
    ids=["download .plan", "download .waypoints", "params pull", "upload --tlog"],
)
def test_link_commands_write_no_device_fifo_directory_or_bad_link(
    planned: Path, tmp_path: Path, argv: list[str]
) -> None:
    """Refused before the link is opened: nothing waits for a vehicle that is not there."""
    suffix = Path(argv[-1]).suffix
    for _, path, says in _kinds(tmp_path, f"x{suffix}"):
        target = str(path)
        args = [a.replace("MISSION", str(planned / "mission.plan")) for a in argv[:-1]]
        option = args[-1]
        refused([*args, target], tmp_path, names=f"{target}: {option}: {says}")


def test_the_writers_themselves_refuse_a_device(planned: Path, tmp_path: Path) -> None:
    """Beneath the CLI's early checks: a device put in place after them is refused at the
    write (mission files, parameter files, any atomic write, a set)."""
    from mission_planner.mission.formats import read_mission, write_mission
    from mission_planner.mission.formats.param_file import write_param_file

    mission = read_mission(planned / "mission.plan")
    node = device(tmp_path / "x.plan")
    for write in (
        lambda: write_mission(mission, node),
        lambda: write_param_file({"A": 1.0}, node),
        lambda: fileio.write_text_atomic(node, "text"),
        lambda: fileio.open_output_stream(node),
    ):
        with pytest.raises(OutputError, match="a character device, expected a regular file"):
            write()
    assert stat.S_ISCHR(node.lstat().st_mode) and node.lstat().st_rdev == NULL
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.plan"]


def test_a_link_to_a_regular_file_is_written_through(planned: Path, tmp_path: Path) -> None:
    """The link stays a link; the file it leads to gets the new contents."""
    real = tmp_path / "elsewhere" / "real.plan"
    real.parent.mkdir()
    real.write_text("old\n")
    link = tmp_path / "m.plan"
    link.symlink_to(real)
    code, _, err = run_cli_forked("export", str(planned / "plan.json"), "--out", str(link))
    assert code == 0, err
    assert link.is_symlink() and real.read_text().startswith("{")
    assert (tmp_path / "m.param").is_file()  # beside the name given


def test_a_stale_temporary_name_on_a_device_is_left_alone(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    node = device(tmp_path / f".plan.json.{dead}.abc123.tmp")
    fileio.write_text_atomic(tmp_path / "plan.json", "{}\n")
    assert stat.S_ISCHR(node.lstat().st_mode)


# ------------------------------------------------------------------ sets of outputs


def _set_member(tmp_path: Path, planned: Path, command: str) -> tuple[list[str], Path, Path]:
    """(argv, the folder written into, the device among its files)."""
    out = tmp_path / "out"
    out.mkdir()
    if command == "plan plan.json":
        return ["plan", str(PAPER), "--out", str(out)], out, device(out / "plan.json")
    if command == "plan mission.param":
        return ["plan", str(PAPER), "--out", str(out)], out, device(out / "mission.param")
    if command == "run report.html":
        return ["run", str(PAPER), "--out", str(out)], out, device(out / "report.html")
    if command == "run validation.json":
        return ["run", str(PAPER), "--out", str(out)], out, device(out / "validation.json")
    if command == "validate flight.csv":
        mission = str(planned / "mission.plan")
        argv = ["validate", mission, "--scenario", str(PAPER), "--out", str(out)]
        return argv, out, device(out / "flight.csv")
    if command == "report report.html":
        for name in ("plan.json", "validation.json", "flight.csv"):
            shutil.copy(planned / name, out / name)
        return ["report", str(out)], out, device(out / "report.html")
    if command == "batch NAME/plan.json":
        (out / "paper").mkdir()
        return ["batch", str(PAPER), "--out", str(out)], out, device(out / "paper" / "plan.json")
    if command == "batch batch.md":
        return ["batch", str(PAPER), "--out", str(out)], out, device(out / "batch.md")
    if command == "compare compare.md":
        argv = ["compare", str(PAPER), "--seeds", "1", "--out", str(out)]
        return argv, out, device(out / "compare.md")
    if command == "compare paths_3d.png":
        argv = ["compare", str(PAPER), "--seeds", "1", "--out", str(out)]
        return argv, out, device(out / "paths_3d.png")
    if command == "sitl validation.json":
        argv = ["sitl", "--scenario", str(PAPER), *SIM, "--out", str(out)]
        return argv, out, device(out / "validation.json")
    raise ValueError(command)  # pragma: no cover


SET_MEMBERS = [
    "plan plan.json",
    "plan mission.param",
    "run report.html",
    "run validation.json",
    "validate flight.csv",
    "report report.html",
    "batch NAME/plan.json",
    "batch batch.md",
    "compare compare.md",
    "compare paths_3d.png",
    "sitl validation.json",
]


@pytest.mark.parametrize("command", SET_MEMBERS)
def test_no_command_writes_over_a_device_among_its_files(
    planned: Path, tmp_path: Path, command: str
) -> None:
    """The device refused by name before anything is planned, flown or written: still a
    character device with the same rdev, nothing else in the folder."""
    argv, out, node = _set_member(tmp_path, planned, command)
    refused(argv, out, names=f"{node}: ")
    assert stat.S_ISCHR(node.lstat().st_mode) and node.lstat().st_rdev == NULL


DIRECTORY_COMMANDS = {
    "plan": lambda p, out: ["plan", str(PAPER), "--out", out],
    "run": lambda p, out: ["run", str(PAPER), "--out", out],
    "validate": lambda p, out: [
        "validate", str(p / "mission.plan"), "--scenario", str(PAPER), "--out", out
    ],
    "batch": lambda p, out: ["batch", str(PAPER), "--out", out],
    "compare": lambda p, out: ["compare", str(PAPER), "--seeds", "1", "--out", out],
    "sitl": lambda p, out: ["sitl", "--scenario", str(PAPER), *SIM, "--out", out],
}  # fmt: skip


@pytest.mark.parametrize("command", list(DIRECTORY_COMMANDS))
@pytest.mark.parametrize("kind", ["regular file", "FIFO"])
def test_a_file_where_the_output_directory_goes_is_exit_2(
    planned: Path, tmp_path: Path, command: str, kind: str
) -> None:
    """Was FileExistsError, exit 3."""
    target = tmp_path / "out"
    if kind == "FIFO":
        os.mkfifo(target)
        says = "a FIFO (named pipe), expected a directory"
    else:
        target.write_text("mine\n")
        says = "a regular file, expected a directory"
    argv = DIRECTORY_COMMANDS[command](planned, str(target))
    refused(argv, tmp_path, names=f"{target}: --out: {says}")


# ------------------------------------------------------------------ unwritable places


def _without_root_powers() -> None:
    """In the child before exec: no CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER in
    the bounding set, so root's new program obeys file permissions as any user would."""
    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2, 3):
        if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            os._exit(97)


def _unprivileged(argv: list[str]) -> subprocess.CompletedProcess[str]:
    if os.geteuid() != 0:
        preexec = None  # an ordinary user already obeys the permissions
    else:
        probe = subprocess.run(["true"], preexec_fn=_without_root_powers, check=False)
        if probe.returncode != 0:
            pytest.skip("cannot drop root's file-permission capabilities here")
        preexec = _without_root_powers
    return subprocess.run(
        [sys.executable, "-m", "mission_planner", *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        preexec_fn=preexec,
        check=False,
    )


def _unwritable_argv(command: str, planned: Path, place: Path) -> list[str]:
    if command == "export":
        return ["export", str(planned / "plan.json"), "--out", str(place / "m.plan")]
    if command == "report":
        return ["report", str(place)]
    return DIRECTORY_COMMANDS[command](planned, str(place))


UNWRITABLE = ["plan", "run", "export", "validate", "report", "batch"]


@pytest.mark.parametrize("command", UNWRITABLE)
@pytest.mark.slow
def test_an_output_directory_without_write_permission_is_exit_2(
    planned: Path, tmp_path: Path, command: str
) -> None:
    """Was PermissionError, exit 3 (run without root's power to ignore permissions)."""
    place = tmp_path / "locked"
    place.mkdir()
    if command == "report":
        for name in ("plan.json", "validation.json", "flight.csv"):
            shutil.copy(planned / name, place / name)
    place.chmod(0o555)
    try:
        before = listing(tmp_path)
        done = _unprivileged(_unwritable_argv(command, planned, place))
        assert done.returncode == 2, done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert f"{place}: " in done.stderr and "permission denied" in done.stderr.lower()
        assert listing(tmp_path) == before
    finally:
        place.chmod(0o755)


@contextlib.contextmanager
def tmpfs(where: Path, size: str, *, read_only: bool = False) -> Iterator[Path]:
    where.mkdir(exist_ok=True)
    options = f"size={size}"
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                          capture_output=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip("needs to mount a tmpfs (root)")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def _remount_read_only(where: Path) -> None:
    subprocess.run(["mount", "-o", "remount,ro", str(where)], check=True)


@pytest.mark.parametrize("command", UNWRITABLE)
def test_an_output_on_a_read_only_file_system_is_exit_2(
    planned: Path, tmp_path: Path, command: str
) -> None:
    with tmpfs(tmp_path / "ro", "4m") as place:
        if command == "report":
            for name in ("plan.json", "validation.json", "flight.csv"):
                shutil.copy(planned / name, place / name)
        _remount_read_only(place)
        before = listing(place)
        code, _, err = run_cli_forked(*_unwritable_argv(command, planned, place))
        assert code == 2, err
        assert len(err.strip().splitlines()) == 1 and "read-only file system" in err, err
        assert listing(place) == before


# ------------------------------------------------------------------ a full disk


def _fill(disk: Path, leave_bytes: int) -> None:
    """Fill `disk` (a tmpfs) but for `leave_bytes` (a whole number of pages)."""
    filler = disk / "filler"
    with open(filler, "wb", buffering=0) as handle, contextlib.suppress(OSError):
        while True:
            handle.write(bytes(4096))
    size = filler.stat().st_size
    os.truncate(filler, size - leave_bytes)


def _pages(n: int) -> int:
    page = os.sysconf("SC_PAGE_SIZE")
    return -(-n // page) * page


@pytest.mark.parametrize("old", [False, True], ids=["new files", "over old files"])
def test_a_full_disk_leaves_exports_set_whole(planned: Path, tmp_path: Path, old: bool) -> None:
    """Room for the mission file, none for its .param: the .plan used to be left alone
    (exit 3). Now exit 1, and the old pair (or nothing) as it was."""
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    assert run_cli_forked("export", str(planned / "plan.json"),
                          "--out", str(scratch / "N.plan"))[0] == 0  # fmt: skip
    needed = _pages((scratch / "N.plan").stat().st_size)
    with tmpfs(tmp_path / "disk", "1m") as disk:
        if old:
            (disk / "N.plan").write_text("old plan\n")
            (disk / "N.param").write_text("old param\n")
        _fill(disk, needed)
        before = listing(disk)
        before.pop("filler")
        code, _, err = run_cli_forked(
            "export", str(planned / "plan.json"), "--out", str(disk / "N.plan")
        )
        after = listing(disk)
        after.pop("filler")
    assert code == 1, err
    assert len(err.strip().splitlines()) == 1 and "No space left on device" in err, err
    assert after == before  # no .plan without its .param, no temporary file


def test_a_full_disk_leaves_plans_set_whole(tmp_path: Path) -> None:
    """plan.json (400 kB) does not fit where the mission files do: exit 1 (was an
    OSError, exit 3), and nothing of the new set."""
    with tmpfs(tmp_path / "disk", "128k") as disk:
        code, _, err = run_cli_forked("plan", str(PAPER), "--out", str(disk / "out"), "--quiet")
        left = listing(disk)
    assert code == 1, err
    assert "No space left on device" in err and "Traceback" not in err, err
    assert left == {"out": (stat.S_IFDIR, 0, None)}


# ------------------------------------------------------------------ signals at start-up


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("module", ["numba", "scipy.optimize"])
@pytest.mark.slow
def test_a_signal_during_start_up_is_an_exit_code(
    tmp_path: Path, sig: signal.Signals, module: str
) -> None:
    """Sent while the start-up imports `module` (numba's, scipy's take seconds): 143 or
    130 and one line, not a process killed by the signal (-15) or a traceback."""
    child = subprocess.Popen(
        [sys.executable, "-X", "importtime", "-m", "mission_planner", "plan", str(PAPER),
         "--out", str(tmp_path / "out")],
        cwd=ROOT, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert child.stderr is not None
    for line in child.stderr:
        if re.search(rf"\|\s+{re.escape(module)}$", line.rstrip()):
            child.send_signal(sig)
            break
    else:  # pragma: no cover
        child.kill()
        pytest.fail(f"{module} was never imported")
    rest = child.stderr.read()
    child.wait(timeout=120)
    assert child.returncode == (143 if sig == signal.SIGTERM else 130), rest
    said = [line for line in rest.splitlines() if not line.startswith("import time:")]
    assert "Traceback" not in rest and len(said) == 1, said
    assert not (tmp_path / "out").exists()
