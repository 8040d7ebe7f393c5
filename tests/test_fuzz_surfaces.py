"""The seeded fuzzer of tests/test_fuzz.py, extended to every input surface uavplan has and
every kind of thing a path can name: DEM files (GeoTIFF headers and bytes, VRTs, .hgt),
zone files (GeoJSON, KML), plan.json's geography, the take-off, ending and vehicle
settings, .param files, report folders; then FIFOs, devices, directories, looping and
dangling links, empty and 1 TB sparse files as every input of every command, and hostile
output targets (a device, a FIFO, a directory, a read-only mount) for every command that
writes.

Each case runs `cli.main` in a forked child (tests/helpers.py: `run_isolated_many`) with
its address space capped and a deadline, and must keep the contract of docs/limits.md:
exit 0, 1 or 2, never 3 or a traceback; exit 2 with one line on stderr naming a file;
no hang; nothing changed in the output folder on exit 2; no device node replaced.

Reproducible: `UAVPLAN_FUZZ_SEED=N` picks the run, `UAVPLAN_FUZZ_SCALE=K` runs K times as
many cases. A failure names the seed, the case and its mutations, the command to rerun
(from the folder it names, which pytest keeps) and the last lines of its stderr.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import io
import json
import math
import os
import random
import re
import shutil
import socket
import stat
import subprocess
import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import yaml
from affine import Affine
from test_dem import scenario_dict
from test_fuzz import HOSTILE, SCALE, SEED, mutate_bytes, mutate_tree

from helpers import Isolated, paper_data, run_isolated_many, zones_field

CASE_TIMEOUT_S = 60
PARALLEL = 2
TB = 1 << 40
WEST, NORTH, RES, SIDE = 7.45, 46.65, 1 / 600, 120  # the base DEM: 0.2 degrees, 6" pixels
SMALL_PLAN = ["--quiet", "--generations", "1", "--population", "5"]
NO_VEHICLE = ["--timeout", "0.2", "--wait", "0", "--retries", "0", "--attempts", "1"]


# ----------------------------------------------------------------------------- cases


@dataclass
class Job:
    """One case: the command, where it runs, and what the contract checks on it."""

    surface: str
    index: int
    seed: int
    notes: list[str]
    argv: list[str]
    work: Path  # the case's folder (kept by pytest), the command's cwd
    watch: list[Path] = field(default_factory=list)  # unchanged on exit 2
    names: set[str] = field(default_factory=set)  # an exit-2 line names one of these
    expect: frozenset[int] = frozenset({0, 1, 2})
    nothing_written: bool = False  # the watched folders stay as they were, whatever the exit
    listeners: list[socket.socket] = field(default_factory=list)  # no connection may arrive
    canaries: list[Path] = field(default_factory=list)  # files no case may create


def seeds(surface: str, count: int) -> Iterator[tuple[int, random.Random]]:
    salt = zlib.crc32(surface.encode())
    for i in range(max(1, int(count * SCALE))):
        seed = SEED * 1_000_003 + salt + i
        yield i, random.Random(seed)


def case_seed(surface: str, index: int) -> int:
    return SEED * 1_000_003 + zlib.crc32(surface.encode()) + index


def snapshot(folder: Path) -> dict[str, tuple[Any, ...]]:
    """What each entry under `folder` is (links not followed): kind, size, device number,
    content (a digest; size and mtime only for files over 64 MB, the sparse ones)."""
    seen: dict[str, tuple[Any, ...]] = {}
    if not os.path.lexists(folder):
        return seen
    pending = [folder]
    while pending:
        here = pending.pop()
        info = os.lstat(here)
        key = str(here.relative_to(folder)) if here != folder else "."
        if stat.S_ISDIR(info.st_mode):
            seen[key] = ("dir", stat.S_IMODE(info.st_mode))
            with contextlib.suppress(OSError):  # a folder we may not list: its entry says so
                pending.extend(sorted(here.iterdir()))
        elif stat.S_ISLNK(info.st_mode):
            seen[key] = ("link", os.readlink(here))
        elif stat.S_ISREG(info.st_mode):
            if info.st_size > 64 * 1024 * 1024:
                seen[key] = ("file", info.st_size, info.st_mtime_ns)
            else:
                seen[key] = ("file", zlib.crc32(here.read_bytes()), info.st_size)
        else:
            seen[key] = ("special", stat.S_IFMT(info.st_mode), info.st_rdev)
    return seen


def verdict(job: Job, run: Isolated, before: list[dict[str, tuple[Any, ...]]]) -> str | None:
    """The first way `run` broke the contract, or None."""
    err = run.stderr
    last = next((line for line in reversed(err.splitlines()) if line.strip()), "")
    if run.hang:
        return f"hang: no exit within {CASE_TIMEOUT_S} s"
    if run.escaped:
        return f"escaped cli.main: {last[:160]}"
    assert run.code is not None
    if run.code < 0:
        return f"killed by signal {-run.code}"
    if "MemoryError" in err:
        return f"memory: exit {run.code}, {last[:160]}"
    if run.code not in job.expect:
        detail = last.split("internal error: ")[-1][:160] if run.code == 3 else last[:160]
        if job.nothing_written:
            detail += _changes(job, before)
        return f"exit {run.code}: {detail}"
    if "Traceback" in err:
        return f"a traceback on stderr (exit {run.code})"
    for sock in job.listeners:
        try:
            conn, _ = sock.accept()
        except BlockingIOError:
            continue
        conn.close()
        return f"connected to {sock.getsockname()} (a file made uavplan open the network)"
    for canary in job.canaries:
        if canary.exists():
            return f"created {canary.name} (a file ran code)"
    if run.code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        if len(lines) != 1:
            return f"exit 2 with {len(lines)} lines on stderr: {last[:120]}"
        if not any(name in lines[0] for name in job.names):
            return f"exit 2 naming none of {sorted(job.names)}: {lines[0][:160]}"
    if run.code == 2 or job.nothing_written:
        changes = _changes(job, before)
        if changes:
            return f"exit {run.code}{changes}"
    return None


def _changes(job: Job, before: list[dict[str, tuple[Any, ...]]]) -> str:
    """What changed in the watched folders: ' and changed NAME/: ...', or ''."""
    for folder, old in zip(job.watch, before, strict=True):
        new = snapshot(folder)
        if new != old:
            changed = sorted(set(new.items()) ^ set(old.items()), key=str)[:3]
            return f" and changed {folder.name}/: {changed}"
    return ""


def run_jobs(jobs: list[Job], *, timeout_s: float = CASE_TIMEOUT_S) -> list[str]:
    """Run every job (a few at once, each in its own folder); the report of each that
    broke the contract."""
    before = [[snapshot(folder) for folder in job.watch] for job in jobs]
    runs = run_isolated_many(
        [(job.argv, job.work) for job in jobs], timeout_s=timeout_s, parallel=PARALLEL
    )
    failures = []
    slowest = sorted(zip(runs, jobs, strict=True), key=lambda pair: -pair[0].seconds)[:5]
    print("slowest:", ", ".join(f"{j.surface} {j.index} {r.seconds:.1f} s" for r, j in slowest))
    exits = collections.Counter("hang" if r.hang else r.code for r in runs)
    print(f"{len(runs)} cases, exits {dict(exits)}, seed {SEED}")
    for job, run, old in zip(jobs, runs, before, strict=True):
        problem = verdict(job, run, old)
        for sock in job.listeners:
            sock.close()
        if problem is None:
            continue
        tail = " | ".join(run.stderr.strip().splitlines()[-3:])[-600:]
        failures.append(
            f"[{job.surface}] {problem}\n    uavplan {' '.join(job.argv)}\n"
            f"    in {job.work}; UAVPLAN_FUZZ_SEED={SEED}, case {job.surface} {job.index} "
            f"(seed {job.seed}); mutations: {'; '.join(job.notes)[:600]}\n    stderr: {tail}"
        )
    return failures


def report(failures: list[str], total: int) -> None:
    if failures:
        firsts = (re.sub(r"'?/\S+", "PATH", f.split("\n")[0]) for f in failures)
        classes = sorted({first.split(";")[0][:110] for first in firsts})
        pytest.fail(
            f"{len(failures)} of {total} cases broke the contract (seed {SEED}); classes:\n  "
            + "\n  ".join(classes)
            + "\n\n"
            + "\n".join(failures[:60]),
            pytrace=False,
        )


def listener() -> socket.socket:
    """A TCP socket on 127.0.0.1 that no file may make uavplan connect to."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(8)
    sock.setblocking(False)
    return sock


