"""The planned paper mission against `uavplan sitl`, end to end through the command line:
what a user who uploads to ArduPlane does, with every point the real firmware exposed as a
regression (verify by its storage rules, download/upload converging, waiting for a booting
vehicle, refusing a vehicle whose parameters would fly another mission)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from mission_planner.atmosphere import tas_from_eas
from mission_planner.mission.formats import read_mission
from mission_planner.mission.formats.param_file import read_param_file

from helpers import MISSIONS, run_cli
from peers import SitlProcess, free_udp_port

pytestmark = pytest.mark.slow
PAPER = MISSIONS / "paper.yaml"


def uavplan(*argv: str, timeout_s: float = 120) -> subprocess.CompletedProcess[str]:
    return run_cli(*argv, timeout_s=timeout_s)


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper mission as `uavplan plan` writes it: mission.plan, .waypoints, .param."""
    out = tmp_path_factory.mktemp("paper")
    proc = uavplan("plan", str(PAPER), "--seed", "1", "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture
def vehicle() -> Iterator[list[SitlProcess]]:
    started: list[SitlProcess] = []
    yield started
    for v in started:
        v.stop()


def _start(started: list[SitlProcess], *extra: str, ready: str = "ready:") -> str:
    """A vehicle sending to a free port (as ArduPilot SITL does); the URL to listen on."""
    port = free_udp_port()
    started.append(
        SitlProcess(PAPER, f"udpout:127.0.0.1:{port}", *extra, speedup=50.0, ready=ready)
    )
    return f"udpin:127.0.0.1:{port}"


def test_the_paper_mission_verifies_and_download_upload_cycles_converge(
    planned: Path, vehicle: list[SitlProcess], tmp_path: Path
) -> None:
    url = _start(vehicle, "--params", str(planned / "mission.param"))
    up = uavplan("upload", str(planned / "mission.plan"), "--connect", url)
    assert up.returncode == 0, up.stdout + up.stderr
    assert "verified" in up.stdout and "geofence verified" in up.stdout, up.stdout
    previous = None
    for cycle in range(3):
        back = tmp_path / f"cycle{cycle}.plan"
        down = uavplan("download", "--connect", url, "--out", str(back))
        assert down.returncode == 0, down.stderr
        again = uavplan("upload", str(back), "--connect", url, "--ignore-params")
        assert again.returncode == 0, again.stdout + again.stderr
        assert "verified" in again.stdout
        items = read_mission(back).items
        if previous is not None:  # nothing changes once stored: truncation cannot compound
            assert items == previous
        previous = items
    # The vehicle keeps altitudes in whole centimetres, as ArduPlane: so does the download.
    stored = read_mission(tmp_path / "cycle0.plan").items
    assert all(abs(i.altitude_m * 100 - round(i.altitude_m * 100)) < 1e-6 for i in stored)


def test_an_upload_started_while_the_vehicle_boots_succeeds_once_it_is_ready(
    planned: Path, vehicle: list[SitlProcess]
) -> None:
    params = ("--params", str(planned / "mission.param"))
    url = _start(vehicle, *params, "--boot-s", "8", ready="link up:")
    started = time.monotonic()
    up = uavplan("upload", str(planned / "mission.plan"), "--connect", url)
    assert up.returncode == 0, up.stdout + up.stderr
    assert "verified" in up.stdout
    assert time.monotonic() - started > 8 / 50 * 0.9  # it did wait for the boot to end


def test_a_vehicle_whose_airspeed_maximum_is_30_is_refused_then_set_and_flies_45(
    planned: Path, vehicle: list[SitlProcess], tmp_path: Path
) -> None:
    out = tmp_path / "flight"
    params = ("--params", str(planned / "mission.param"), "--param", "AIRSPEED_MAX=30")
    url = _start(vehicle, *params, "--out", str(out))
    refused = uavplan("upload", str(planned / "mission.plan"), "--connect", url)
    assert refused.returncode == 1, refused.stdout + refused.stderr
    needed = read_param_file(planned / "mission.param")["AIRSPEED_MAX"]
    message = refused.stdout + refused.stderr
    assert "AIRSPEED_MAX is 30 on the vehicle" in message, message
    assert f"at least {needed:g}" in message, message
    applied = uavplan("upload", str(planned / "mission.plan"), "--connect", url, "--apply-params")
    assert applied.returncode == 0, applied.stdout + applied.stderr
    assert f"set AIRSPEED_MAX to {needed:g} on the vehicle (was 30" in applied.stderr
    assert "verified" in applied.stdout
    _fly(url)
    vehicle[0].wait_for("wrote", timeout_s=400)  # flight.csv and validation.json
    flown = np.genfromtxt(out / "flight.csv", delimiter=",", names=True)
    speed = read_mission(planned / "mission.plan").items[2].param2  # the EAS sent
    cruise = flown["airspeed_m_s"][len(flown) // 4 : 3 * len(flown) // 4]  # on the legs
    expected = tas_from_eas(speed, float(np.median(flown["z_m"])))
    assert expected == pytest.approx(45.0, rel=0.01)
    assert float(np.median(cruise)) == pytest.approx(45.0, rel=0.05)


def _fly(url: str) -> None:
    """Arm and switch to AUTO, as a ground station does."""
    import os

    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(url, source_system=250, source_component=190)
    try:
        assert conn.wait_heartbeat(timeout=10) is not None
        for command, params in ((400, (1,)), (176, (1, 10))):  # ARM, DO_SET_MODE AUTO
            p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
            conn.mav.command_long_send(1, 1, command, 0, *p)
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
                if ack is not None and ack.command == command:
                    assert ack.result == 0, (command, ack.result)
                    break
            else:
                raise AssertionError(f"no COMMAND_ACK for {command}")
    finally:
        conn.close()
