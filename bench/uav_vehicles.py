"""Random UAV vehicles, planned and flown: does `aircraft: auto` find each an airframe, and
does the flight pass? Seeded; prints one row per vehicle and the count that flew.

Vehicles: cruise 16-45 m/s, climb 6-9 deg, dive 7-8 deg, bank 30-40 deg, drawn by seed,
on the paper's terrain (its start and goal at 1500 m AMSL) and a wind drawn 0-5 m/s,
planned by the planner a user gets (`default`; the paper scenario names `cde`, which found
no feasible path for one vehicle of seed 6161) or --algorithm's.
With --families, vehicle i flies instead a generated scenario (`uavplan scenario generate`)
of family i mod 8, instance 2000-2999 drawn by seed (never a tuning or table instance),
with its own terrain, threats and ends; --agl-margin M sets vehicle.agl_margin_m.
Run: PYTHONPATH=$PWD python bench/uav_vehicles.py [--count N] [--seed S] [--wind]
[--algorithm NAME] [--families] [--agl-margin M]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

PAPER = Path(__file__).resolve().parents[1] / "missions" / "paper.yaml"


def vehicle_scenario(
    rng: np.random.Generator, index: int, wind: bool, algorithm: str = "default"
) -> dict:
    data = yaml.safe_load(PAPER.read_text())
    data["name"] = f"uav{index}"
    data["vehicle"].update(
        cruise_speed_m_s=round(float(rng.uniform(16, 45)), 1),
        max_climb_deg=round(float(rng.uniform(6, 9)), 1),
        max_dive_deg=round(float(rng.uniform(7, 8)), 1),
        max_bank_deg=round(float(rng.uniform(30, 40)), 1),
    )
    data["planner"]["generations"] = 100
    data["planner"]["algorithm"] = algorithm
    data["simulation"] = {"aircraft": "auto"}
    if wind:
        data["simulation"].update(
            wind_speed_m_s=round(float(rng.uniform(0, 5)), 1),
            wind_from_deg=round(float(rng.uniform(0, 360)), 0),
        )
    return data


def family_scenario(rng: np.random.Generator, index: int, wind: bool, algorithm: str) -> dict:
    """Vehicle `index` (drawn as `vehicle_scenario`'s) on a generated instance of family
    `index` mod 8."""
    from mission_planner.study.families import FAMILIES, generate

    family = list(FAMILIES)[index % len(FAMILIES)]
    data = generate(family, int(rng.integers(2000, 3000))).data
    drawn = vehicle_scenario(rng, index, wind, algorithm)
    data["vehicle"] = {**data["vehicle"], **{
        k: drawn["vehicle"][k]
        for k in ("cruise_speed_m_s", "max_climb_deg", "max_dive_deg", "max_bank_deg")
    }}  # fmt: skip
    data["planner"]["algorithm"] = algorithm
    data["simulation"] = drawn["simulation"]
    return data


def fly(path: Path, out: Path) -> tuple[int, dict, str, str]:
    """Exit code, validation.json (empty if none), the airframe flown or the error, and the
    verdict line."""
    proc = subprocess.run(
        [sys.executable, "-m", "mission_planner", "run", str(path), "--out", str(out),
         "--quiet"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    report = out / "validation.json"
    found = json.loads(report.read_text()) if report.exists() else {}
    flown = re.search(r"real time, (\w+),", proc.stdout)
    lines = proc.stderr.strip().splitlines()
    verdict = (proc.stdout.strip().splitlines() or [""])[-1]
    return (
        proc.returncode,
        found,
        flown.group(1) if flown else (lines[-1] if lines else ""),
        verdict,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=8)
    parser.add_argument("--seed", type=int, default=23)
    parser.add_argument("--wind", action="store_true")
    parser.add_argument("--algorithm", default="default")
    parser.add_argument("--families", action="store_true")
    parser.add_argument("--agl-margin", type=float)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    flew = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.count):
            draw = family_scenario if args.families else vehicle_scenario
            data = draw(rng, i, args.wind, args.algorithm)
            if args.agl_margin is not None:
                data["vehicle"]["agl_margin_m"] = args.agl_margin
            path = Path(tmp) / f"uav{i}.yaml"
            path.write_text(yaml.safe_dump(data))
            rc, report, err, verdict = fly(path, Path(tmp) / f"out{i}")
            v, s = data["vehicle"], data["simulation"]
            what = (
                f"{err:9s} xte mean "
                f"{report['cross_track_error_m']['mean']:5.1f} p95 "
                f"{report['cross_track_error_m']['p95']:5.1f} alt mean "
                f"{report['altitude_error_m']['mean']:5.1f}"
                if report
                else err[:150]
            )
            flew += rc == 0
            print(
                f"{i:2d} {v['cruise_speed_m_s']:5.1f} m/s climb {v['max_climb_deg']:.1f} dive "
                f"{v['max_dive_deg']:.1f} bank {v['max_bank_deg']:.1f} wind "
                f"{s.get('wind_speed_m_s', 0):.1f} {data['name']}: exit {rc} {what}"
                + ("" if rc == 0 else f" | {verdict[:160]}"),
                flush=True,
            )
    print(f"{flew} of {args.count} flew (exit 0)")


if __name__ == "__main__":
    main()