def url(sock: socket.socket, name: str = "dem.tif") -> str:
    return f"http://127.0.0.1:{sock.getsockname()[1]}/{name}"


def sparse(path: Path, size: int = TB) -> Path:
    with open(path, "wb") as handle:
        handle.truncate(size)
    return path


# ----------------------------------------------------------------------------- DEM


def plane(lon: Any, lat: Any) -> Any:
    return 800.0 + 2000.0 * (np.asarray(lon) - 7.5) + 3000.0 * (np.asarray(lat) - 46.5)


def write_tiff(path: Path, notes: list[str] | None = None, **over: Any) -> None:
    """A GeoTIFF over the geo scenario's home (heights a plane) with `over` in its
    header; data written only when it is small (a 10^5-wide one is a sparse file)."""
    fill = over.pop("fill", None)
    opts: dict[str, Any] = {
        "driver": "GTiff",
        "width": SIDE,
        "height": SIDE,
        "count": 1,
        "dtype": "float32",
        "crs": "EPSG:4326",
        "transform": Affine(RES, 0.0, WEST, 0.0, -RES, NORTH),
        "nodata": -9999.0,
        "SPARSE_OK": "TRUE",
    }
    opts.update(over)
    width, height, count = opts["width"], opts["height"], opts["count"]
    with rasterio.open(path, "w", **opts) as out:
        if width * height * count > 4_000_000:
            return
        lon = WEST + RES * (np.arange(width) + 0.5)
        lat = NORTH - RES * (np.arange(height) + 0.5)
        heights = plane(lon[None, :], lat[:, None])
        if fill is not None:
            what, value = fill
            if what == "all":
                heights[:] = value
            else:
                heights[::3, ::5] = value
        data = np.broadcast_to(heights, (count, height, width))
        with np.errstate(all="ignore"):
            out.write(data.astype(opts["dtype"]))


# fmt: off
DTYPES = (
    "uint8", "int8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float64",
    "complex64", "complex128",
)
# fmt: on
SIZES = (
    (1, 1),
    (2, 2),
    (1, 100_000),
    (100_000, 1),
    (100_000, 100_000),
    (65_536, 3),
    (46_341, 46_341),
)
TRANSFORMS = (
    Affine(0.0, 0.0, WEST, 0.0, 0.0, NORTH),
    Affine(RES, 0.0, WEST, 0.0, 0.0, NORTH),
    Affine(-RES, 0.0, WEST, 0.0, -RES, NORTH),
    Affine(RES, 0.0, WEST, 0.0, RES, NORTH - 0.2),  # south up
    Affine(1e6, 0.0, WEST, 0.0, -1e6, NORTH),
    Affine(1e-12, 0.0, WEST, 0.0, -1e-12, NORTH),
    Affine(RES, RES / 2, WEST, RES / 2, -RES, NORTH),  # rotated
    Affine(RES, 0.0, 1e10, 0.0, -RES, 1e10),
    Affine(RES, 0.0, 179.95, 0.0, -RES, NORTH),  # across the antimeridian
    Affine(RES, 0.0, WEST, 0.0, -RES, 90.1),
    Affine(1e300, 0.0, -1e300, 0.0, -1e300, 1e300),
)
CRSES = (
    None,
    "EPSG:3857",
    "EPSG:32632",
    "EPSG:4978",  # geocentric
    "EPSG:2056",
    "+proj=longlat +R=1 +no_defs",
    "+proj=geos +h=35785831 +lon_0=0 +sweep=y",
    "+proj=ortho +lat_0=90 +lon_0=0",
    'LOCAL_CS["arbitrary",UNIT["metre",1]]',
)


def _tiff_header(rng: random.Random, path: Path, notes: list[str]) -> None:
    over: dict[str, Any] = {}
    for _ in range(rng.randint(1, 3)):
        what = rng.choice(
            ("size", "dtype", "bands", "layout", "compress", "nodata", "values", "transform", "crs")
        )
        if what == "size":
            over["width"], over["height"] = rng.choice(SIZES)
        elif what == "dtype":
            over["dtype"] = rng.choice(DTYPES)
            over["nodata"] = None
        elif what == "bands":
            over["count"] = rng.choice((2, 3, 5, 200))
        elif what == "layout":
            if rng.random() < 0.5:
                size = rng.choice((16, 128, 4096))
                over.update(tiled=True, blockxsize=size, blockysize=size)
            else:
                over.update(tiled=False, blockysize=rng.choice((1, 7, SIDE)))
            over["interleave"] = rng.choice(("band", "pixel"))
        elif what == "compress":
            over["compress"] = rng.choice(("deflate", "lzw", "packbits", "zstd", "lzma", "lerc"))
        elif what == "nodata":
            over["nodata"] = rng.choice((math.nan, math.inf, -math.inf, 0.0, 3e38, None))
            if rng.random() < 0.5 and over["nodata"] is not None:
                over["fill"] = (rng.choice(("some", "all")), over["nodata"])
        elif what == "values":
            over["fill"] = (
                rng.choice(("some", "all")),
                rng.choice((math.nan, math.inf, -1e30, 1e30, 32767.0, -32768.0)),
            )
        elif what == "transform":
            over["transform"] = rng.choice(TRANSFORMS)
        else:
            over["crs"] = rng.choice(CRSES)
        notes.append(f"{what}: { ({k: v for k, v in over.items() if k != 'transform'})!r:.120}")
    if "transform" in over:
        notes.append(f"transform {tuple(over['transform'])[:6]}")
    try:
        write_tiff(path, **over)
    except Exception as exc:  # rasterio will not write that one: the plain file, noted
        notes.append(f"(writer refused: {type(exc).__name__}; a plain GeoTIFF instead)")
        path.unlink(missing_ok=True)
        write_tiff(path)


def _vrt(width: int, height: int, bands: str) -> str:
    return (
        f'<VRTDataset rasterXSize="{width}" rasterYSize="{height}"><SRS>EPSG:4326</SRS>'
        f"<GeoTransform>{WEST}, {RES}, 0, {NORTH}, 0, {-RES}</GeoTransform>{bands}</VRTDataset>"
    )


def _simple(source: str, band_type: str = "Float32") -> str:
    return (
        f'<VRTRasterBand dataType="{band_type}" band="1"><SimpleSource>'
        f'<SourceFilename relativeToVRT="0">{source}</SourceFilename>'
        f"<SourceBand>1</SourceBand></SimpleSource></VRTRasterBand>"
    )


