"""The worst DEM the limits accept (docs/limits.md), timed: `uavplan plan` over a GeoTIFF
as large as a file may declare (float64, 11585 x 11585: 1 GiB), its window and the grid
each just under their limit (16,000,000 pixels and nodes), listed MAX_DEM_FILES times with
a void in the margin so that every copy is read. Prints the elapsed time and the peak
resident memory of the process (`/usr/bin/time -v`), for one file and for all of them.

    python bench/dem_limits.py [--keep DIR]

Writing the file takes a minute and 1 GB of disk (in a temporary folder unless --keep).
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import rasterio
import yaml
from affine import Affine

from mission_planner.limits import (
    MAX_DEM_FILES,
    MAX_DEM_NODES,
    MAX_DEM_RASTER_BYTES,
    MAX_DEM_WINDOW_PIXELS,
)

ROOT = Path(__file__).resolve().parents[1]
HOME = {"latitude_deg": 46.5, "longitude_deg": 7.5, "altitude_m": 900.0}
RES = 1 / 3600  # one arc-second: 21 x 31 m here
SIDE = math.isqrt(MAX_DEM_RASTER_BYTES // 8)  # float64 pixels a side: 11585


def write_dem(path: Path) -> None:
    """Smooth ridges (so the tiles compress as real terrain does) and a void of 50 x 50
    pixels 40 km south-west of home, in the margin."""
    west = HOME["longitude_deg"] - SIDE * RES / 2
    north = HOME["latitude_deg"] + SIDE * RES / 2
    profile = {
        "driver": "GTiff",
        "width": SIDE,
        "height": SIDE,
        "count": 1,
        "dtype": "float64",
        "crs": "EPSG:4326",
        "transform": Affine(RES, 0.0, west, 0.0, -RES, north),
        "nodata": -9999.0,
        "tiled": True,
        "blockxsize": 256,
        "blockysize": 256,
        "compress": "deflate",
        "BIGTIFF": "YES",
    }
    cols = np.arange(SIDE)
    with rasterio.open(path, "w", **profile) as out:
        for top in range(0, SIDE, 256):
            rows = np.arange(top, min(top + 256, SIDE))[:, None]
            z = 900 + 300 * np.sin(cols / 47.0) * np.cos(rows / 37.0) + 0.01 * (rows + cols)
            void_row, void_col = SIDE // 2 + 1300, SIDE // 2 - 1700
            z[(abs(rows - void_row) < 25) & (abs(cols - void_col) < 25)] = -9999.0
            out.write(z[None], window=((top, top + len(rows)), (0, SIDE)))


def scenario(folder: Path, files: int) -> Path:
    """A 4 x 4 km plan whose margin brings the grid and the window just under the limits."""
    step = math.sqrt(RES * 111_195 * math.cos(math.radians(46.5)) * RES * 111_195)
    side_m = 0.98 * min(  # the pixels per metre vary across the grid: 1 % from edge to edge
        math.sqrt(MAX_DEM_NODES) * step,
        math.sqrt(MAX_DEM_WINDOW_PIXELS * (RES * 111_195) ** 2 * math.cos(math.radians(46.5))),
    )
    core = 3000.0 + 2 * 500.0  # start to goal plus the corridor either side
    data = {
        "name": "dem-limits",
        "frame": {"home": HOME},
        "start": [0.0, 0.0, 1600.0],
        "goal": [3000.0, 3000.0, 1600.0],
        "terrain": {"dem": ["worst.tif"] * files, "dem_margin_m": (side_m - core) / 2},
        "vehicle": {
            "cruise_speed_m_s": 45,
            "max_bank_deg": 30,
            "max_turn_deg": 60,
            "max_climb_deg": 4,
            "max_dive_deg": 6,
            "min_agl_m": 100,
            "max_altitude_m": 3000,
            "threat_margin_m": 100,
        },
        "weights": {"length": 0.5, "height": 0.3, "threat": 0.2},
        "planner": {"waypoints": 6, "population": 20, "generations": 20, "lateral_range": 500},
        "mission": {"takeoff": {"enabled": False}},
    }
    path = folder / f"worst-{files}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def measure(path: Path, out: Path) -> tuple[float, float, str]:
    """Elapsed seconds, peak resident memory (MB) and the last line of `uavplan plan`."""
    command = [sys.executable, "-m", "mission_planner", "plan", str(path), "--out", str(out)]
    done = subprocess.run(
        ["/usr/bin/time", "-v", *command],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
    )
    elapsed = re.search(r"Elapsed \(wall clock\) time.*: (?:(\d+):)?(\d+):([\d.]+)", done.stderr)
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr)
    assert elapsed and rss, done.stderr
    hours, minutes, seconds = (float(v) if v else 0.0 for v in elapsed.groups())
    said = (done.stdout.strip().splitlines() or done.stderr.strip().splitlines() or [""])[0]
    return 3600 * hours + 60 * minutes + seconds, int(rss[1]) / 1024, said


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keep", type=Path, help="write the DEM and scenarios here, and keep them")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        dem = folder / "worst.tif"
        if not dem.exists():
            write_dem(dem)
        print(f"{dem}: {SIDE} x {SIDE} float64, {dem.stat().st_size / 1e6:,.0f} MB on disk")
        for files in (1, MAX_DEM_FILES):
            seconds, rss_mb, said = measure(scenario(folder, files), folder / f"out-{files}")
            print(f"{files:3d} file(s): {seconds:7.1f} s, peak RSS {rss_mb:7,.0f} MB: {said}")


if __name__ == "__main__":
    main()
