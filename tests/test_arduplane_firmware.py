"""Our prediction of the flight against the real ArduPlane firmware (SITL), flown and
measured the same way: the 22 m/s paper variant planned, uploaded with
`uavplan upload --apply-params`, flown in AUTO on ArduPlane's `plane` model, and the flown
track scored with flightsim.score's functions against the planned path and the loiter
circle. The prediction must not be optimistic: its legs cross-track p95 and maximum and
its altitude error mean at least the flown ones, its loiter no narrower than the flown
one, no second in a threat for either.

Skipped unless the environment names the firmware (docs/flightsim.md, "Calibration
against the firmware"):

    ARDUPLANE_SITL=/path/to/build/sitl/bin/arduplane
    ARDUPLANE_DEFAULTS=/path/to/Tools/autotest/models/plane.parm   (comma-separated list)
    ARDUPLANE_MODEL=plane                  (optional; the SITL model, default plane)
    ARDUPLANE_ARSPD_RATIO=keep | <number>  (optional; see _airspeed_ratio)
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from flightsim.score import REFERENCE_STEP_M, resample, track_errors
from mission_planner.errors import UserError
from mission_planner.mission.params import tas_from_eas
from mission_planner.planning.scenario import load_scenario

from helpers import ROOT, paper_data

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

pytestmark = pytest.mark.slow

SITL = os.environ.get("ARDUPLANE_SITL", "")
DEFAULTS = [p for p in os.environ.get("ARDUPLANE_DEFAULTS", "").split(",") if p]
MODEL = os.environ.get("ARDUPLANE_MODEL", "plane")
SPEEDUP = 10
AUTO_MODE = 10  # ArduPlane's custom mode number for AUTO
SIM_CAP_S = 1500.0  # simulated seconds after AUTO (the flight takes about 650)
WALL_CAP_S = 900.0
# Three flights of the same upload on ArduPlane 4.7.0-dev SITL (`plane`, speedup 10) gave
# legs altitude error means of 2.612, 2.644 and 2.640 m (spread 0.03 m), cross-track p95
# 4.20-4.26 m and maxima 8.07-8.17 m: a tenth of a metre is three times the spread.
ALT_MEAN_TOLERANCE_M = 0.1
RADIUS_TOLERANCE_M = 1.0  # the three flights flew the loiter within 0.9 m of each other
COURSE_TOLERANCE_DEG = 0.05  # the climb's course, measured over its whole length


def _skip_reason() -> str | None:
    if not SITL or not (Path(SITL).is_file() and os.access(SITL, os.X_OK)):
        return "ARDUPLANE_SITL does not name an executable ArduPlane SITL binary"
    if not DEFAULTS or not all(Path(p).is_file() for p in DEFAULTS):
        return "ARDUPLANE_DEFAULTS does not name the SITL defaults .parm file(s)"
    return None


def paper22() -> dict[str, Any]:
    """The paper scenario at 22 m/s (the `plane` model's speed), on the airframe `auto`
    picks for it (the J3Cub); 3 deg of dive (its glide) and 38 deg of bank (its level-turn
    limit at 22 m/s)."""
    data = paper_data()
    data["name"] = "paper22"
    data["vehicle"].update(cruise_speed_m_s=22, max_dive_deg=3)
    data["simulation"].update(aircraft="auto", max_bank_deg=38)
    return data


def _ports_free(instance: int) -> bool:
    ports = [(socket.SOCK_STREAM, 5760 + 10 * instance + k) for k in range(4)]
    ports.append((socket.SOCK_DGRAM, 5501 + 10 * instance))
    for kind, port in ports:
        with socket.socket(socket.AF_INET, kind) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def _free_instance() -> int:
    """A SITL instance (-I N: every port + 10 N) whose TCP ports are free."""
    for instance in range(7, 60):
        if _ports_free(instance):
            return instance
    pytest.skip("no free SITL instance ports")


def _uavplan(*argv: str, timeout_s: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mission_planner", *argv],
        capture_output=True,
        text=True,
        check=False,
        cwd=ROOT,
        timeout=timeout_s,
    )


class Recorder:
    """The recorder's link (SERIAL0): positions, mission progress, status texts."""

    def __init__(self, url: str) -> None:
        self.link: Any = None
        for _ in range(30):
            try:
                self.link = mavutil.mavlink_connection(
                    url, source_system=250, dialect="ardupilotmega"
                )
                break
            except OSError:
                time.sleep(1)
        assert self.link is not None, f"no connection to {url}"
        assert self.link.wait_heartbeat(timeout=60), "no heartbeat"
        self.time_s = 0.0
        self.rows: list[tuple[float, float, float, float]] = []  # t, lat, lon, alt AMSL
        self.texts: list[tuple[float, str]] = []
        self.armed = False
        self.mode = -1
        self.auto_s = math.nan  # when AUTO was entered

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


def _airspeed_ratio(recorder: Recorder, altitude_m: float) -> float | None:
    """The ARSPD_RATIO that cancels this SITL's airspeed-sensor defect, or None to keep it.

    ArduPlane 4.7-dev SITL's simulated pitot (libraries/AP_HAL_SITL/sitl_airspeed.cpp)
    divides the model's airspeed, already equivalent, by EAS2TAS again: the sensor reads
    low by EAS2TAS, and ArduPlane flies a true airspeed EAS2TAS times too fast (1.08 at
    1500 m AMSL; measured groundspeed/airspeed 1.16 instead of 1.08 in still air). The
    ratio scaled by EAS2TAS^2 at the mission's altitude cancels it there (2.311 from the
    default 1.9936 at 1500 m). ARDUPLANE_ARSPD_RATIO: `keep` for a firmware without the
    defect, or a number.
    """
    setting = os.environ.get("ARDUPLANE_ARSPD_RATIO", "")
    if setting == "keep":
        return None
    if setting:
        return float(setting)
    return recorder.param("ARSPD_RATIO") * tas_from_eas(1.0, altitude_m) ** 2


def _fly(plan_dir: Path, run_dir: Path, heading_deg: float, loiter: dict[str, Any]) -> Recorder:
    """Fly plan_dir/mission.plan on the firmware; the recording."""
    instance = _free_instance()
    home = "47.397742,8.545594,497.5"
    cmd = [SITL, "--model", MODEL, "--speedup", str(SPEEDUP), "--home",
           f"{home},{heading_deg}", "--defaults", ",".join(DEFAULTS), "-w", "-I",
           str(instance)]  # fmt: skip
    nice = ["nice", "-n", "10"] if shutil.which("nice") else []  # a shared machine
    log = (run_dir / "sitl.log").open("w")
    sitl = subprocess.Popen([*nice, *cmd], cwd=run_dir, stdout=log, stderr=subprocess.STDOUT)
    try:
        time.sleep(1)
        rec = Recorder(f"tcp:127.0.0.1:{5760 + 10 * instance}")
        rec.pump(2)
        position = mavutil.mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
        rec.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, position, 1e5)  # 10 Hz
        rec.param("ARMING_CHECK", 0.0)
        ratio = _airspeed_ratio(rec, float(loiter["altitude_m"]))
        if ratio is not None:
            rec.param("ARSPD_RATIO", ratio)
        booted = rec.time_s
        rec.pump(120, until=lambda _: rec.time_s - booted > 40.0)  # GPS and EKF settle
        upload = subprocess.Popen(
            [sys.executable, "-m", "mission_planner", "upload", "--apply-params",
             "--connect", f"tcp:127.0.0.1:{5762 + 10 * instance}",
             str(plan_dir / "mission.plan")],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        while upload.poll() is None:
            rec.pump(0.5)
        out = upload.stdout.read() if upload.stdout else ""
        (run_dir / "upload.log").write_text(out)
        assert upload.returncode == 0, out
        for _ in range(10):
            rec.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
            rec.pump(2)
            if rec.armed:
                break
        for _ in range(10):
            rec.link.mav.set_mode_send(
                rec.link.target_system,
                mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                AUTO_MODE,
            )
            rec.pump(1.5)
            if rec.mode == AUTO_MODE:
                break
        assert rec.armed and rec.mode == AUTO_MODE, "not armed in AUTO"
        rec.auto_s = start = rec.time_s
        wall = time.time()
        # Until one and a half turns of the loiter (half a turn to settle, one measured,
        # as the prediction), or the caps.
        while rec.time_s - start < SIM_CAP_S and time.time() - wall < WALL_CAP_S:
            rec.pump(2.0)
            assert sitl.poll() is None, "the SITL stopped"
            ending = _reached(rec).get(loiter["goal_seq"])
            if ending is not None and _loiter_turns(rec, loiter, ending) >= 1.6:
                break
        return rec
    finally:
        sitl.terminate()
        try:
            sitl.wait(10)
        except subprocess.TimeoutExpired:
            sitl.kill()
            sitl.wait(10)
        log.close()


def _reached(rec: Recorder) -> dict[int, float]:
    """Mission seq -> when the firmware moved past it ("Reached/Passed waypoint #N")."""
    out: dict[int, float] = {}
    for t, text in rec.texts:
        m = re.match(r"(Reached|Passed) waypoint #(\d+)", text)
        if m:
            out.setdefault(int(m.group(2)), t)
    return out


def _on_circle_angle(d: np.ndarray, ang: np.ndarray, radius: float) -> np.ndarray | None:
    """Turns swept from the first sample within 25 % of the radius (NaN before it)."""
    near = np.flatnonzero(np.abs(d - radius) < 0.25 * radius)
    if near.size == 0:
        return None
    swept = np.full(len(d), np.nan)
    swept[near[0] :] = np.abs(np.unwrap(ang[near[0] :]) - ang[near[0]]) / (2 * math.pi)
    return swept


def _loiter_turns(rec: Recorder, loiter: dict[str, Any], since: float) -> float:
    rows = np.array([r for r in rec.rows if r[0] >= since])
    if len(rows) < 3:
        return 0.0
    xyz = loiter["geo"].to_local(rows[:, 1:4])
    c, r = loiter["centre"], loiter["radius"]
    d = np.hypot(xyz[:, 0] - c[0], xyz[:, 1] - c[1])
    swept = _on_circle_angle(d, np.arctan2(xyz[:, 1] - c[1], xyz[:, 0] - c[0]), r)
    return 0.0 if swept is None else float(np.nanmax(swept))


def _measure(rec: Recorder, plan: dict[str, Any], loiter: dict[str, Any]) -> dict[str, Any]:
    """The flown track measured as flightsim.score measures our flight."""
    rows = np.array(rec.rows)
    t = rows[:, 0]
    keep = np.concatenate([t[1:] > t[:-1], [True]])
    rows, t = rows[keep], t[keep]
    xyz = loiter["geo"].to_local(rows[:, 1:4])
    reached = _reached(rec)
    first, last = loiter["first_seq"], loiter["goal_seq"]
    assert first in reached and last in reached, f"legs not flown: reached {sorted(reached)}"
    legs = (t >= reached[first]) & (t <= reached[last])
    ref = resample(np.asarray(plan["path_enu_m"], dtype=float), REFERENCE_STEP_M)
    xte, dz, _ = track_errors(ref, xyz[legs])
    # The climb, from AUTO until the take-off altitude, against the runway's line.
    climbing = (t >= rec.auto_s) & (t <= t[np.argmax(xyz[:, 2] >= loiter["takeoff_m"] - 1.0)])
    u = np.array([math.sin(loiter["heading"]), math.cos(loiter["heading"])])
    rel = xyz[climbing, :2] - xyz[climbing][0, :2]
    along, across = rel @ u, rel[:, 0] * u[1] - rel[:, 1] * u[0]
    ending = t >= reached[last]
    c, r = loiter["centre"], loiter["radius"]
    d = np.hypot(xyz[ending, 0] - c[0], xyz[ending, 1] - c[1])
    ang = np.arctan2(xyz[ending, 1] - c[1], xyz[ending, 0] - c[0])
    swept = _on_circle_angle(d, ang, r)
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
        "seconds_in_threats": float(dt[inside & (t >= rec.auto_s)].sum()),
    }