def _dem_vrt(rng: random.Random, work: Path, job: Job) -> str:
    notes = job.notes
    tiff = work / "base.tif"
    write_tiff(tiff)
    what = rng.choice(("raw", "vsicurl", "vsicurl-direct", "nested", "loop", "huge", "python"))
    notes.append(what)
    if what == "raw":
        fifo = work / "pipe"
        os.mkfifo(fifo)
        target = rng.choice(
            ("/etc/passwd", "/dev/zero", str(fifo), str(sparse(work / "tb.bin")), "/proc/self/mem")
        )
        width = rng.choice((SIDE, 100_000))
        notes.append(f"raw band over {target}, {width} wide")
        band = (
            '<VRTRasterBand dataType="Float32" band="1" subClass="VRTRawRasterBand">'
            f'<SourceFilename relativeToVRT="0">{target}</SourceFilename><ImageOffset>0'
            f"</ImageOffset><PixelOffset>4</PixelOffset><LineOffset>{4 * width}</LineOffset>"
            "<ByteOrder>LSB</ByteOrder></VRTRasterBand>"
        )
        (work / "dem.vrt").write_text(_vrt(width, width, band))
        return "dem.vrt"
    if what in ("vsicurl", "vsicurl-direct"):
        sock = listener()
        job.listeners.append(sock)
        if what == "vsicurl-direct":
            return f"/vsicurl/{url(sock)}"
        (work / "dem.vrt").write_text(_vrt(SIDE, SIDE, _simple(f"/vsicurl/{url(sock)}")))
        return "dem.vrt"
    if what == "nested":
        depth = rng.choice((2, 30, 300))
        notes.append(f"{depth} deep")
        source = str(tiff)
        for level in range(depth):
            name = work / f"n{level}.vrt"
            name.write_text(_vrt(SIDE, SIDE, _simple(source)))
            source = str(name)
        return Path(source).name
    if what == "loop":
        (work / "a.vrt").write_text(_vrt(SIDE, SIDE, _simple(str(work / "b.vrt"))))
        (work / "b.vrt").write_text(
            _vrt(SIDE, SIDE, _simple(str(work / rng.choice("ab")) + ".vrt"))
        )
        return "a.vrt"
    if what == "huge":
        size = rng.choice((10**6, 10**9, 2**31 - 1))
        notes.append(f"{size} wide")
        (work / "dem.vrt").write_text(_vrt(size, size, _simple(str(tiff))))
        return "dem.vrt"
    canary = work / "PWNED"
    job.canaries.append(canary)
    code = f"import pathlib\ndef f(*a, **k):\n    pathlib.Path({str(canary)!r}).touch()\n"
    band = (
        '<VRTRasterBand dataType="Float32" band="1" subClass="VRTDerivedRasterBand">'
        "<PixelFunctionType>f</PixelFunctionType><PixelFunctionLanguage>Python"
        f"</PixelFunctionLanguage><PixelFunctionCode><![CDATA[{code}]]></PixelFunctionCode>"
        f'<SimpleSource><SourceFilename relativeToVRT="0">{tiff}</SourceFilename>'
        "<SourceBand>1</SourceBand></SimpleSource></VRTRasterBand>"
    )
    (work / "dem.vrt").write_text(_vrt(SIDE, SIDE, band))
    return "dem.vrt"


# fmt: off
HGT_NAMES = (
    "N46E007.hgt", "N46E007.HGT", "n46e007.hgt", "N91E007.hgt", "S46W007.hgt", "N46E007", "X.hgt",
    "N46E007.hgt.gz", "N46E0077.hgt", "N46E007.hgt.",
)
# fmt: on
# fmt: off
HGT_SIZES = (
    1201 * 1201 * 2, 3601 * 3601 * 2, 1201 * 1201 * 2 - 1, 1201 * 1201 * 2 + 2, 0, 2,
    1201 * 1201 * 4, 1800 * 1800 * 2,
)
# fmt: on


def _dem_hgt(rng: random.Random, work: Path, notes: list[str]) -> str:
    name, size = rng.choice(HGT_NAMES), rng.choice(HGT_SIZES)
    notes.append(f"{name}, {size} bytes")
    values = np.frombuffer(rng.randbytes(size - size % 2), dtype=">i2").copy()
    if rng.random() < 0.5:  # mostly plausible heights, some voids
        values = (values % 2000 + 500).astype(">i2")
        values[:: rng.choice((7, 1000))] = -32768
    raw = values.tobytes() + (b"\x00" if size % 2 else b"")
    (work / name).write_bytes(raw)
    return name


def geo_scenario(**over: Any) -> dict[str, Any]:
    """A scenario over the base DEM (the take-off off: the DEM and zone cases aim at files)."""
    return scenario_dict("dem.tif", **over)


def write_yaml(path: Path, data: Any) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def dem_job(index: int, rng: random.Random, root: Path) -> Job:
    work = root / f"dem-{index}"
    work.mkdir()
    (work / "out").mkdir()
    job = Job("dem", index, case_seed("dem", index), [], [], work)
    family = rng.choice(("header", "header", "header", "bytes", "bytes", "vrt", "vrt", "hgt"))
    job.notes.append(family)
    if family == "header":
        _tiff_header(rng, work / "dem.tif", job.notes)
        ref = "dem.tif"
    elif family == "bytes":
        write_tiff(work / "clean.tif", compress=rng.choice((None, "deflate")))
        raw = mutate_bytes(rng, (work / "clean.tif").read_bytes(), job.notes)
        (work / "dem.tif").write_bytes(raw)
        ref = "dem.tif"
    elif family == "vrt":
        ref = _dem_vrt(rng, work, job)
    else:
        ref = _dem_hgt(rng, work, job.notes)
    terrain: dict[str, Any] = {"dem": ref}
    if rng.random() < 0.3:
        terrain["dem_voids"] = "fill"
        job.notes.append("dem_voids: fill")
    write_yaml(work / "s.yaml", geo_scenario(terrain=terrain))
    job.argv = ["plan", "s.yaml", "--out", "out", *SMALL_PLAN]
    job.watch, job.names = [work / "out"], {"s.yaml", Path(ref).name}
    return job


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_mutated_dems_keep_the_contract(tmp_path: Path) -> None:
    jobs = [dem_job(i, rng, tmp_path) for i, rng in seeds("dem", 30)]
    report(run_jobs(jobs), len(jobs))


# ----------------------------------------------------------------------------- zones


def lonlat(east_m: float, north_m: float) -> list[float]:
    """A point `east_m`, `north_m` from the zone field's home (46.55 N, 7.55 E), flat."""
    return [
        7.55 + east_m / (111_320.0 * math.cos(math.radians(46.55))),
        46.55 + north_m / 111_320.0,
    ]


