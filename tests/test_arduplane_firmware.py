"""Our prediction of the flight against the real ArduPlane firmware (SITL), flown and
measured the same way: the 22 m/s paper variant planned (its take-off a straight climb and
a spiral up to the start near home: NAV_TAKEOFF, NAV_LOITER_TO_ALT), uploaded with
`uavplan upload --apply-params`, flown in AUTO on ArduPlane's `plane` model, and the flown
track scored with flightsim.score's functions against the planned path and the loiter
circle. The prediction must not be optimistic: its legs cross-track p95 and maximum and
its altitude error mean at least the flown ones, its loiter no narrower than the flown
one, no second in a threat for either; the spiral flown no wider, climbing no slower and
leaving no later than planned.

Skipped unless the environment names the firmware (docs/flightsim.md, "Calibration
against the firmware"):

    ARDUPLANE_SITL=/path/to/build/sitl/bin/arduplane
    ARDUPLANE_DEFAULTS=/path/to/Tools/autotest/models/plane.parm   (comma-separated list)
    ARDUPLANE_MODEL=plane                  (optional; the SITL model, default plane)
    ARDUPLANE_ARSPD_RATIO=keep | <number>  (optional; see _airspeed_ratio)
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mission_planner.atmosphere import tas_from_eas
from mission_planner.errors import UavplanError
from mission_planner.firmware.ardupilot import LOITER_ALT_REACHED_M
from mission_planner.mission.model import Mission
from mission_planner.path.climb import EXIT_MARGIN_CAP_DEG
from mission_planner.world.scenario_file import load_scenario

from firmware import (
    Recorder,
    compare,
    fly_to_the_loiter,
    measure,
    plan_scenario,
    predicted,
    run_pumping,
    stop,
    upload,
)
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
    """The paper scenario at 22 m/s (the `plane` model's speed), on the J3Cub the
    calibration was measured with (named: `auto` now gives the trainer, first); 3 deg of
    dive (its glide) and 38 deg of bank (its level-turn limit at 22 m/s)."""
    data = paper_data()
    data["name"] = "paper22"
    data["vehicle"].update(cruise_speed_m_s=22, max_dive_deg=3)
    data["simulation"].update(aircraft="J3Cub", max_bank_deg=38)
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


def _fly(run_dir: Path, heading_deg: float, run: dict[str, Any]) -> Recorder:
    """Fly the planned mission.plan on the firmware; the recording."""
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
        ratio = _airspeed_ratio(rec, float(run["altitude_m"]))
        if ratio is not None:
            rec.param("ARSPD_RATIO", ratio)
        booted = rec.time_s
        rec.pump(120, until=lambda _: rec.time_s - booted > 40.0)  # GPS and EKF settle
        upload(rec, run, f"tcp:127.0.0.1:{5762 + 10 * instance}", run_dir)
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
        fly_to_the_loiter(rec, run, sitl, sim_s=SIM_CAP_S, wall_s=WALL_CAP_S)
        return rec
    finally:
        stop(sitl)
        log.close()


def test_the_prediction_is_not_optimistic_against_arduplane(tmp_path: Path) -> None:
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    run = plan_scenario(paper22(), tmp_path)
    rec = _fly(tmp_path, float(run["plan"]["takeoff"]["heading_deg"]), run)
    _assert_spiral_not_optimistic(rec, run)
    flown = measure(rec, run)
    rows = np.array(rec.rows)  # the flown track beside the prediction, for a look
    np.savetxt(tmp_path / "flown.csv", rows, delimiter=",", header="time_s,lat,lon,alt_amsl")
    # The firmware flies its loiter wider than the item's radius on this airframe (7.5 %
    # at 30 deg of bank: it slips); the prediction must not be narrower.
    compare(
        predicted(run),
        flown,
        alt_mean_tolerance_m=ALT_MEAN_TOLERANCE_M,
        radius_tolerance_m=RADIUS_TOLERANCE_M,
        course_tolerance_deg=COURSE_TOLERANCE_DEG,
        tmp_path=tmp_path,
    )


def _spiral_flown(rec: Recorder, run: dict[str, Any]) -> dict[str, float]:
    """The spiral climb as the firmware flew it, from its track: the radius round the
    planned centre once settled (after the first turn), the steady climb rate (50 m clear
    of its ends), and how many degrees round the circle before the planned tangent point
    it left (the last sample on the circle once at its altitude)."""
    spiral = run["plan"]["takeoff"]["spiral"]
    rows = np.array(rec.rows)
    xyz = run["geo"].to_local(rows[:, 1:4])
    centre = np.array(spiral["center_enu_m"])
    flown_m = float(spiral["flown_radius_m"])
    distance = np.hypot(*(xyz[:, :2] - centre).T)
    near = distance < 1.5 * flown_m
    start = int(np.argmax(near & (xyz[:, 2] > spiral["entry_altitude_m"] - 5.0)))
    top = spiral["altitude_m"] - LOITER_ALT_REACHED_M
    reached = start + int(np.argmax(xyz[start:, 2] >= top))
    leaving = reached + int(np.argmax(distance[reached:] > flown_m + 30.0))
    exit_at = max(reached, leaving - 1)
    lap_s = (
        2 * math.pi * flown_m / float(run["plan"]["scenario_spec"]["vehicle"]["cruise_speed_m_s"])
    )
    settled = slice(start + int(np.argmax(rows[start:, 0] > rows[start, 0] + lap_s)), reached)
    climbing = (xyz[start:reached, 2] > spiral["entry_altitude_m"] + 50.0) & (
        xyz[start:reached, 2] < spiral["altitude_m"] - 50.0
    )
    t, z = rows[start:reached, 0][climbing], xyz[start:reached, 2][climbing]
    a_flown = math.atan2(*(xyz[exit_at, 1::-1] - centre[::-1]))
    a_plan = math.atan2(spiral["exit_enu_m"][1] - centre[1], spiral["exit_enu_m"][0] - centre[0])
    early = math.degrees((a_flown - a_plan) * (1 if spiral["clockwise"] else -1))
    return {
        "radius_m": float(distance[settled].max()),
        "climb_rate_m_s": float(np.polyfit(t, z, 1)[0]),
        "exit_early_deg": (early + 180.0) % 360.0 - 180.0,
    }


def _assert_spiral_not_optimistic(rec: Recorder, run: dict[str, Any]) -> None:
    """The spiral's prediction against the firmware: flown no wider than the planned flown
    radius, climbing no slower than planned, leaving between the tangent point and
    EXIT_MARGIN_CAP_DEG before it (where the check covers the exit line)."""
    spiral = run["plan"]["takeoff"].get("spiral")
    assert spiral is not None, "the 22 m/s paper variant climbs in a spiral near home"
    flown = _spiral_flown(rec, run)
    print(f"spiral on ArduPlane: {flown} against {spiral}")
    assert flown["radius_m"] <= spiral["flown_radius_m"] + RADIUS_TOLERANCE_M
    assert flown["climb_rate_m_s"] >= spiral["climb_rate_m_s"]
    assert 0.0 <= flown["exit_early_deg"] <= EXIT_MARGIN_CAP_DEG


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


def _fenced_paper_mission() -> Mission:
    """The paper mission with an inclusion and an exclusion polygon (vertices finer than
    1e-7 deg) and an inclusion circle (a radius finer than float32) added to its fence."""
    from dataclasses import replace

    from mission_planner.mission.builder import build_mission_from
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
    return replace(
        paper,
        fence_polygons=(keep_in, keep_out),
        fence_circles=(*paper.fence_circles, circle),
    )


def _assert_same_fence(mission: Mission, got: Mission) -> None:
    """`got`'s fence is `mission`'s as ArduPilot stores it: polygons to 1e-7 deg, circle
    radii in float32."""
    assert [p.inclusion for p in got.fence_polygons] == [True, False]
    for mine, held in zip(mission.fence_polygons, got.fence_polygons, strict=True):
        assert len(held.vertices) == len(mine.vertices)
        for (a, b), (c, d) in zip(mine.vertices, held.vertices, strict=True):
            assert abs(a - c) <= 0.5e-7 + 1e-12 and abs(b - d) <= 0.5e-7 + 1e-12
    assert [c.inclusion for c in got.fence_circles] == [c.inclusion for c in mission.fence_circles]
    for mine_c, held_c in zip(mission.fence_circles, got.fence_circles, strict=True):
        assert held_c.radius_m == float(np.float32(mine_c.radius_m))  # 4.7: float32


def _assert_fence_storage_limit(instance: int) -> None:
    """The storage limit our rules refuse beyond (672 bytes) is the firmware's: 83
    vertices fit, 84 are refused after the last item ("Fence exceeds storage size")."""
    from mission_planner.link.errors import MissionRefused
    from mission_planner.link.mavlink import MavlinkLink, MissionResult, MissionType
    from mission_planner.link.transfer import (
        ArduPilotRules,
        Timing,
        fence_items,
        upload_items,
    )
    from mission_planner.mission.model import FencePolygon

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
                refused = exc.mission_result
            assert refused == (None if fits else MissionResult.ERROR), count
            try:
                ArduPilotRules().check_fence_items(items)
                ours = True
            except UavplanError:
                ours = False
            assert ours == fits, count


def test_polygon_fences_upload_and_read_back_equal_on_arduplane(tmp_path: Path) -> None:
    """Issue #14 against the firmware: an inclusion and an exclusion polygon and circles go
    up verified by ArduPilot's rules, a download writes the same polygons (to 1e-7 deg) and
    circles (float32 radii) back; the fence storage limit is where our rules put it."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    from mission_planner.mission.formats import write_mission
    from mission_planner.mission.formats.qgc_plan import read_plan

    mission = _fenced_paper_mission()
    plan = write_mission(mission, tmp_path / "fenced.plan")
    sitl, rec, instance = _boot_sitl(tmp_path)
    url = f"tcp:127.0.0.1:{5762 + 10 * instance}"
    try:
        code, out = run_pumping(rec, "upload", "--connect", url, str(plan))
        assert code == 0, out
        assert "geofence verified: 7 geofence circles and 2 polygons (7 vertices)" in out, out
        back = tmp_path / "back.plan"
        code, out = run_pumping(rec, "download", "--connect", url, "--out", str(back))
        assert code == 0, out
        _assert_same_fence(mission, read_plan(back))
        rec.link.close()
        _assert_fence_storage_limit(instance)
    finally:
        stop(sitl)
