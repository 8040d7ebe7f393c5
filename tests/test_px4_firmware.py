"""Our PX4 prediction of the flight against a real PX4 firmware (SITL, its built-in SIH
airplane), flown and measured the same way: a 22 m/s paper variant planned for PX4,
uploaded with `uavplan upload --apply-params`, flown as PX4 flies a mission from its
runway take-off to the loiter, and the flown track scored with flightsim.score's functions
against the planned path. The prediction must not be optimistic (tests/firmware.py's
`compare`, as for ArduPlane).

Skipped unless the environment names the firmware (docs/flightsim.md, "PX4 against its
firmware"):

    PX4_SITL=/path/to/build/px4_sitl_default/bin/px4
    PX4_SITL_ETC=/path/to/build/px4_sitl_default/etc   (optional; default: beside bin/)
    PX4_SITL_AUTOSTART=10041                           (optional; the SIH airplane)
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from firmware import (
    Recorder,
    compare,
    fly_to_the_loiter,
    measure,
    plan_scenario,
    predicted,
    stop,
    upload,
)
from helpers import paper_data

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

pytestmark = pytest.mark.slow

SITL = os.environ.get("PX4_SITL", "")
ETC = os.environ.get("PX4_SITL_ETC", "") or str(Path(SITL).parent.parent / "etc")
AUTOSTART = os.environ.get("PX4_SITL_AUTOSTART", "10041")  # sihsim_airplane
SPEEDUP = 10
GCS_PORT = 14550  # PX4 SITL's ground-station link sends here
ONBOARD_PORT = 14540  # and its onboard (API) link here
SIM_CAP_S = 2500.0  # simulated seconds after the start (the flight takes about 1600)
WALL_CAP_S = 900.0
AUTO_MAIN, MISSION_SUB = 4, 4  # PX4's custom mode AUTO.MISSION
ALT_MEAN_TOLERANCE_M = 0.1
RADIUS_TOLERANCE_M = 1.0
COURSE_TOLERANCE_DEG = 0.05
# The SIH airplane's thrust at full throttle: its airframe's 6 N flies it at 14 m/s at most
# at 1500 m AMSL (measured), so the 22 m/s of the comparison needs more.
SIH_THRUST_N = float(os.environ.get("PX4_SIH_T_MAX", "15"))


def _skip_reason() -> str | None:
    if not SITL or not (Path(SITL).is_file() and os.access(SITL, os.X_OK)):
        return "PX4_SITL does not name an executable PX4 SITL binary (bin/px4)"
    if not Path(ETC).is_dir():
        return "PX4_SITL_ETC is not the SITL build's etc directory"
    for port in (GCS_PORT, ONBOARD_PORT):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                return f"UDP port {port} is taken (another PX4 SITL's link?)"
    return None


def paper22_sih() -> dict[str, Any]:
    """The ArduPlane calibration's 22 m/s paper variant (the J3Cub in our flight), for PX4,
    fitted to the SIH airplane, which starts on its wheels pointing north (its initial
    attitude is not a parameter): the runway heading is 0, so the goal and the threats are
    mirrored through home (the climb north then turns back onto a first leg to the south,
    as the planner's own choice for the paper would), and the terrain is the paper's base
    without its three peaks (one rises across a northward climb from home)."""
    data = paper_data()
    data["name"] = "paper22-sih"
    data["goal"] = [-data["goal"][0], -data["goal"][1], data["goal"][2]]
    for threat in data["threats"]:
        threat["center"] = [-threat["center"][0], -threat["center"][1]]
    data["terrain"]["peaks"] = []
    data["terrain"]["base"]["amplitude"] = 0.3
    data["vehicle"].update(cruise_speed_m_s=22, max_dive_deg=3)
    data["simulation"].update(aircraft="J3Cub", max_bank_deg=38)
    data["mission"] = {"firmware": "px4", "takeoff": {"heading_deg": 0}}
    return data


def _command(rec: Recorder, command: int, *params: float) -> int | None:
    """COMMAND_LONG until acknowledged; its result."""
    for _ in range(10):
        rec.command(command, *params)
        ack = rec.pump(2, until=lambda m: m.get_type() == "COMMAND_ACK" and m.command == command)
        if ack is not None:
            return int(ack.result)
    return None


def _fly(run: dict[str, Any], run_dir: Path) -> Recorder:
    """Fly run's mission.plan on PX4 SITL; the recording."""
    home = run["geo"]
    rootfs = run_dir / "rootfs"
    rootfs.mkdir()
    env = {
        **os.environ,
        "PX4_SYS_AUTOSTART": AUTOSTART,
        "PX4_SIMULATOR": "sihsim",
        "PX4_SIM_MODEL": "sihsim_airplane",
        "HEADLESS": "1",
        "PX4_SIM_SPEED_FACTOR": str(SPEEDUP),
        "PX4_HOME_LAT": f"{home.latitude_deg:.7f}",
        "PX4_HOME_LON": f"{home.longitude_deg:.7f}",
        "PX4_HOME_ALT": f"{home.altitude_m:.2f}",
    }
    nice = ["nice", "-n", "10"] if shutil.which("nice") else []
    log = (run_dir / "sitl.log").open("w")
    sitl = subprocess.Popen(
        [*nice, SITL, "-d", ETC], cwd=rootfs, env=env, stdin=subprocess.DEVNULL,
        stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:
        rec = Recorder(f"udpin:127.0.0.1:{GCS_PORT}", dialect="common")
        position = mavutil.mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
        _command(rec, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, position, 1e5)  # 10 Hz
        booted = rec.time_s
        rec.pump(120, until=lambda _: rec.rows and rec.time_s - booted > 20.0)  # EKF, GPS
        rec.param("SIH_T_MAX", SIH_THRUST_N)
        upload(rec, run, f"udpin:127.0.0.1:{ONBOARD_PORT}", run_dir)
        rec.pump(3)  # PX4 checks the mission it was sent
        mode = mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert _command(rec, mavutil.mavlink.MAV_CMD_DO_SET_MODE, mode, AUTO_MAIN, MISSION_SUB) == 0
        for _ in range(10):
            _command(rec, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            rec.pump(1)
            if rec.armed:
                break
        assert rec.armed, "not armed: " + "; ".join(t for _, t in rec.texts[-5:])
        fly_to_the_loiter(rec, run, sitl, sim_s=SIM_CAP_S, wall_s=WALL_CAP_S)
        return rec
    finally:
        stop(sitl)
        log.close()


def test_the_px4_prediction_is_not_optimistic_against_px4(tmp_path: Path) -> None:
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    run = plan_scenario(paper22_sih(), tmp_path)
    rec = _fly(run, tmp_path)
    rows = np.array(rec.rows)
    np.savetxt(tmp_path / "flown.csv", rows, delimiter=",", header="time_s,lat,lon,alt_amsl")
    compare(
        predicted(run),
        measure(rec, run),
        alt_mean_tolerance_m=ALT_MEAN_TOLERANCE_M,
        radius_tolerance_m=RADIUS_TOLERANCE_M,
        course_tolerance_deg=COURSE_TOLERANCE_DEG,
        tmp_path=tmp_path,
    )