def test_the_prediction_is_not_optimistic_against_arduplane(tmp_path: Path) -> None:
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    scenario_file = tmp_path / "paper22.yaml"
    scenario_file.write_text(yaml.safe_dump(paper22(), sort_keys=False))
    plan_dir = tmp_path / "plan"
    run = _uavplan("run", str(scenario_file), "--out", str(plan_dir), "--quiet")
    assert run.returncode == 0, run.stdout + run.stderr
    plan = json.loads((plan_dir / "plan.json").read_text())
    validation = json.loads((plan_dir / "validation.json").read_text())
    items = json.loads((plan_dir / "mission.plan").read_text())["mission"]["items"]
    nav = [i + 1 for i, it in enumerate(items) if it["command"] == 16]  # seq: home is 0
    scenario = load_scenario(scenario_file)
    loiter = {
        "geo": scenario.frame.geo,
        "centre": plan["ending"]["loiter_center_enu_m"],
        "radius": float(validation["ending"]["radius_checked_m"]),
        "altitude_m": float(plan["waypoints_enu_m"][-1][2]),
        "takeoff_m": float(plan["takeoff"]["takeoff_altitude_m"]),
        "heading": math.radians(float(plan["takeoff"]["heading_deg"])),
        "first_seq": nav[0],
        "goal_seq": nav[-1],
    }
    rec = _fly(plan_dir, tmp_path, float(plan["takeoff"]["heading_deg"]), loiter)
    flown = _measure(rec, plan, loiter)
    rows = np.array(rec.rows)  # the flown track beside the prediction, for a look
    np.savetxt(tmp_path / "flown.csv", rows, delimiter=",", header="time_s,lat,lon,alt_amsl")
    phases = {p["name"]: p for p in validation["phases"]}
    legs = phases["legs"]
    flight = np.genfromtxt(
        plan_dir / "flight.csv", delimiter=",", names=True, dtype=None, encoding="utf-8"
    )
    climb = flight[flight["phase"] == "takeoff"]
    moved = np.array([climb["x_m"][-1] - climb["x_m"][0], climb["y_m"][-1] - climb["y_m"][0]])
    u = np.array([math.sin(loiter["heading"]), math.cos(loiter["heading"])])
    predicted = {
        "takeoff_xte_max": phases["takeoff"]["cross_track_error_m"]["max"],
        "takeoff_course_deg": math.degrees(
            math.atan2(moved[0] * u[1] - moved[1] * u[0], float(moved @ u))
        ),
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
    table = "\n".join(
        f"  {k:20s} predicted {predicted[k]:8.3f}  flown {flown[k]:8.3f}" for k in predicted
    )
    (tmp_path / "comparison.json").write_text(
        json.dumps({"predicted": predicted, "flown": flown}, indent=1)
    )
    print(table)
    failures = [
        what
        for ok, what in (
            (predicted["xte_p95"] >= flown["xte_p95"], "legs cross-track p95: prediction below"),
            (predicted["xte_max"] >= flown["xte_max"], "legs cross-track max: prediction below"),
            (
                predicted["takeoff_xte_max"] >= flown["takeoff_xte_max"],
                "take-off cross-track max: prediction below",
            ),
            # The climb held off the runway by at least the firmware's course error.
            (
                abs(predicted["takeoff_course_deg"])
                >= abs(flown["takeoff_course_deg"]) - COURSE_TOLERANCE_DEG,
                "take-off course error: prediction below",
            ),
            (predicted["alt_max"] >= flown["alt_max"], "legs altitude error max: prediction below"),
            (
                predicted["alt_mean"] >= flown["alt_mean"] - ALT_MEAN_TOLERANCE_M,
                f"legs altitude error mean: prediction below, by > {ALT_MEAN_TOLERANCE_M} m",
            ),
            # The firmware flies its loiter wider than the item's radius on this airframe
            # (7.5 % at 30 deg of bank: it slips); the prediction must not be narrower.
            (
                predicted["radius_flown"] >= flown["radius_flown"] - RADIUS_TOLERANCE_M,
                "loiter radius: prediction narrower than flown",
            ),
            (
                predicted["widest"] >= flown["widest"] - RADIUS_TOLERANCE_M,
                "loiter entry: prediction narrower than flown",
            ),
            (predicted["seconds_in_threats"] == 0.0, "predicted flight inside a threat"),
            (flown["seconds_in_threats"] == 0.0, "flown track inside a threat"),
        )
        if not ok
    ]
    assert not failures, "; ".join(failures) + "\n" + table


def _boot_sitl(run_dir: Path) -> tuple[subprocess.Popen[bytes], Recorder, int]:
    """ArduPlane SITL at the paper home, its recorder link up and the EKF settled."""
    instance = _free_instance()
    cmd = [SITL, "--model", MODEL, "--speedup", str(SPEEDUP), "--home",
           "47.397742,8.545594,497.5,0", "--defaults", ",".join(DEFAULTS), "-w", "-I",
           str(instance)]  # fmt: skip
    log = (run_dir / "sitl.log").open("w")
    sitl = subprocess.Popen(cmd, cwd=run_dir, stdout=log, stderr=subprocess.STDOUT)
    time.sleep(1)
    rec = Recorder(f"tcp:127.0.0.1:{5760 + 10 * instance}")
    booted = rec.time_s
    rec.pump(60, until=lambda _: rec.time_s - booted > 10.0)
    return sitl, rec, instance


def _run_pumping(rec: Recorder, *argv: str) -> tuple[int, str]:
    """`uavplan ARGV` while the recorder's link is drained (the SITL blocks otherwise)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "mission_planner", *argv],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    while proc.poll() is None:
        rec.pump(0.5)
    return proc.returncode, proc.stdout.read() if proc.stdout else ""


def test_polygon_fences_upload_and_read_back_equal_on_arduplane(tmp_path: Path) -> None:
    """Issue #14 against the firmware: an inclusion and an exclusion polygon and circles go
    up verified by ArduPilot's rules, a download writes the same polygons (to 1e-7 deg) and
    circles (float32 radii) back; the fence storage limit is where our rules put it."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    from dataclasses import replace

    from mission_planner.link.mavlink import MavlinkLink, MissionResult, MissionType
    from mission_planner.link.transfer import (
        ArduPilotRules,
        MissionRefused,
        Timing,
        fence_items,
        upload_items,
    )
    from mission_planner.mission.builder import build_mission_from
    from mission_planner.mission.formats import write_mission
    from mission_planner.mission.formats.qgc_plan import read_plan
    from mission_planner.mission.model import FenceCircle, FencePolygon

    from handmade import paper_zigzag_m

    scenario = load_scenario(ROOT / "missions" / "paper.yaml")
    paper = build_mission_from(scenario, paper_zigzag_m(scenario))
    keep_in = FencePolygon(
        vertices=((47.3801234567, 8.5201234567), (47.4498765432, 8.5198765432),
                  (47.4501111111, 8.6102222222), (47.3799999999, 8.6100000001)),
        inclusion=True,
    )  # fmt: skip
    keep_out = FencePolygon(
        vertices=((47.3900000004, 8.5900000004), (47.3950000005, 8.5990000006), (47.387, 8.6)),
        inclusion=False,
    )
    circle = FenceCircle(latitude_deg=47.41, longitude_deg=8.56, radius_m=5000.25, inclusion=True)
    mission = replace(
        paper,
        fence_polygons=(keep_in, keep_out),
        fence_circles=(*paper.fence_circles, circle),
    )
    plan = write_mission(mission, tmp_path / "fenced.plan")
    sitl, rec, instance = _boot_sitl(tmp_path)
    url = f"tcp:127.0.0.1:{5762 + 10 * instance}"
    try:
        code, out = _run_pumping(rec, "upload", "--connect", url, str(plan))
        assert code == 0, out
        assert "geofence verified: 7 geofence circles and 2 polygons (7 vertices)" in out, out
        back = tmp_path / "back.plan"
        code, out = _run_pumping(rec, "download", "--connect", url, "--out", str(back))
        assert code == 0, out
        got = read_plan(back)
        assert [p.inclusion for p in got.fence_polygons] == [True, False]
        for mine, held in zip(mission.fence_polygons, got.fence_polygons, strict=True):
            assert len(held.vertices) == len(mine.vertices)
            for (a, b), (c, d) in zip(mine.vertices, held.vertices, strict=True):
                assert abs(a - c) <= 0.5e-7 + 1e-12 and abs(b - d) <= 0.5e-7 + 1e-12
        assert [c.inclusion for c in got.fence_circles] == [
            c.inclusion for c in mission.fence_circles
        ]
        for mine_c, held_c in zip(mission.fence_circles, got.fence_circles, strict=True):
            assert held_c.radius_m == float(np.float32(mine_c.radius_m))  # 4.7: float32
        # The storage limit our rules refuse beyond (672 bytes) is the firmware's: 83
        # vertices fit, 84 are refused after the last item ("Fence exceeds storage size").
        rec.link.close()
        with MavlinkLink(f"tcp:127.0.0.1:{5760 + 10 * instance}") as link:
            link.wait_heartbeat(10.0)
            timing = Timing(timeout_s=3.0, item_timeout_s=0.5)
            for count, fits in ((83, True), (84, False)):
                ring = FencePolygon(
                    vertices=tuple(
                        (47.4 + 0.01 * math.sin(2 * math.pi * k / count),
                         8.55 + 0.01 * math.cos(2 * math.pi * k / count))
                        for k in range(count)
                    )
                )  # fmt: skip
                items = fence_items((), (ring,))
                refused = None
                try:
                    upload_items(link, items, mission_type=MissionType.FENCE, timing=timing)
                except MissionRefused as exc:
                    refused = exc.result
                assert refused == (None if fits else MissionResult.ERROR), count
                try:
                    ArduPilotRules().check_fence_items(items)
                    ours = True
                except UserError:
                    ours = False
                assert ours == fits, count
    finally:
        sitl.terminate()
        try:
            sitl.wait(10)
        except subprocess.TimeoutExpired:
            sitl.kill()
            sitl.wait(10)
