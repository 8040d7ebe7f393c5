"""The must-show of #26: the paper mission, uploaded to `uavplan sitl` over MAVLink on
127.0.0.1 and flown there in AUTO, is `validate`'s prediction of it, within 1 m at every
second of the flight, on the vehicle's own (simulated) clock.

The prediction compared is validate's of the file uploaded (mission.plan), which validate
flies as the vehicle holds it (`held_mission`: ArduPlane keeps latitude and longitude in
1e-7 degrees and altitudes in whole centimetres, and a flight's discrete moments, a waypoint
reached one control period sooner, the take-off roll, turn centimetres of waypoint into
metres of track; docs/sitl.md, "Same flight as validate"). What the telemetry itself loses
is bounded below: GLOBAL_POSITION_INT carries 1e-7 degrees and millimetres, time_boot_ms whole
milliseconds.
"""

from __future__ import annotations

import math
import os
import re
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flightsim.autopilot import PHASES
from flightsim.settings import simulation_spec
from flightsim.validate import validate
from mission_planner.mission.formats import read_mission
from mission_planner.mission.plan_file import read_plan_json
from mission_planner.world.scenario_file import load_scenario

from helpers import MISSIONS, run_cli
from peers import LOCALHOST, SitlProcess, free_udp_port

pytestmark = pytest.mark.slow
PAPER = MISSIONS / "paper.yaml"
SPEEDUP = 50.0
MATCH_M = 1.0  # the bar
# What GLOBAL_POSITION_INT and time_boot_ms lose: half of 1e-7 degrees of latitude and of
# longitude (at the paper's 47.4 N), half a millimetre of altitude, and the position moved
# in half a millisecond at 50 m/s (the prediction is interpolated at the time stamped).
DEG_M = 111_320.0  # metres per degree of latitude
QUANTISATION_M = math.hypot(0.5e-7 * DEG_M, 0.5e-7 * DEG_M * math.cos(math.radians(47.4)), 5e-4)
QUANTISATION_M += 0.5e-3 * 50.0
ROUNDING_S = 0.5e-3  # time_boot_ms: the simulated time rounded to the millisecond


def _messages(conn, seconds: float) -> Iterator[Any]:  # type: ignore[no-untyped-def]
    """Every message `conn` receives for `seconds` of wall time (a guard against a hang,
    never a measure: the flight is timed by the vehicle's clock)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        yield from filter(None, [conn.recv_match(blocking=True, timeout=0.5)])


def _flown_track(url: str, vehicle: SitlProcess) -> np.ndarray:
    """Arm, AUTO, and every GLOBAL_POSITION_INT until the vehicle says the mission is
    complete: rows of (time_boot_ms, lat 1e-7 deg, lon 1e-7 deg, alt mm)."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(url, source_system=250, source_component=190)
    rows: list[tuple[int, int, int, int]] = []
    acks: set[int] = set()
    try:
        assert conn.wait_heartbeat(timeout=10) is not None
        for command, params in ((400, (1,)), (176, (1, 10))):  # ARM, DO_SET_MODE AUTO
            p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
            conn.mav.command_long_send(1, 1, command, 0, *p)
        # 760 s of flight: 15 s at 50x, longer on a loaded machine.
        for msg in _messages(conn, 400.0):
            kind = msg.get_type()
            if kind == "COMMAND_ACK":
                assert msg.result == 0, (msg.command, msg.result)
                acks.add(msg.command)
            elif kind == "GLOBAL_POSITION_INT" and acks == {400, 176}:
                rows.append((msg.time_boot_ms, msg.lat, msg.lon, msg.alt))
            elif kind == "STATUSTEXT" and msg.text.startswith("Mission"):
                assert msg.text == "Mission complete", msg.text
                return np.array(rows, dtype=float)
    finally:
        conn.close()
    raise AssertionError(f"no end of mission within 400 s:\n{''.join(vehicle.output)}")


def test_the_paper_mission_flown_in_the_sitl_is_validates_prediction(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    planned = run_cli("plan", str(PAPER), "--seed", "1", "--out", str(out), "--quiet")
    assert planned.returncode == 0, planned.stderr
    port = free_udp_port()
    url = f"udpin:{LOCALHOST}:{port}"
    params = ("--params", str(out / "mission.param"))  # what --apply-params would set
    vehicle = SitlProcess(PAPER, f"udpout:{LOCALHOST}:{port}", *params, speedup=SPEEDUP)
    try:
        up = run_cli("upload", str(out / "mission.plan"), "--connect", url)
        assert up.returncode == 0, up.stdout + up.stderr
        track = _flown_track(url, vehicle)
    finally:
        vehicle.stop()
    started = re.search(r"flying the mission from (-?[0-9.]+) s", "".join(vehicle.output))
    assert started is not None, vehicle.output
    flight_time_s = track[:, 0] / 1000.0 - float(started.group(1))

    scenario = load_scenario(PAPER)
    predicted = validate(
        read_mission(out / "mission.plan"),
        scenario,
        simulation_spec(scenario),  # calm air: the scenario's own simulation section
        plan=read_plan_json(out / "plan.json"),
    ).log
    assert predicted.completed
    geo = scenario.frame.geo
    flown = geo.to_local(np.stack([track[:, 1] * 1e-7, track[:, 2] * 1e-7, track[:, 3] / 1e3], -1))
    expected = geo.to_local(
        np.stack([predicted.latitude_deg, predicted.longitude_deg, predicted.altitude_m], -1)
    )
    errors = []
    for second in range(math.ceil(predicted.time_s[-1])):
        # The flight's own samples: before it starts the vehicle stands at home as it
        # did before arming (its reference point 1.3 m from the flight's first one). The
        # flight's clock starts at its first state (predicted.time_s[0], 8 ms), so a
        # message sent from the parked vehicle at the moment the flight was made carries
        # a time up to then (and time_boot_ms rounds to the millisecond): only later
        # samples are the flight's for certain.
        flights = flight_time_s > predicted.time_s[0] + ROUNDING_S
        i = int(np.argmin(np.where(flights, np.abs(flight_time_s - second), np.inf)))
        t = flight_time_s[i]
        assert abs(t - second) <= 0.5, f"no GLOBAL_POSITION_INT within 0.5 s of {second} s"
        there = [np.interp(t, predicted.time_s, expected[:, k]) for k in range(3)]
        errors.append(float(np.linalg.norm(flown[i] - there)))
    worst = int(np.argmax(errors))
    # The whole flight measured: every second of the prediction, from the take-off through
    # the legs to the loiter (the spiral climb made it shorter than the 700 s of the straight).
    assert predicted.phase_index is not None
    assert set(predicted.phase_index.tolist()) == set(range(len(PHASES)))
    assert len(errors) == math.ceil(predicted.time_s[-1])
    assert errors[worst] <= MATCH_M, f"{errors[worst]:.3f} m off the prediction at {worst} s"
    # Within what the telemetry and its clock can carry: the same flight, not a close one
    # (the vehicle's messages come at its 10 Hz control steps, which the log samples).
    assert max(errors) <= QUANTISATION_M, f"{max(errors):.4f} m"