def box(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [lonlat(x0, y0), lonlat(x1, y0), lonlat(x1, y1), lonlat(x0, y1), lonlat(x0, y0)]


BASE_ZONES: dict[str, Any] = {
    "type": "FeatureCollection",
    "features": [
        {
            "type": "Feature",
            "properties": {"name": "box", "kind": "no_fly", "ceiling_m": 1500},
            "geometry": {"type": "Polygon", "coordinates": [box(2500, -500, 3500, 500)]},
        },
        {
            "type": "Feature",
            "properties": {"name": "radar", "kind": "threat", "level": 5, "radius_m": 400},
            "geometry": {"type": "Point", "coordinates": lonlat(1000, 2500)},
        },
    ],
}


def _circle(n: int, lon: float, lat: float, r_deg: float) -> list[list[float]]:
    ring = [
        [lon + r_deg * math.cos(2 * math.pi * k / n), lat + r_deg * math.sin(2 * math.pi * k / n)]
        for k in range(n)
    ]
    return [*ring, ring[0]]


def special_geometries(rng: random.Random, notes: list[str]) -> Any:
    """A geometry (as JSON-ready data) of one hostile shape."""
    # fmt: off
    what = rng.choice(
        (
            "degenerate", "zero-area", "self-crossing", "antipodal", "antimeridian", "polar",
            "vertices", "out-of-range", "nan-strings", "unclosed", "hole-outside", "many-parts",
            "collection", "empty", "dict-coordinates", "3d-nan",
        )
    )
    # fmt: on
    notes.append(what)
    poly = box(1000, 1000, 2000, 2000)
    if what == "degenerate":
        ring: Any = rng.choice((poly[:1], poly[:2], [poly[0]] * 4, []))
    elif what == "zero-area":
        ring = [poly[0], poly[1], [2 * poly[1][0] - poly[0][0], poly[0][1]], poly[0]]
    elif what == "self-crossing":
        ring = [poly[0], poly[2], poly[1], poly[3], poly[0]]
    elif what == "antipodal":
        ring = [[lon - 180.0, -lat] for lon, lat in poly]
    elif what == "antimeridian":
        ring = [[179.9, 46.5], [-179.9, 46.5], [-179.9, 46.6], [179.9, 46.6], [179.9, 46.5]]
    elif what == "polar":
        ring = [[lon, 89.99] for lon in (-180.0, -90.0, 0.0, 90.0, 180.0)]
    elif what == "vertices":
        count = rng.choice((10_000, 100_000, 1_000_000))
        notes.append(f"{count} vertices")
        ring = _circle(count, 7.56, 46.56, 0.005)
    elif what == "out-of-range":
        bad = rng.choice(([91.0, 46.5], [7.5, 181.0], [1e308, 1e308], [-1e300, 0.0], [7.5]))
        ring = [*poly[:2], bad, *poly[2:]]
    elif what == "nan-strings":
        ring = [[rng.choice(("NaN", "nan", "inf", "-Infinity", "7.5", "")), lat] for _, lat in poly]
    elif what == "unclosed":
        ring = poly[:-1]
    elif what == "hole-outside":
        return {"type": "Polygon", "coordinates": [poly, box(5000, 5000, 6000, 6000)]}
    elif what == "many-parts":
        parts = [
            [box(1000 + k, 1000, 1000.5 + k, 1000.5)] for k in range(rng.choice((100, 20_000)))
        ]
        return {"type": "MultiPolygon", "coordinates": parts}
    elif what == "collection":
        inner: Any = {"type": "Polygon", "coordinates": [poly]}
        for _ in range(rng.choice((2, 200))):
            inner = {"type": "GeometryCollection", "geometries": [inner]}
        return inner
    elif what == "empty":
        return rng.choice(({"type": "Polygon", "coordinates": []}, None, {}, {"type": "Polygon"}))
    elif what == "dict-coordinates":
        return {"type": "Polygon", "coordinates": {"0": poly}}
    else:
        ring = [[lon, lat, math.nan] for lon, lat in poly]
    return {"type": rng.choice(("Polygon", "LineString", "MultiPoint")), "coordinates": [ring]}


def geojson_text(rng: random.Random, notes: list[str]) -> bytes:
    family = rng.choice(("tree", "tree", "geometry", "geometry", "bytes", "deep", "digits"))
    notes.append(family)
    data = copy.deepcopy(BASE_ZONES)
    if family == "tree":
        return json.dumps(mutate_tree(rng, data, notes)).encode()
    if family == "geometry":
        data["features"][rng.randrange(2)]["geometry"] = special_geometries(rng, notes)
        return json.dumps(data).encode()
    if family == "bytes":
        return mutate_bytes(rng, json.dumps(data).encode(), notes)
    if family == "deep":
        depth = rng.choice((1000, 100_000))
        where = rng.choice(("coordinates", "properties", "top"))
        notes.append(f"{where} nested {depth} deep")
        if where == "top":
            return b"[" * depth + b"]" * depth
        nested = (
            ("[" * depth + "]" * depth)
            if where == "coordinates"
            else '{"a":' * depth + "1" + "}" * depth
        )
        text = json.dumps(data)
        key = '"coordinates": ' if where == "coordinates" else '"properties": '
        start = text.index(key) + len(key)
        end = text.index("]]]", start) + 3 if where == "coordinates" else text.index("}", start) + 1
        return (text[:start] + nested + text[end:]).encode()
    digits = rng.choice(("1" + "0" * 5000, "0." + "0" * 5000 + "1", "7." + "5" * 5000, "1e5000"))
    notes.append(f"a {len(digits)}-character number")
    text = json.dumps(data)
    at = text.index("[[[") + 3
    return (text[:at] + f"[{digits}, 46.55], " + text[at:]).encode()


KML_HEAD = '<?xml version="1.0" encoding="UTF-8"?>\n'


def _kml(placemarks: str, doctype: str = "") -> str:
    return (
        f'{KML_HEAD}{doctype}<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
        f"{placemarks}</Document></kml>"
    )


def _placemark(coords: str, name: str = "box", data: str = "") -> str:
    return (
        f"<Placemark><name>{name}</name><ExtendedData>{data}</ExtendedData><Polygon>"
        f"<outerBoundaryIs><LinearRing><coordinates>{coords}</coordinates></LinearRing>"
        "</outerBoundaryIs></Polygon></Placemark>"
    )


def _coords(ring: list[list[Any]]) -> str:
    return " ".join(",".join(str(c) for c in point) for point in ring)


def kml_text(rng: random.Random, job: Job) -> bytes:
    notes = job.notes
    # fmt: off
    what = rng.choice(
        (
            "laughs", "external-file", "external-http", "parameter-entity", "nesting", "coords",
            "vertices", "bytes", "encoding", "data",
        )
    )
    # fmt: on
    notes.append(f"kml {what}")
    ring = box(1000, 1000, 2000, 2000)
    plain = _placemark(_coords(ring))
    if what == "laughs":
        ents = '<!ENTITY a0 "lol">' + "".join(
            f'<!ENTITY a{k} "{f"&a{k - 1};" * 10}">' for k in range(1, 10)
        )
        return _kml(_placemark(_coords(ring), name="&a9;"), f"<!DOCTYPE kml [{ents}]>").encode()
    if what in ("external-file", "external-http"):
        if what == "external-http":
            sock = listener()
            job.listeners.append(sock)
            target = url(sock, "x.xml")
        else:
            target = "file:///etc/passwd"
        doctype = f'<!DOCTYPE kml [<!ENTITY x SYSTEM "{target}">]>'
        return _kml(_placemark(_coords(ring), name="&x;"), doctype).encode()
    if what == "parameter-entity":
        sock = listener()
        job.listeners.append(sock)
        doctype = f'<!DOCTYPE kml [<!ENTITY % p SYSTEM "{url(sock, "p.dtd")}"> %p;]>'
        return _kml(plain, doctype).encode()
    if what == "nesting":
        depth = rng.choice((1000, 100_000))
        notes.append(f"{depth} Folders deep")
        return _kml("<Folder>" * depth + plain + "</Folder>" * depth).encode()
    if what == "coords":
        # fmt: off
        bad = rng.choice(
            (
                ",,,", "1e999,0", "nan,nan", "inf,46.5", "7.5", "7.5,46.5,0,0,0", "  \n\t ",
                "0x10,0x10", "7.5;46.5", "1" + "0" * 5000 + ",46.5",
            )
        )
        # fmt: on
        notes.append(f"coordinate {bad[:30]!r}")
        return _kml(_placemark(_coords(ring[:2]) + f" {bad} " + _coords(ring[2:]))).encode()
    if what == "vertices":
        count = rng.choice((10_000, 1_000_000))
        notes.append(f"{count} vertices")
        return _kml(_placemark(_coords(_circle(count, 7.56, 46.56, 0.005)))).encode()
    if what == "bytes":
        return mutate_bytes(rng, _kml(plain).encode(), notes)
    if what == "encoding":
        text = _kml(_placemark(_coords(ring), name="Zürich"))
        encoding = rng.choice(("utf-16", "latin-1", "utf-32"))
        notes.append(encoding)
        if rng.random() < 0.5:
            return text.encode(encoding, errors="replace")
        return text.replace("UTF-8", encoding.upper()).encode()
    key, value = rng.choice(
        (
            ("kind", "unknown"),
            ("level", "1e308"),
            ("level", "nan"),
            ("ceiling_m", "-1e9"),
            ("radius_m", "inf"),
            ("kind", ""),
            ("level", "1" + "0" * 5000),
        )
    )
    notes.append(f"{key} = {value[:20]}")
    data = f'<Data name="{key}"><value>{value}</value></Data>'
    return _kml(_placemark(_coords(ring), data=data)).encode()


def zones_job(index: int, rng: random.Random, root: Path) -> Job:
    work = root / f"zones-{index}"
    work.mkdir()
    (work / "out").mkdir()
    job = Job("zones", index, case_seed("zones", index), [], [], work)
    if rng.random() < 0.3:
        name, raw = "z.kml", kml_text(rng, job)
    else:
        name, raw = "z.geojson", geojson_text(rng, job.notes)
    (work / name).write_bytes(raw)
    write_yaml(work / "s.yaml", zones_field("zones", zones=name))
    job.argv = ["plan", "s.yaml", "--out", "out", *SMALL_PLAN]
    job.watch, job.names = [work / "out"], {"s.yaml", name}
    return job


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_mutated_zone_files_keep_the_contract(tmp_path: Path) -> None:
    jobs = [zones_job(i, rng, tmp_path) for i, rng in seeds("zones", 30)]
    report(run_jobs(jobs), len(jobs))


# ------------------------------------------------------------ the run folder all share


@pytest.fixture(scope="module", autouse=True)
def warm(tmp_path_factory: pytest.TempPathFactory) -> None:
    """Plan and check once in this interpreter, so that the compiled kernels (numba) are
    loaded before the cases fork: each child then costs what its case computes."""
    from mission_planner import cli

    folder = tmp_path_factory.mktemp("warm")
    write_tiff(folder / "dem.tif")
    (folder / "z.geojson").write_text(json.dumps(BASE_ZONES))
    scenario = write_yaml(folder / "s.yaml", geo_scenario(zones="z.geojson"))
    out = folder / "out"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        cli.main(["plan", str(scenario), "--out", str(out), *SMALL_PLAN])
        cli.main(["check", str(out / "plan.json")])


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One `uavplan run` over a DEM with zones: plan.json (its zones, home, DEM reference
    and waypoints), the mission files and mission.param, validation.json, flight.csv."""
    folder = tmp_path_factory.mktemp("base")
    write_tiff(folder / "dem.tif")
    (folder / "z.geojson").write_text(json.dumps(BASE_ZONES))
    write_yaml(folder / "s.yaml", geo_scenario(zones="z.geojson"))
    argv = ["run", "s.yaml", "--out", "run", "--quiet", "--generations", "20"]
    (done,) = run_isolated_many([(argv, folder)], timeout_s=900)
    assert done.code in (0, 1), done.stderr
    for name in ("plan.json", "mission.plan", "mission.param", "validation.json", "flight.csv"):
        assert (folder / "run" / name).is_file(), (name, done.stderr)
    return folder


def copy_base(base: Path, work: Path, *names: str) -> None:
    """The base files (and the scenario's DEM and zones beside them) into `work`."""
    for name in ("dem.tif", "z.geojson", "s.yaml"):
        (work / name).write_bytes((base / name).read_bytes())
    for name in names:
        (work / name).write_bytes((base / "run" / name).read_bytes())


# --------------------------------------------------------------- plan.json geography

# fmt: off
GEO_KEYS = (
    "zones", "home", "dem", "waypoints", "frame", "terrain", "latitude_deg", "longitude_deg",
    "altitude_m", "scenario",
)
# fmt: on
# fmt: off
GEO_HOSTILE = (
    *HOSTILE, "46.55", "7.55", "1e308", "NaN", "-0", True, 1e308, 10**30, 5e-324, "/dev/zero",
    "../../../../etc/passwd", "pipe", "/proc/self/mem", "z.kml",
)
# fmt: on


def _spots(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, Any, tuple[Any, ...]]]:
    if isinstance(node, dict):
        for key, value in node.items():
            yield node, key, (*path, key)
            yield from _spots(value, (*path, key))
    elif isinstance(node, list):
        for k, value in enumerate(node[:50]):
            yield node, k, (*path, k)
            yield from _spots(value, (*path, k))


def mutate_geography(rng: random.Random, data: Any, notes: list[str]) -> Any:
    data = copy.deepcopy(data)
    spots = [
        s for s in _spots(data) if any(g in k for k in s[2] if isinstance(k, str) for g in GEO_KEYS)
    ]
    for container, key, path in rng.sample(spots, min(len(spots), rng.randint(1, 3))):
        old = container[key]
        if isinstance(old, int | float) and not isinstance(old, bool) and rng.random() < 0.3:
            value: Any = rng.choice((str(old), -old, old * 1e12, old + 360, old * 1.0000001))
        else:
            value = copy.deepcopy(rng.choice(GEO_HOSTILE))
        container[key] = value
        notes.append(f"{'.'.join(map(str, path))} = {value!r:.40}")
    return data


PLAN_COMMANDS: tuple[tuple[str, ...], ...] = (
    ("check", "plan.json"),
    ("check", "plan.json", "--scenario", "s.yaml"),
    ("export", "plan.json", "--out", "out/x.plan"),
    ("export", "plan.json", "--out", "out/x.waypoints"),
    ("export", "plan.json", "--out", "out/x.kml"),
    ("export", "plan.json", "--out", "out/x.geojson"),
    ("export", "plan.json", "--out", "out/x.plan", "--frame", "terrain"),
)


def plan_json_job(index: int, rng: random.Random, root: Path, base: Path) -> Job:
    work = root / f"plan-{index}"
    work.mkdir()
    (work / "out").mkdir()
    copy_base(base, work)
    os.mkfifo(work / "pipe")
    job = Job("plan.json", index, case_seed("plan.json", index), [], [], work)
    data = json.loads((base / "run" / "plan.json").read_text())
    (work / "plan.json").write_text(json.dumps(mutate_geography(rng, data, job.notes)))
    job.argv = list(rng.choice(PLAN_COMMANDS))
    job.watch, job.names = [work / "out"], {"plan.json", "s.yaml", "dem.tif", "z.geojson"}
    return job


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_plan_json_geography_keeps_the_contract(tmp_path: Path, base: Path) -> None:
    jobs = [plan_json_job(i, rng, tmp_path, base) for i, rng in seeds("plan.json", 30)]
    report(run_jobs(jobs), len(jobs))


# ------------------------------------------------- take-off, ending, vehicle settings

# Each field with the values at and around its documented bounds (docs/limits.md, the
# scenario's schema), and the ones nothing documents: zero, negative, huge, tiny, NaN.
EXTREMES = (0, -1, -0.0, 1e-9, 5e-324, 1e308, 1e15, math.nan, math.inf, "12", True, None)
SETTINGS: dict[str, tuple[Any, ...]] = {
    "mission.takeoff.enabled": (True, False, 1, "yes"),
    "mission.takeoff.altitude_m": (1e-6, 0.5, 100_000, 100_000.001, 99_999),
    "mission.takeoff.pitch_deg": (0, 45, 45.0001, 1e-9),
    "mission.takeoff.heading_deg": (0, 359.9999999, 360, -1e-9, 180),
    "mission.takeoff.climb_deg": (1e-9, 59.999, 60, 0.01),
    "mission.end.radius_m": (1e-9, 0.5, 100_000, 100_000.1, 99_999.9),
    "mission.end.turns": (1e-9, 10_000, 10_000.1, 0.001),
    "mission.end.approach_distance_m": (1e-9, 0.5, 100_000, 100_001),
    "mission.end.approach_altitude_m": (1e-9, 100_000, 100_000.5),
    "mission.end.heading_deg": (0, 359.9999999, 360),
    "mission.acceptance_radius_m": (1e-9, 0.01, 10_000, 10_000.1, 9_999.9),
    "vehicle.cruise_speed_m_s": (1, 0.999, 150, 150.1),
    "vehicle.max_bank_deg": (0.01, 79.9999, 80),
    "vehicle.max_turn_deg": (0.01, 180, 180.1),
    "vehicle.max_climb_deg": (0.01, 59.9999, 60),
    "vehicle.max_dive_deg": (0.01, 59.9999),
    "vehicle.min_agl_m": (0, 1e5, 1e9),
    "vehicle.max_altitude_m": (-1000, 100_000, 100_001, -1001),
    "vehicle.threat_margin_m": (0, 1e6, 1e9),
    "vehicle.agl_margin_m": (0, 1000, 1000.1),
}


def _set(data: dict[str, Any], dotted: str, value: Any) -> None:
    *parents, leaf = dotted.split(".")
    node = data
    for key in parents:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[leaf] = value


def settings_job(index: int, rng: random.Random, root: Path) -> Job:
    work = root / f"settings-{index}"
    work.mkdir()
    (work / "out").mkdir()
    job = Job("settings", index, case_seed("settings", index), [], [], work)
    data = paper_data()
    behaviour = rng.choice(("loiter", "land", "rtl", "loiter", "land"))
    _set(data, "mission.end.behaviour", behaviour)
    job.notes.append(f"end {behaviour}")
    for name in rng.sample(list(SETTINGS), rng.randint(1, 3)):
        if name.startswith("mission.end.") and rng.random() < 0.8:
            wanted = {
                "loiter": ("radius_m", "turns"),
                "land": ("approach_distance_m", "approach_altitude_m", "heading_deg"),
            }.get(behaviour, ())
            if wanted:
                name = f"mission.end.{rng.choice(wanted)}"
        value = rng.choice(SETTINGS[name] * 2 + EXTREMES)
        _set(data, name, value)
        job.notes.append(f"{name} = {value!r}")
    write_yaml(work / "s.yaml", data)
    job.argv = ["plan", "s.yaml", "--out", "out", *SMALL_PLAN]
    job.watch, job.names = [work / "out"], {"s.yaml"}
    return job


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_takeoff_ending_and_vehicle_settings_keep_the_contract(tmp_path: Path) -> None:
    jobs = [settings_job(i, rng, tmp_path) for i, rng in seeds("settings", 24)]
    report(run_jobs(jobs), len(jobs))


# ----------------------------------------------------------------------------- .param

# fmt: off
PARAM_VALUES = (
    "4_5", "1e-50", "-1e3", "nan", "NaN", "inf", "-inf", "1e39", "3.5e38", "0x10", "１２", "1,5",
    "", " ", "1e", "--1", "+5", "1_000", "٣", "1e-45", "0b1", "True",
)
# fmt: on
# fmt: off
PARAM_NAMES = (
    "", "A" * 17, "A" * 16, "NAME WITH SPACE", "Ünïcode", "A\x00B", "#", "1ABC", "a-b",
    "TKOFF_ALT,", "X" * 1000,
)
# fmt: on


def mutate_params(rng: random.Random, text: str, notes: list[str]) -> bytes:
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        what = rng.choice(("value", "value", "name", "long", "many", "separator", "bytes", "dup"))
        k = rng.randrange(len(lines)) if lines else 0
        if what == "value" and lines:
            name = lines[k].replace("\t", ",").split(",")[0]
            value = rng.choice(PARAM_VALUES)
            lines[k] = f"{name},{value}"
            notes.append(f"{name} = {value!r}")
        elif what == "name" and lines:
            name = rng.choice(PARAM_NAMES)
            lines[k] = f"{name},1"
            notes.append(f"name {name[:20]!r}")
        elif what == "long":
            lines.insert(k, "A" * rng.choice((10_000, 1_000_000)) + ",1")
            notes.append("a long line")
        elif what == "many":
            lines += [f"P{n % 10000},{n}" for n in range(rng.choice((10_000, 200_000)))]
            notes.append("many lines")
        elif what == "separator" and lines:
            lines[k] = lines[k].replace(",", rng.choice(("\t", " ", ";", ",,", "=")), 1)
            notes.append("separator changed")
        elif what == "dup" and lines:
            lines.append(lines[k].split(",")[0] + ",7")
            notes.append("a name twice")
        else:
            return mutate_bytes(rng, "\n".join(lines).encode(), notes)
    return "\n".join(lines).encode()


def params_job(index: int, rng: random.Random, root: Path, base: Path) -> Job:
    work = root / f"params-{index}"
    work.mkdir()
    copy_base(base, work, "mission.plan", "mission.param")
    job = Job("param", index, case_seed("param", index), [], [], work)
    raw = mutate_params(rng, (work / "mission.param").read_text(), job.notes)
    (work / "mission.param").write_bytes(raw)
    closed = listener()  # nobody answers: a file that passes is exit 1, no vehicle
    port = closed.getsockname()[1]
    closed.close()
    link = ["--connect", f"udpout:127.0.0.1:{port}", *NO_VEHICLE]
    if rng.random() < 0.5:
        job.argv = ["params", "set", "--file", "mission.param", *link]
    else:
        job.argv = ["upload", "mission.plan", "--apply-params", *link]
    job.watch, job.names = [work], {"mission.param"}
    return job


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_mutated_param_files_keep_the_contract(tmp_path: Path, base: Path) -> None:
    jobs = [params_job(i, rng, tmp_path, base) for i, rng in seeds("param", 24)]
    report(run_jobs(jobs), len(jobs))


# ----------------------------------------------------------------------------- report


def report_job(index: int, rng: random.Random, root: Path, base: Path) -> Job:
    work = root / f"report-{index}"
    work.mkdir()
    folder = work / "run"
    folder.mkdir()
    names = ("plan.json", "validation.json", "flight.csv")
    for name in names:
        (folder / name).write_bytes((base / "run" / name).read_bytes())
    copy_base(base, work)
    job = Job("report", index, case_seed("report", index), [], [], work)
    name = rng.choice(names)
    target = folder / name
    what = rng.choice(("tree", "tree", "bytes", "binary", "truncated", "huge", "absent"))
    job.notes.append(f"{name}: {what}")
    raw = target.read_bytes()
    if what == "tree" and name == "flight.csv":
        rows = [line.split(",") for line in raw.decode().splitlines()]
        rows = mutate_tree(rng, rows, job.notes)
        text = "\n".join(",".join(map(str, r)) if isinstance(r, list) else str(r) for r in rows)
        target.write_text(text)
    elif what == "tree":
        target.write_text(json.dumps(mutate_tree(rng, json.loads(raw), job.notes)))
    elif what == "bytes":
        target.write_bytes(mutate_bytes(rng, raw, job.notes))
    elif what == "binary":
        target.write_bytes(rng.randbytes(rng.choice((10, 100_000))))
    elif what == "truncated":
        target.write_bytes(raw[: rng.randrange(len(raw))])
    elif what == "huge":
        sparse(target, rng.choice((TB, 200 * 1024 * 1024)))
        job.notes.append("sparse")
    else:
        target.unlink()
    job.argv = ["report", "run", "--quiet"]
    job.watch, job.names = [folder], {name, "run"}
    return job


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_mutated_report_folders_keep_the_contract(tmp_path: Path, base: Path) -> None:
    jobs = [report_job(i, rng, tmp_path, base) for i, rng in seeds("report", 24)]
    report(run_jobs(jobs), len(jobs))


# ------------------------------------------------ what a path names, for every input

ODD_KINDS = ("fifo", "chardev", "directory", "loop", "dangling", "empty", "sparse")


def make_odd(path: Path, kind: str) -> None:
    """Put a `kind` where a file is expected: a FIFO nobody writes, /dev/null's device
    node, a directory, a link to itself, a link to nothing, an empty or a 1 TB sparse file."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    path.unlink(missing_ok=True)
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "chardev":
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    elif kind == "directory":
        path.mkdir()
    elif kind == "loop":
        path.symlink_to(path.name)
    elif kind == "dangling":
        path.symlink_to("nowhere-at-all")
    elif kind == "empty":
        path.write_bytes(b"")
    else:
        sparse(path)


# input label: (the file that is odd, the command); the base files are in the folder.
INPUTS: dict[str, tuple[str, list[str]]] = {
    "plan scenario": ("s.yaml", ["plan", "s.yaml", "--out", "out", *SMALL_PLAN]),
    "run scenario": ("s.yaml", ["run", "s.yaml", "--out", "out", *SMALL_PLAN]),
    "batch scenario": (
        "s.yaml",
        ["batch", "s.yaml", "--out", "out", "--quiet", "--generations", "1", "--population", "5"],
    ),
    "compare scenario": (
        "s.yaml",
        [
            "compare",
            "s.yaml",
            "--seeds",
            "1",
            "--generations",
            "1",
            "--out",
            "out",
            "--no-figures",
            "--quiet",
        ],
    ),
    "check --scenario": ("s.yaml", ["check", "plan.json", "--scenario", "s.yaml"]),
    "validate --scenario": (
        "s.yaml",
        ["validate", "mission.plan", "--scenario", "s.yaml", "--out", "out", "--quiet"],
    ),
    "terrain.dem": ("dem.tif", ["plan", "s.yaml", "--out", "out", *SMALL_PLAN]),
    "zones": ("z.geojson", ["plan", "s.yaml", "--out", "out", *SMALL_PLAN]),
    "terrain.grid.file": ("grid.csv", ["plan", "g.yaml", "--out", "out", *SMALL_PLAN]),
    "inspect .plan": ("mission.plan", ["inspect", "mission.plan"]),
    "inspect .waypoints": ("mission.waypoints", ["inspect", "mission.waypoints"]),
    "validate mission": (
        "mission.plan",
        ["validate", "mission.plan", "--scenario", "s.yaml", "--out", "out", "--quiet"],
    ),
    "upload mission": (
        "mission.plan",
        [
            "upload",
            "mission.plan",
            "--ignore-params",
            "--connect",
            "udpout:127.0.0.1:9",
            *NO_VEHICLE,
        ],
    ),
    "check plan.json": ("plan.json", ["check", "plan.json"]),
    "export plan.json": ("plan.json", ["export", "plan.json", "--out", "out/x.plan"]),
    "validate --plan": (
        "p.json",
        [
            "validate",
            "mission.plan",
            "--scenario",
            "s.yaml",
            "--plan",
            "p.json",
            "--out",
            "out",
            "--quiet",
        ],
    ),
    "params set --file": (
        "mission.param",
        [
            "params",
            "set",
            "--file",
            "mission.param",
            "--connect",
            "udpout:127.0.0.1:9",
            *NO_VEHICLE,
        ],
    ),
    "upload --params": (
        "mission.param",
        [
            "upload",
            "mission.plan",
            "--apply-params",
            "--connect",
            "udpout:127.0.0.1:9",
            *NO_VEHICLE,
        ],
    ),
    "report plan.json": ("out/plan.json", ["report", "out", "--quiet"]),
    "report validation.json": ("out/validation.json", ["report", "out", "--quiet"]),
    "report flight.csv": ("out/flight.csv", ["report", "out", "--quiet"]),
    "report folder": ("out", ["report", "out", "--quiet"]),
    "plan.json's DEM": ("dem.tif", ["check", "plan.json"]),
    "export --frame terrain's DEM": (
        "dem.tif",
        ["export", "plan.json", "--out", "out/x.plan", "--frame", "terrain"],
    ),
}
# fmt: off
SLOW_INPUTS = (
    "run scenario", "validate --scenario", "validate mission", "validate --plan",
    "compare scenario", "batch scenario",
)
# fmt: on


def odd_input_job(label: str, kind: str, index: int, root: Path, base: Path) -> Job:
    work = root / f"odd-{index}"
    work.mkdir()
    copy_base(base, work, "plan.json", "mission.plan", "mission.waypoints", "mission.param")
    (work / "p.json").write_bytes((work / "plan.json").read_bytes())
    out = work / "out"
    out.mkdir()
    for name in ("plan.json", "validation.json", "flight.csv"):
        (out / name).write_bytes((base / "run" / name).read_bytes())
    grid = geo_scenario(terrain={"grid": {"spacing": 100, "file": "grid.csv"}})
    write_yaml(work / "g.yaml", grid)
    (work / "grid.csv").write_text("\n".join(",".join(["900"] * 10) for _ in range(10)))
    odd, argv = INPUTS[label]
    if label == "plan.json's DEM" or label.startswith("export --frame"):
        # plan.json names its DEM by absolute path: point it at this folder's
        data = json.loads((work / "plan.json").read_text())
        text = json.dumps(data).replace(str(base / "dem.tif"), str(work / "dem.tif"))
        (work / "plan.json").write_text(text)
    make_odd(work / odd, kind)
    job = Job(f"{kind} as {label}", index, 0, [f"{odd} is {kind}"], argv, work)
    watch = out if label != "report folder" else work
    job.watch, job.names = [watch], {Path(odd).name, "s.yaml", "g.yaml", "plan.json"}
    return job


def can_make_devices() -> bool:
    """Whether this process may make a device node (root, outside a user namespace)."""
    with tempfile.TemporaryDirectory() as folder:
        try:
            os.mknod(Path(folder) / "null", stat.S_IFCHR | 0o666, os.makedev(1, 3))
        except OSError:
            return False
    return True


def _odd_cases(slow: bool) -> list[tuple[str, str]]:
    kinds = [k for k in ODD_KINDS if k != "chardev" or can_make_devices()]
    return [(label, kind) for label in INPUTS for kind in kinds if (label in SLOW_INPUTS) == slow]


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_every_input_refuses_what_is_not_a_regular_file(tmp_path: Path, base: Path) -> None:
    jobs = [
        odd_input_job(label, kind, i, tmp_path, base)
        for i, (label, kind) in enumerate(_odd_cases(slow=False))
    ]
    report(run_jobs(jobs), len(jobs))


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_every_input_of_the_slow_commands_refuses_what_is_not_a_regular_file(
    tmp_path: Path, base: Path
) -> None:
    jobs = [
        odd_input_job(label, kind, i, tmp_path, base)
        for i, (label, kind) in enumerate(_odd_cases(slow=True))
    ]
    report(run_jobs(jobs), len(jobs))


# ------------------------------------------------------------- hostile output targets

# command label: (argv with {OUT} for the target, the target is a file or a folder, the
# name it writes in a folder)
OUTPUTS: dict[str, tuple[list[str], str, str]] = {
    "export": (["export", "plan.json", "--out", "{OUT}"], "file", ""),
    "plan": (["plan", "s.yaml", "--out", "{OUT}", *SMALL_PLAN], "dir", "plan.json"),
    "report": (["report", "{OUT}", "--quiet"], "dir", "report.html"),
    "batch": (
        ["batch", "s.yaml", "--out", "{OUT}", "--quiet", "--generations", "1", "--population", "5"],
        "dir",
        "batch.json",
    ),
    "compare": (
        [
            "compare",
            "s.yaml",
            "--seeds",
            "1",
            "--generations",
            "1",
            "--out",
            "{OUT}",
            "--no-figures",
            "--quiet",
        ],
        "dir",
        "compare.json",
    ),
    "run": (["run", "s.yaml", "--out", "{OUT}", *SMALL_PLAN], "dir", "plan.json"),
    "validate": (
        ["validate", "mission.plan", "--scenario", "s.yaml", "--out", "{OUT}", "--quiet"],
        "dir",
        "validation.json",
    ),
}
SLOW_OUTPUTS = ("run", "validate", "compare", "batch")
# fmt: off
TARGETS = (
    "device", "fifo", "directory", "file", "device-link", "inner-device", "inner-fifo",
    "inner-directory", "inner-device-link", "read-only", "parent-is-file", "missing-parent",
)
# fmt: on


@dataclass
class Mounts:
    """Read-only bind mounts made by a test, undone at its end."""

    points: list[Path] = field(default_factory=list)

    def read_only(self, folder: Path) -> bool:
        done = subprocess.run(
            ["mount", "--bind", "-o", "ro", str(folder), str(folder)], capture_output=True
        )
        if done.returncode != 0:
            return False
        self.points.append(folder)
        return True


@pytest.fixture
def mounts() -> Iterator[Mounts]:
    made = Mounts()
    yield made
    for point in reversed(made.points):
        subprocess.run(["umount", str(point)], check=False)


def output_job(
    label: str, target: str, index: int, root: Path, base: Path, mounts: Mounts
) -> Job | None:
    argv, shape, inner = OUTPUTS[label]
    work = root / f"target-{index}"
    work.mkdir()
    copy_base(base, work, "plan.json", "mission.plan", "mission.waypoints", "mission.param")
    space = work / "space"  # the folder that must stay as it is
    space.mkdir()
    name = "x.plan" if shape == "file" else "o"
    spot = space / name
    if label == "report":
        for each in ("plan.json", "validation.json", "flight.csv"):
            (work / each).write_bytes((base / "run" / each).read_bytes())
    job = Job(f"{target} as {label} --out", index, 0, [target], [], work)
    devices: list[Path] = []

    def device(at: Path) -> None:
        os.mknod(at, stat.S_IFCHR | 0o666, os.makedev(1, 3))
        devices.append(at)

    folder_target = spot if shape == "dir" else None
    if target.startswith("inner-"):
        if shape == "file":
            return None
        spot.mkdir()
        if label == "report":
            for each in ("plan.json", "validation.json", "flight.csv"):
                (spot / each).write_bytes((work / each).read_bytes())
        at = spot / inner
        kind = target.removeprefix("inner-")
        at.unlink(missing_ok=True)
        if kind == "device":
            device(at)
        elif kind == "fifo":
            os.mkfifo(at)
        elif kind == "directory":
            at.mkdir()
        else:
            device(space / "null")
            at.symlink_to(space / "null")
    elif target == "device":
        device(spot)
    elif target == "fifo":
        os.mkfifo(spot)
    elif target == "directory":
        if shape == "dir":
            return None  # a folder where a folder is expected: the ordinary case
        spot.mkdir()
    elif target == "file":
        if shape == "file":
            return None
        spot.write_text("a file where a folder is expected\n")
    elif target == "device-link":
        device(space / "null")
        spot.symlink_to(space / "null")
    elif target == "read-only":
        if folder_target is not None:
            spot.mkdir()
            if label == "report":
                for each in ("plan.json", "validation.json", "flight.csv"):
                    (spot / each).write_bytes((work / each).read_bytes())
        if not mounts.read_only(space):
            return None  # not root, or no mount here: this target is not tried
    elif target == "parent-is-file":
        (space / "f").write_text("a file\n")
        spot = space / "f" / name
    else:
        spot = space / "missing" / "deeper" / name
    job.argv = [a.replace("{OUT}", str(spot.relative_to(work))) for a in argv]
    job.watch, job.expect, job.nothing_written = [space], frozenset({1, 2}), True
    if target == "missing-parent" and label != "report":
        # Like `mkdir -p`: the folders on the way are made (docs/limits.md), so the run
        # goes on as for a new name. (`report`'s folder is its input: missing is exit 2.)
        job.expect, job.nothing_written = frozenset({0, 1}), False
    job.names = {spot.name, spot.parent.name, inner, "space"} - {""}
    job.notes.append(f"devices {[str(d.relative_to(work)) for d in devices]}")
    return job


def _output_cases(slow: bool) -> list[tuple[str, str]]:
    targets = [t for t in TARGETS if "device" not in t or can_make_devices()]
    return [(c, t) for c in OUTPUTS for t in targets if (c in SLOW_OUTPUTS) == slow]


def _run_outputs(slow: bool, tmp_path: Path, base: Path, mounts: Mounts) -> None:
    jobs = []
    for i, (label, target) in enumerate(_output_cases(slow)):
        job = output_job(label, target, i, tmp_path, base, mounts)
        if job is not None:
            jobs.append(job)
    report(run_jobs(jobs), len(jobs))


@pytest.mark.timeout(1800)
@pytest.mark.slow
def test_no_command_writes_through_a_hostile_output_target(
    tmp_path: Path, base: Path, mounts: Mounts
) -> None:
    """Exit 1 or 2 and nothing written: a device stays the device it was (the snapshot
    holds its device number), a FIFO is not written into, a read-only folder is left."""
    _run_outputs(False, tmp_path, base, mounts)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_no_slow_command_writes_through_a_hostile_output_target(
    tmp_path: Path, base: Path, mounts: Mounts
) -> None:
    _run_outputs(True, tmp_path, base, mounts)
