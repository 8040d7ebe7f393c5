"""What the firmware tests share (tests/test_arduplane_firmware.py, test_px4_firmware.py):
a recorder on the firmware's MAVLink link, the plan flown, the flown track measured as
flightsim.score measures our flight, and the comparison with the prediction."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from flightsim.score import REFERENCE_STEP_M, resample, track_errors
from mission_planner.world.scenario_file import load_scenario

from helpers import ROOT, run_cli

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

MAV_CMD_NAV_WAYPOINT = 16


class Recorder:
    """The recorder's link: positions, mission progress, status texts."""

    def __init__(self, url: str, *, dialect: str = "ardupilotmega") -> None:
        self.link: Any = None
        for _ in range(30):
            try:
                self.link = mavutil.mavlink_connection(url, source_system=250, dialect=dialect)
                break
            except OSError:
                time.sleep(1)
        assert self.link is not None, f"no connection to {url}"
        assert self.link.wait_heartbeat(timeout=60), "no heartbeat"
        self.time_s = 0.0
        self.rows: list[tuple[float, float, float, float]] = []  # t, lat, lon, alt AMSL
        self.texts: list[tuple[float, str]] = []
        self.items_reached: dict[int, float] = {}  # MISSION_ITEM_REACHED (PX4 sends it)
        self.mission_state = -1  # MISSION_CURRENT's, where the firmware sends it
        self.armed = False
        self.mode = -1
        self.auto_s = math.nan  # when the mission was started

    def pump(self, seconds: float, until: Any = None) -> Any:
        end = time.time() + seconds
        while time.time() < end:
            msg = self.link.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            kind = msg.get_type()
            if hasattr(msg, "time_boot_ms"):
                self.time_s = msg.time_boot_ms / 1000.0
            if kind == "STATUSTEXT":
                self.texts.append((self.time_s, msg.text))
            elif kind == "GLOBAL_POSITION_INT":
                self.rows.append((self.time_s, msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0))
            elif kind == "MISSION_ITEM_REACHED":
                self.items_reached.setdefault(int(msg.seq), self.time_s)
            elif kind == "MISSION_CURRENT":
                self.mission_state = int(getattr(msg, "mission_state", -1))
            elif (
                kind == "HEARTBEAT"
                and msg.get_srcSystem() == self.link.target_system
                and msg.type != mavutil.mavlink.MAV_TYPE_GCS
            ):
                self.armed = bool(msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                self.mode = msg.custom_mode
            if until is not None and until(msg):
                return msg
        return None

    def command(self, command: int, *params: float) -> None:
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
        self.link.mav.command_long_send(
            self.link.target_system, self.link.target_component, command, 0, *p
        )

    def param(self, name: str, value: float | None = None) -> float:
        """Set `name` (verified by its echo), or read it (value None)."""
        for _ in range(5):
            if value is None:
                self.link.mav.param_request_read_send(
                    self.link.target_system, self.link.target_component, name.encode(), -1
                )
            else:
                self.link.mav.param_set_send(
                    self.link.target_system,
                    self.link.target_component,
                    name.encode(),
                    value,
                    mavutil.mavlink.MAV_PARAM_TYPE_REAL32,
                )
            echo = self.pump(
                3, until=lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name
            )
            if echo is not None and (
                value is None or math.isclose(echo.param_value, value, rel_tol=1e-6)
            ):
                return float(echo.param_value)
        raise AssertionError(f"parameter {name} not {'read' if value is None else 'set'}")

    def reached(self) -> dict[int, float]:
        """Mission seq -> when the firmware moved past it: MISSION_ITEM_REACHED, or
        ArduPlane's "Reached/Passed waypoint #N"."""
        out = dict(self.items_reached)
        for t, text in self.texts:
            m = re.match(r"(Reached|Passed) waypoint #(\d+)", text)
            if m:
                out.setdefault(int(m.group(2)), t)
        return out


def run_pumping(rec: Recorder, *argv: str) -> tuple[int, str]:
    """`uavplan ARGV` while the recorder's link is drained (a SITL blocks otherwise)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "mission_planner", *argv],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    while proc.poll() is None:
        rec.pump(0.5)
    return proc.returncode, proc.stdout.read() if proc.stdout else ""


def upload(rec: Recorder, run: dict[str, Any], url: str, run_dir: Path) -> None:
    """`uavplan upload --apply-params` of the run's mission.plan, asserted done."""
    code, out = run_pumping(rec, "upload", "--apply-params", "--connect", url,
                            str(run["dir"] / "mission.plan"))  # fmt: skip
    (run_dir / "upload.log").write_text(out)
    assert code == 0, out


def fly_to_the_loiter(
    rec: Recorder, run: dict[str, Any], sitl: subprocess.Popen[bytes], *, sim_s: float,
    wall_s: float,
) -> None:  # fmt: skip
    """From the mission's start (now) until one and a half turns of the loiter (half a
    turn to settle, one measured, as the prediction), or the caps."""
    rec.auto_s = start = rec.time_s
    wall = time.time()
    while rec.time_s - start < sim_s and time.time() - wall < wall_s:
        rec.pump(2.0)
        assert sitl.poll() is None, "the SITL stopped"
        ending = rec.reached().get(run["goal_seq"])
        if ending is not None and loiter_turns(rec, run, ending) >= 1.6:
            return


def stop(sitl: subprocess.Popen[bytes]) -> None:
    sitl.terminate()
    try:
        sitl.wait(10)
    except subprocess.TimeoutExpired:
        sitl.kill()
        sitl.wait(10)


def plan_scenario(data: dict[str, Any], tmp_path: Path) -> dict[str, Any]:
    """`uavplan run` on the scenario `data`: the plan, its validation (the prediction) and
    what the measurement needs of them (the loiter, the take-off, the legs' sequence
    numbers as the scenario's firmware numbers them)."""
    scenario_file = tmp_path / f"{data['name']}.yaml"
    scenario_file.write_text(yaml.safe_dump(data, sort_keys=False))
    plan_dir = tmp_path / "plan"
    run = run_cli("run", str(scenario_file), "--out", str(plan_dir), "--quiet")
    assert run.returncode == 0, run.stdout + run.stderr
    plan = json.loads((plan_dir / "plan.json").read_text())
    validation = json.loads((plan_dir / "validation.json").read_text())
    scenario = load_scenario(scenario_file)
    items = json.loads((plan_dir / "mission.plan").read_text())["mission"]["items"]
    first_seq = 1 if scenario.mission.firmware == "ardupilot" else 0  # ArduPilot's home is 0
    nav = [first_seq + i for i, it in enumerate(items) if it["command"] == MAV_CMD_NAV_WAYPOINT]
    return {
        "dir": plan_dir,
        "plan": plan,
        "validation": validation,
        "geo": scenario.frame.geo,
        "centre": plan["ending"]["loiter_center_enu_m"],
        "radius": float(validation["ending"]["radius_checked_m"]),
        "altitude_m": float(plan["waypoints_enu_m"][-1][2]),
        "takeoff_m": float(plan["takeoff"]["takeoff_altitude_m"]),
        "heading": math.radians(float(plan["takeoff"]["heading_deg"])),
        "first_seq": nav[0],
        "goal_seq": nav[-1],
    }


def on_circle_angle(d: np.ndarray, ang: np.ndarray, radius: float) -> np.ndarray | None:
    """Turns swept from the first sample within 25 % of the radius (NaN before it)."""
    near = np.flatnonzero(np.abs(d - radius) < 0.25 * radius)
    if near.size == 0:
        return None
    swept = np.full(len(d), np.nan)
    swept[near[0] :] = np.abs(np.unwrap(ang[near[0] :]) - ang[near[0]]) / (2 * math.pi)
    return swept


def loiter_turns(rec: Recorder, run: dict[str, Any], since: float) -> float:
    rows = np.array([r for r in rec.rows if r[0] >= since])
    if len(rows) < 3:
        return 0.0
    xyz = run["geo"].to_local(rows[:, 1:4])
    c, r = run["centre"], run["radius"]
    d = np.hypot(xyz[:, 0] - c[0], xyz[:, 1] - c[1])
    swept = on_circle_angle(d, np.arctan2(xyz[:, 1] - c[1], xyz[:, 0] - c[0]), r)
    return 0.0 if swept is None else float(np.nanmax(swept))


def _off_runway(run: dict[str, Any], xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along and across the runway's line from the first point (across: + to the right)."""
    u = np.array([math.sin(run["heading"]), math.cos(run["heading"])])
    rel = xy - xy[0]
    return rel @ u, rel[:, 0] * u[1] - rel[:, 1] * u[0]


def measure(rec: Recorder, run: dict[str, Any]) -> dict[str, float]:
    """The flown track measured as flightsim.score measures our flight."""
    plan = run["plan"]
    rows = np.array(rec.rows)
    t = rows[:, 0]
    keep = np.concatenate([t[1:] > t[:-1], [True]])
    rows, t = rows[keep], t[keep]
    xyz = run["geo"].to_local(rows[:, 1:4])
    reached = rec.reached()
    first, last = run["first_seq"], run["goal_seq"]
    assert first in reached and last in reached, f"legs not flown: reached {sorted(reached)}"
    legs = (t >= reached[first]) & (t <= reached[last])
    ref = resample(np.asarray(plan["path_enu_m"], dtype=float), REFERENCE_STEP_M)
    xte, dz, _ = track_errors(ref, xyz[legs])
    # The climb, from the mission's start until the take-off altitude, against the runway.
    started = t >= rec.auto_s
    top = int(np.argmax(started & (xyz[:, 2] >= run["takeoff_m"] - 1.0)))
    climbing = started & (t <= t[top])
    along, across = _off_runway(run, xyz[climbing, :2])
    ending = t >= reached[last]
    c, r = run["centre"], run["radius"]
    d = np.hypot(xyz[ending, 0] - c[0], xyz[ending, 1] - c[1])
    ang = np.arctan2(xyz[ending, 1] - c[1], xyz[ending, 0] - c[0])
    swept = on_circle_angle(d, ang, r)
    turn = (swept >= 0.5) & (swept <= 1.5) if swept is not None else np.zeros(len(d), bool)
    dt = np.clip(np.diff(t, append=t[-1]), 0.0, 1.0)
    inside = np.zeros(len(t), dtype=bool)
    for threat in plan["threats_enu_m"]:
        cx, cy = threat["center_m"]
        inside |= np.hypot(xyz[:, 0] - cx, xyz[:, 1] - cy) < threat["radius_m"]
    return {
        "takeoff_xte_max": float(np.abs(across).max()),
        "takeoff_course_deg": math.degrees(math.atan2(across[-1], along[-1])),
        "legs_s": float(reached[last] - reached[first]),
        "xte_mean": float(xte.mean()),
        "xte_p95": float(np.percentile(xte, 95)),
        "xte_max": float(xte.max()),
        "alt_mean": float(dz.mean()),
        "alt_max": float(dz.max()),
        "radius_flown": float(d[turn].mean()) if turn.any() else math.nan,
        "widest": float(d.max()) if len(d) else math.nan,
        "seconds_in_threats": float(dt[inside & started].sum()),
    }


def predicted(run: dict[str, Any]) -> dict[str, float]:
    """The same figures of our prediction (validation.json and flight.csv)."""
    validation = run["validation"]
    phases = {p["name"]: p for p in validation["phases"]}
    legs = phases["legs"]
    flight = np.genfromtxt(
        run["dir"] / "flight.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    # The climb measured as the flown one is: from the start until the take-off altitude
    # (NAV_TAKEOFF's: a spiral climb's entry height; the take-off phase goes on round it).
    climb = flight[flight["phase"] == "takeoff"]
    top = int(np.argmax(climb["z_m"] >= run["takeoff_m"] - 1.0))
    climb = climb[: top + 1]
    along, across = _off_runway(run, np.column_stack((climb["x_m"], climb["y_m"])))
    return {
        "takeoff_xte_max": float(np.abs(across).max()),
        "takeoff_course_deg": math.degrees(math.atan2(across[-1], along[-1])),
        "legs_s": legs["end_s"] - legs["start_s"],
        "xte_mean": legs["cross_track_error_m"]["mean"],
        "xte_p95": legs["cross_track_error_m"]["p95"],
        "xte_max": legs["cross_track_error_m"]["max"],
        "alt_mean": legs["altitude_error_m"]["mean"],
        "alt_max": legs["altitude_error_m"]["max"],
        "radius_flown": validation["ending"]["radius_flown_m"],
        "widest": validation["ending"]["widest_m"],
        "seconds_in_threats": sum(p["seconds_inside_threats"] for p in phases.values()),
    }


def compare(
    pred: dict[str, float],
    flown: dict[str, float],
    *,
    alt_mean_tolerance_m: float,
    radius_tolerance_m: float,
    course_tolerance_deg: float,
    tmp_path: Path,
) -> None:
    """Assert that the prediction is not optimistic: every error at least the flown one
    (the altitude mean, the loiter and the take-off course within their tolerances), and
    neither inside a threat. Prints the table and writes comparison.json."""
    table = "\n".join(f"  {k:20s} predicted {pred[k]:8.3f}  flown {flown[k]:8.3f}" for k in pred)
    (tmp_path / "comparison.json").write_text(
        json.dumps({"predicted": pred, "flown": flown}, indent=1)
    )
    print(table)
    failures = [
        what
        for ok, what in (
            (pred["xte_p95"] >= flown["xte_p95"], "legs cross-track p95: prediction below"),
            (pred["xte_max"] >= flown["xte_max"], "legs cross-track max: prediction below"),
            (
                pred["takeoff_xte_max"] >= flown["takeoff_xte_max"],
                "take-off cross-track max: prediction below",
            ),
            (
                abs(pred["takeoff_course_deg"])
                >= abs(flown["takeoff_course_deg"]) - course_tolerance_deg,
                "take-off course error: prediction below",
            ),
            (pred["alt_max"] >= flown["alt_max"], "legs altitude error max: prediction below"),
            (
                pred["alt_mean"] >= flown["alt_mean"] - alt_mean_tolerance_m,
                f"legs altitude error mean: prediction below, by > {alt_mean_tolerance_m} m",
            ),
            (
                pred["radius_flown"] >= flown["radius_flown"] - radius_tolerance_m,
                "loiter radius: prediction narrower than flown",
            ),
            (
                pred["widest"] >= flown["widest"] - radius_tolerance_m,
                "loiter entry: prediction narrower than flown",
            ),
            (pred["seconds_in_threats"] == 0.0, "predicted flight inside a threat"),
            (flown["seconds_in_threats"] == 0.0, "flown track inside a threat"),
        )
        if not ok
    ]
    assert not failures, "; ".join(failures) + "\n" + table
