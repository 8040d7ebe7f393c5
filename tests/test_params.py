"""The MAVLink parameter protocol: values on the wire (both integer conventions), the
vehicle side, `uavplan params get/set/pull` and the upload's parameter check, against real
peers on 127.0.0.1: MAVSDK's ParamServer, our pymavlink vehicle (a vehicle without the
protocol, one that clamps or refuses, an older ArduPlane's names) behind a lossy relay,
the SITL vehicle (`uavplan sitl`), and MAVProxy as a second ground station."""

from __future__ import annotations

import math
import re
import struct
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink import mavutil

from flightsim.sitl.param_server import BROADCAST, ParamServer, Reply, Sender
from flightsim.sitl.params import VehicleParams
from mission_planner import cli
from mission_planner.cli import exit_code
from mission_planner.errors import InputError, MissionFileError, UavplanError
from mission_planner.firmware.params import INT8, INT16, INT32, REAL32, ParamSpec
from mission_planner.link.clock import Clock
from mission_planner.link.errors import (
    NoParamProtocol,
    ParamCheckFailed,
    ParamRejected,
    TransferError,
)
from mission_planner.link.mavlink import (
    MavlinkLink,
    ParamRequest,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamType,
    ParamValue,
    param_from_wire,
    param_to_wire,
)
from mission_planner.link.params import (
    check_params,
    read_all,
    read_param,
    read_values,
    set_param,
)
from mission_planner.link.session import Session, connected
from mission_planner.mission.formats import write_mission
from mission_planner.mission.formats.param_file import (
    format_value,
    parse_number,
    parse_param_file,
    read_param_file,
    write_param_file,
)
from mission_planner.mission.model import (
    HomePosition,
    MavAutopilot,
    MavCmd,
    MavFrame,
    MavType,
    Mission,
    MissionItem,
    home_item,
)
from mission_planner.mission.params import needs_from_values

from peers import (
    LOCALHOST,
    LimitedParams,
    LossyRelay,
    MavproxyConsole,
    MavsdkAutopilot,
    PymavlinkVehicle,
    free_udp_port,
    sitl_process,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "missions" / "paper.yaml"
HOME = HomePosition(latitude_deg=47.397742, longitude_deg=8.545594, altitude_m=497.5)
# For a 127.0.0.1 round trip: reads wait a sixth of this (50 ms), as the mission tests do.
FAST = ("--timeout", "0.3", "--retries", "5")
SITL_FLAGS = ("--timeout", "0.6")  # the SITL vehicle answers from a loop of up to 20 ms

INT_RANGES = {
    ParamType.UINT8: (0, 2**8 - 1),
    ParamType.INT8: (-(2**7), 2**7 - 1),
    ParamType.UINT16: (0, 2**16 - 1),
    ParamType.INT16: (-(2**15), 2**15 - 1),
    ParamType.UINT32: (0, 2**32 - 1),
    ParamType.INT32: (-(2**31), 2**31 - 1),
}

# An ArduPlane parameter table of our own (names the mission checks and a few others), so
# that these tests do not follow every change to the SITL vehicle's.
TABLE = (
    ParamSpec(name="FORMAT_VERSION", type=INT16, default=13),
    ParamSpec(name="AIRSPEED_MAX", type=INT16, default=22),
    ParamSpec(name="AIRSPEED_MIN", type=INT16, default=9),
    ParamSpec(name="ROLL_LIMIT_DEG", type=REAL32, default=45),
    ParamSpec(name="WP_RADIUS", type=INT16, default=90),
    ParamSpec(name="FENCE_ENABLE", type=INT8, default=0),
    ParamSpec(name="THR_MAX", type=INT8, default=100),
    *(ParamSpec(name=f"EXTRA_{i:02d}", type=REAL32, default=i / 4) for i in range(24)),
)
# An ArduPlane from before the renames: ARSPD_FBW_MAX, and LIM_ROLL_CD in centidegrees.
OLD_TABLE = (
    ParamSpec(name="FORMAT_VERSION", type=INT16, default=13),
    ParamSpec(name="ARSPD_FBW_MAX", type=INT16, default=22),
    ParamSpec(name="LIM_ROLL_CD", type=INT16, default=4500),
)


def uavplan(*argv: str) -> int:
    return cli.main(list(argv))


def small_mission() -> Mission:
    items = [home_item(HOME)]
    for seq in range(1, 5):
        items.append(
            MissionItem(
                seq=seq,
                frame=MavFrame.GLOBAL_RELATIVE_ALT,
                command=MavCmd.NAV_WAYPOINT,
                latitude_deg=HOME.latitude_deg + 0.001 * seq,
                longitude_deg=HOME.longitude_deg + 0.0005 * seq,
                altitude_m=100.0,
            )
        )
    return Mission(items=tuple(items), planned_home=HOME)


def mission_files(folder: Path, needs: dict[str, float] | None) -> Path:
    """FOLDER/mission.plan and (with `needs`) its mission.param, as the planner writes it."""
    plan = folder / "mission.plan"
    write_mission(small_mission(), plan)
    if needs is not None:
        write_param_file(needs, folder / "mission.param", comments=["written by the test"])
    return plan


# ---------------------------------------------------------------------------------------
# Values on the wire: no peer needed.


@given(st.data())
def test_integer_values_cross_the_wire_exactly(data: st.DataObject) -> None:
    param_type = data.draw(st.sampled_from(sorted(INT_RANGES)))
    low, high = INT_RANGES[param_type]
    value = data.draw(st.integers(low, high))
    raw = param_to_wire(value, param_type, c_cast=False)
    assert len(raw) == 4
    assert param_from_wire(raw, param_type, c_cast=False) == value
    if abs(value) <= 2**24:  # ArduPilot's C cast is exact as far as float32's integers go
        cast = param_to_wire(value, param_type, c_cast=True)
        assert cast == struct.pack("<f", value)
        assert param_from_wire(cast, param_type, c_cast=True) == value


@given(st.floats(width=32, allow_nan=False))
def test_real_values_cross_the_wire_as_float32(value: float) -> None:
    for c_cast in (False, True):
        raw = param_to_wire(value, ParamType.REAL32, c_cast=c_cast)
        assert param_from_wire(raw, ParamType.REAL32, c_cast=c_cast) == value


@pytest.mark.parametrize(
    ("value", "param_type", "c_cast", "raw"),
    [
        (7, ParamType.INT32, False, "07000000"),
        (7, ParamType.INT32, True, "0000e040"),  # 7.0f
        (-1, ParamType.INT8, False, "ff000000"),
        (-1, ParamType.INT32, False, "ffffffff"),  # a quiet NaN as a float
        (-8388607, ParamType.INT32, False, "010080ff"),  # a signalling NaN as a float
        (16777217, ParamType.INT32, False, "01000001"),  # past float32's integers
        (16777217, ParamType.INT32, True, "0000804b"),  # ... so the cast rounds: 2**24
        (65535, ParamType.UINT16, False, "ffff0000"),
        (22.5, ParamType.REAL32, False, "0000b441"),  # what MAVSDK sends for 22.5
    ],
)
def test_wire_bytes(value: float, param_type: int, c_cast: bool, raw: str) -> None:
    assert param_to_wire(value, param_type, c_cast=c_cast).hex() == raw


@pytest.mark.parametrize(
    ("value", "param_type"),
    [(300, ParamType.INT8), (2.5, ParamType.INT16), (-1, ParamType.UINT8),
     (math.nan, ParamType.INT32), (1e39, ParamType.REAL32)],
)  # fmt: skip
def test_values_a_type_cannot_hold_are_refused(value: float, param_type: int) -> None:
    with pytest.raises(ValueError, match="expected"):
        param_to_wire(value, param_type, c_cast=False)


# ---------------------------------------------------------------------------------------
# The vehicle side, as messages in and out.


def test_the_vehicle_side_answers_reads_lists_and_sets_as_ardupilot_does() -> None:
    store = VehicleParams(specs=TABLE)
    server = ParamServer(store, values_per_poll=10)
    gcs = (255, 190)
    [(value, to)] = server.handle(ParamRequestRead(name="AIRSPEED_MAX"), gcs, 0.0)
    assert to == gcs
    assert value == ParamValue(
        name="AIRSPEED_MAX", value=22.0, param_type=INT16, count=len(TABLE), index=1
    )
    [(by_index, _)] = server.handle(ParamRequestRead(name="", index=3), gcs, 0.0)
    assert (by_index.name, by_index.index, by_index.value) == ("ROLL_LIMIT_DEG", 3, 45.0)
    # Names and indices it does not have: no answer at all, as ArduPilot and MAVSDK.
    assert server.handle(ParamRequestRead(name="NO_SUCH_PARAM"), gcs, 0.0) == []
    assert server.handle(ParamRequestRead(name="", index=len(TABLE)), gcs, 0.0) == []
    assert server.handle(ParamSet(name="NO_SUCH_PARAM", value=1, param_type=REAL32), gcs, 0) == []
    # A set is answered with what was stored (INT8 clamps 300 to 127), to everyone.
    [(echo, to)] = server.handle(ParamSet(name="THR_MAX", value=300, param_type=INT8), gcs, 0)
    assert (echo.name, echo.value, echo.index, to) == ("THR_MAX", 127.0, -1, BROADCAST)
    assert store.get("THR_MAX") == 127.0
    # The list comes a few values per poll, and a new request starts it again.
    first = server.handle(ParamRequestList(), gcs, 0.0)
    assert [v.index for v, _ in first] == list(range(10))
    again = server.handle(ParamRequestList(), gcs, 0.0)
    assert [v.index for v, _ in again] == list(range(10))
    listed = [v for v, _ in again]
    while batch := server.poll(0.0):
        listed += [v for v, _ in batch]
    assert [v.name for v in listed] == [s.name for s in TABLE]
    assert {v.count for v in listed} == {len(TABLE)}
    assert server.poll(0.0) == []


# ---------------------------------------------------------------------------------------
# Bad input: exit 2 before anything is sent.


def test_bad_parameter_input_is_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    nobody = f"udpout:{LOCALHOST}:{free_udp_port()}"  # no vehicle: reaching it would be exit 1
    with pytest.raises(SystemExit) as exited:
        uavplan("params", "get", "not a name", "--connect", nobody)
    assert exited.value.code == 2
    with pytest.raises(SystemExit) as exited:
        uavplan("params", "set", "AIRSPEED_MAX", "fast", "--connect", nobody)
    assert exited.value.code == 2
    capsys.readouterr()
    assert uavplan("params", "set", "AIRSPEED_MAX", "--connect", nobody) == 2
    assert "expected NAME VALUE" in capsys.readouterr().err
    bad = tmp_path / "bad.param"
    bad.write_text("AIRSPEED_MAX,30\nROLL_LIMIT_DEG=30\n")
    assert uavplan("params", "set", "--file", str(bad), "--connect", nobody) == 2
    assert f"{bad}: line 2: expected NAME,VALUE" in capsys.readouterr().err
    # The upload's parameter file: a missing --params, a name no mission states.
    plan = mission_files(tmp_path, None)
    missing = tmp_path / "none.param"
    assert uavplan("upload", str(plan), "--params", str(missing), "--connect", nobody) == 2
    assert f"{missing}: cannot read parameters: no such file" in capsys.readouterr().err
    (tmp_path / "mission.param").write_text("THR_MAX,50\n")
    assert uavplan("upload", str(plan), "--connect", nobody) == 2
    assert "THR_MAX is not a parameter" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:
        uavplan("upload", str(plan), "--apply-params", "--ignore-params", "--connect", nobody)
    assert exited.value.code == 2


# ---------------------------------------------------------------------------------------
# MAVSDK's ParamServer: bytewise integers, MAVLink's default.

MAVSDK_PARAMS: dict[str, int | float] = {
    "AIRSPEED_MAX": 22.0,
    "ROLL_LIMIT_DEG": 45.0,
    "WP_RADIUS": 90,
    "BIG_INT": 16777217,  # past float32's integers: only bytewise carries it
    "NEG_ONE": -1,  # a NaN as a float
    "SNAN_INT": -8388607,  # a signalling NaN as a float, which Python would quieten
}


@pytest.fixture
def mavsdk_vehicle() -> Iterator[MavsdkAutopilot]:
    with MavsdkAutopilot(timeout_s=0.05, params=MAVSDK_PARAMS) as peer:
        yield peer


@pytest.mark.slow
def test_get_set_and_pull_against_mavsdks_param_server(
    mavsdk_vehicle: MavsdkAutopilot, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    link = ("--connect", mavsdk_vehicle.url, *FAST)
    assert uavplan("params", "get", *MAVSDK_PARAMS, *link) == 0
    assert parse_param_file(capsys.readouterr().out) == MAVSDK_PARAMS
    # Each set is checked against the echo, and MAVSDK's own view agrees.
    for name, value in [("AIRSPEED_MAX", "30.5"), ("WP_RADIUS", "60"), ("SNAN_INT", "-4194305")]:
        assert uavplan("params", "set", name, value, *link) == 0
        assert mavsdk_vehicle.param(name) == float(value)
        assert f"{name} set to {value}" in capsys.readouterr().out
    # pull writes what the vehicle holds; set --file writes back only what differs.
    pulled = tmp_path / "vehicle.param"
    assert uavplan("params", "pull", "--out", str(pulled), *link) == 0
    assert f"wrote {len(MAVSDK_PARAMS)} parameters to {pulled}" in capsys.readouterr().out
    held = {name: mavsdk_vehicle.param(name) for name in MAVSDK_PARAMS}
    assert read_param_file(pulled) == held
    edited = {**held, "ROLL_LIMIT_DEG": 35.1, "BIG_INT": 16777219}
    write_param_file(edited, tmp_path / "edited.param")
    assert uavplan("params", "set", "--file", str(tmp_path / "edited.param"), *link) == 0
    assert "2 set, 4 already so" in capsys.readouterr().out
    assert mavsdk_vehicle.param("ROLL_LIMIT_DEG") == pytest.approx(35.1, abs=1e-5)
    assert mavsdk_vehicle.param("BIG_INT") == 16777219
    # 35.1 is held as the float32 nearest it: the same file again writes nothing.
    assert uavplan("params", "set", "--file", str(tmp_path / "edited.param"), *link) == 0
    assert "0 set, 6 already so" in capsys.readouterr().out


@pytest.mark.slow
def test_a_name_the_vehicle_lacks_is_exit_1_and_named(
    mavsdk_vehicle: MavsdkAutopilot, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    link = ("--connect", mavsdk_vehicle.url, *FAST)
    assert uavplan("params", "get", "AIRSPEED_MAX", "NO_SUCH_PARAM", *link) == 1
    captured = capsys.readouterr()
    assert captured.out == "AIRSPEED_MAX,22\n"
    assert "the vehicle has no parameter NO_SUCH_PARAM" in captured.err
    assert uavplan("params", "set", "NO_SUCH_PARAM", "1", *link) == 1
    assert "error: the vehicle has no parameter NO_SUCH_PARAM" in capsys.readouterr().err
    # A file with a name the vehicle lacks is refused whole: nothing of it is written.
    (tmp_path / "some.param").write_text("AIRSPEED_MAX,33\nNO_SUCH_PARAM,1\n")
    assert uavplan("params", "set", "--file", str(tmp_path / "some.param"), *link) == 1
    assert "no parameter NO_SUCH_PARAM; nothing was set" in capsys.readouterr().err
    assert mavsdk_vehicle.param("AIRSPEED_MAX") == 22.0
    # A value the vehicle's type cannot hold is bad input, refused before it is sent.
    assert uavplan("params", "set", "WP_RADIUS", "2.5", *link) == 2
    assert "WP_RADIUS (INT32): expected a whole number" in capsys.readouterr().err
    assert mavsdk_vehicle.param("WP_RADIUS") == 90


def _sent_by_us(tlog: Path) -> list[str]:
    """The types of the messages we (system 255) sent, from a .tlog."""
    log = mavutil.mavlink_connection(str(tlog))
    types = []
    while (msg := log.recv_msg()) is not None:
        if msg.get_srcSystem() == 255:
            types.append(msg.get_type())
    return types


@pytest.mark.slow
def test_the_upload_refuses_a_vehicle_whose_parameters_fail_then_applies_them(
    mavsdk_vehicle: MavsdkAutopilot, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    link = ("--connect", mavsdk_vehicle.url, *FAST)
    # MAVSDK holds AIRSPEED_MAX 22 (the mission needs >= 30), ROLL_LIMIT_DEG 45 (>= 30: met)
    # and WP_RADIUS 90 (the mission needs <= 60).
    plan = mission_files(tmp_path, {"AIRSPEED_MAX": 30, "ROLL_LIMIT_DEG": 30, "WP_RADIUS": 60})
    tlog = tmp_path / "refused.tlog"
    assert uavplan("upload", str(plan), "--tlog", str(tlog), *link) == 1
    err = capsys.readouterr().err
    assert "2 vehicle parameters do not meet the mission's needs" in err
    assert "AIRSPEED_MAX is 22 on the vehicle, which does not meet the mission's need of at " \
        "least 30" in err  # fmt: skip
    assert "WP_RADIUS is 90 on the vehicle" in err and "need of at most 60" in err
    assert "ROLL_LIMIT_DEG" not in err
    sent = _sent_by_us(tlog)
    assert "PARAM_REQUEST_READ" in sent
    assert not [t for t in sent if t.startswith("MISSION")]  # refused before any of them
    assert mavsdk_vehicle.param("AIRSPEED_MAX") == 22.0

    assert uavplan("upload", str(plan), "--apply-params", *link) == 0
    captured = capsys.readouterr()
    assert "set AIRSPEED_MAX to 30 on the vehicle (was 22; kept in its EEPROM)" in captured.err
    assert "set WP_RADIUS to 60 on the vehicle (was 90" in captured.err
    assert "verified; 3 parameters checked, 2 set" in captured.out
    assert (mavsdk_vehicle.param("AIRSPEED_MAX"), mavsdk_vehicle.param("WP_RADIUS")) == (30, 60)
    assert mavsdk_vehicle.param("ROLL_LIMIT_DEG") == 45.0  # met: not touched
    [(result, _, items)] = mavsdk_vehicle.wait_uploads(1)
    assert result == "SUCCESS" and len(items) == len(small_mission().items)
    # Now the vehicle meets the needs by itself.
    assert uavplan("upload", str(plan), *link) == 0
    assert capsys.readouterr().out.endswith("verified; 3 parameters checked\n")


@pytest.mark.slow
def test_ignore_params_uploads_and_says_what_it_ignored(
    mavsdk_vehicle: MavsdkAutopilot, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = mission_files(tmp_path, {"AIRSPEED_MAX": 30, "ROLL_LIMIT_DEG": 30})
    assert (
        uavplan("upload", str(plan), "--ignore-params", "--connect", mavsdk_vehicle.url, *FAST) == 0
    )
    captured = capsys.readouterr()
    assert "warning: ignored: AIRSPEED_MAX is 22 on the vehicle" in captured.err
    assert "ROLL_LIMIT_DEG" not in captured.err
    assert "2 parameters checked, 1 ignored" in captured.out
    assert mavsdk_vehicle.param("AIRSPEED_MAX") == 22.0
    assert mavsdk_vehicle.wait_uploads(1)[0][0] == "SUCCESS"


# ---------------------------------------------------------------------------------------
# Our pymavlink vehicle: no protocol, clamps and refusals, old names, a lossy link.


@pytest.mark.slow
def test_a_vehicle_without_the_parameter_protocol_is_warned_about_and_uploaded_to(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = mission_files(tmp_path, {"AIRSPEED_MAX": 30})
    with PymavlinkVehicle() as vehicle:  # answers missions, no PARAM_* request
        link = ("--connect", vehicle.url, *FAST)
        assert uavplan("upload", str(plan), *link) == 0
        captured = capsys.readouterr()
        assert "warning: the vehicle answered no parameter request" in captured.err
        assert "verified; parameters not checked (no parameter protocol)" in captured.out
        received = vehicle.server.lists[0]
        assert len(received) == 5
        assert all(
            a.same_as(b) for a, b in zip(received[1:], small_mission().items[1:], strict=True)
        )
        assert uavplan("params", "get", "AIRSPEED_MAX", *link) == 1
        assert "it has no parameter protocol" in capsys.readouterr().err
        # Without a mission.param beside the file, nothing is asked and that is said.
        (tmp_path / "mission.param").unlink()
        assert uavplan("upload", str(plan), *link) == 0
        captured = capsys.readouterr()
        assert f"no {tmp_path / 'mission.param'} beside the mission" in captured.err
        assert "parameters checked" not in captured.out
        assert "not checked" not in captured.out


@pytest.mark.slow
def test_a_set_the_vehicle_clamps_or_refuses_fails_naming_what_it_holds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = LimitedParams(specs=TABLE, limits={"AIRSPEED_MAX": (9, 40)}, read_only=["THR_MAX"])
    with PymavlinkVehicle(params=store) as vehicle:
        link = ("--connect", vehicle.url, *FAST)
        assert uavplan("params", "set", "AIRSPEED_MAX", "45", *link) == 1
        assert "did not store AIRSPEED_MAX = 45: it holds 40" in capsys.readouterr().err
        assert uavplan("params", "set", "THR_MAX", "80", *link) == 1
        assert "did not store THR_MAX = 80: it holds 100" in capsys.readouterr().err
        # --apply-params stops at the clamp, before any mission message.
        plan = mission_files(tmp_path, {"AIRSPEED_MAX": 45})
        assert uavplan("upload", str(plan), "--apply-params", *link) == 1
        err = capsys.readouterr().err
        assert "did not store AIRSPEED_MAX = 45: it holds 40" in err
        assert "nothing was uploaded" in err
        assert vehicle.server.uploads_completed == 0


@pytest.mark.slow
def test_an_older_ardupilot_is_checked_and_set_under_its_own_names() -> None:
    """ArduPlane before 4.6: ARSPD_FBW_MAX, and the roll limit as LIM_ROLL_CD in
    centidegrees; the need is read and set under the name the vehicle has, scaled."""
    store = VehicleParams(specs=OLD_TABLE)
    needs = needs_from_values({"AIRSPEED_MAX": 30, "ROLL_LIMIT_DEG": 50}, small_mission().firmware)
    with PymavlinkVehicle(params=store) as vehicle:
        session = Session(url=vehicle.url, timeout_s=0.3)
        with connected(session) as link:
            with pytest.raises(ParamCheckFailed) as refused:
                check_params(link, needs, session.timing)
            assert "ARSPD_FBW_MAX is 22 on the vehicle" in str(refused.value)
            assert "LIM_ROLL_CD is 4500 on the vehicle" in str(refused.value)
            assert "need of at least 5000" in str(refused.value)  # 50 degrees, in centidegrees
            done = check_params(link, needs, session.timing, apply=True)
    assert [(a.name, a.was, a.now) for a in done.applied] == [
        ("ARSPD_FBW_MAX", 22, 30),
        ("LIM_ROLL_CD", 4500, 5000),
    ]
    assert store.snapshot() == {"FORMAT_VERSION": 13, "ARSPD_FBW_MAX": 30, "LIM_ROLL_CD": 5000}
    assert vehicle.param_server is not None and vehicle.param_server.sets == 2


@dataclass
class CountingLink:
    """A parameter link wrapper that counts the requests sent, by kind."""

    inner: MavlinkLink
    sent: list[ParamRequest] = field(default_factory=list)

    @property
    def clock(self) -> Clock:
        return self.inner.clock

    def send(self, message: ParamRequest) -> None:
        self.sent.append(message)
        self.inner.send(message)

    def receive_param(self, deadline: float) -> ParamValue | None:
        return self.inner.receive_param(deadline)


ROUNDS = 10


@pytest.mark.slow
def test_parameters_through_twenty_percent_loss_each_way() -> None:
    """Lost PARAM_VALUEs are asked for again: a list's by index, a read's and a set's echo
    by repeating the request. Every round reads and writes what the vehicle holds."""
    store = VehicleParams(specs=TABLE)
    with (
        PymavlinkVehicle(params=store) as vehicle,
        LossyRelay(vehicle.port, seed=11, drop=0.2, duplicate=0.05, reorder=0.05) as relay,
    ):
        session = Session(url=relay.url, timeout_s=0.15, retries=10)
        timing = session.timing
        with connected(session) as mavlink_link:
            link = CountingLink(inner=mavlink_link)
            for attempt in range(ROUNDS):
                assert read_all(link, timing) == store.snapshot()
                wanted = 23 + attempt
                assert set_param(link, "AIRSPEED_MAX", wanted, timing) == wanted
                assert store.get("AIRSPEED_MAX") == wanted
                assert read_param(link, "AIRSPEED_MAX", timing) == wanted
                values = read_values(link, ["ROLL_LIMIT_DEG", "EXTRA_05", "NOPE"], timing)
                assert {n: v.value for n, v in values.items()} == {
                    "ROLL_LIMIT_DEG": 45.0,
                    "EXTRA_05": 1.25,
                }
    assert relay.down.stats.dropped > 20 and relay.up.stats.dropped > 10
    by_index = [m for m in link.sent if isinstance(m, ParamRequestRead) and m.index > 0]
    assert by_index, "no listed value was lost: the test did not test re-reads"
    # Without loss each round sends one PARAM_SET and eight reads by name (the index-0
    # probe beside each first request): more means reads and sets were repeated.
    sets = [m for m in link.sent if isinstance(m, ParamSet)]
    named = [m for m in link.sent if isinstance(m, ParamRequestRead) and m.index <= 0]
    assert len(sets) + len(named) > 9 * ROUNDS, "nothing was repeated: no loss was tested"


@pytest.mark.slow
def test_no_answer_at_all_is_no_parameter_protocol() -> None:
    with PymavlinkVehicle() as vehicle:
        session = Session(url=vehicle.url, timeout_s=0.15, retries=2)
        with connected(session) as link:
            counting = CountingLink(inner=link)
            with pytest.raises(NoParamProtocol, match="no parameter protocol"):
                read_param(counting, "AIRSPEED_MAX", session.timing)
            with pytest.raises(NoParamProtocol):
                read_all(counting, session.timing)
            with pytest.raises(NoParamProtocol):
                set_param(counting, "AIRSPEED_MAX", 30, session.timing)
    # Each read went out retries + 1 times, with the index-0 probe beside it.
    reads = [m for m in counting.sent if isinstance(m, ParamRequestRead)]
    assert (
        reads[:6] == [ParamRequestRead(name="AIRSPEED_MAX"), ParamRequestRead(name="", index=0)] * 3
    )
    assert issubclass(NoParamProtocol, TransferError) and exit_code(NoParamProtocol("x")) == 1
    assert issubclass(ParamRejected, TransferError) and issubclass(ParamCheckFailed, TransferError)


@pytest.mark.slow
def test_a_signalling_nan_integer_crosses_the_adapter_both_ways() -> None:
    """pymavlink's float would quieten -8388607's bytes (0xff800001): the adapter sends and
    reads the four bytes themselves."""
    port = free_udp_port()
    with (
        MavlinkLink(
            f"udpin:{LOCALHOST}:{port}",
            system_id=1,
            component_id=1,
            mav_type=MavType.FIXED_WING,
            autopilot=MavAutopilot.PX4,  # bytewise, like MAVSDK
        ) as vehicle,
        MavlinkLink(f"udpout:{LOCALHOST}:{port}") as gcs,
    ):
        gcs.heartbeat()  # the vehicle learns where we are from it...
        assert vehicle.receive_from(time.monotonic() + 0.2) is None
        vehicle.heartbeat()  # ...and we learn it is PX4 (bytewise) from its own
        gcs.wait_heartbeat(5)
        gcs.send(ParamSet(name="SNAN_INT", value=-8388607, param_type=INT32))
        received = vehicle.receive_from(time.monotonic() + 2)
        assert received is not None
        assert received.message == ParamSet(name="SNAN_INT", value=-8388607, param_type=INT32)
        echo = ParamValue(name="SNAN_INT", value=-8388607, param_type=INT32, count=1, index=0)
        vehicle.send_to(echo, received.sender)
        assert gcs.receive_param(time.monotonic() + 2) == echo


# ---------------------------------------------------------------------------------------
# The SITL vehicle, and MAVProxy beside us.


def _value(out: str, name: str) -> float:
    return parse_param_file(out)[name]


def _shown(proxy: MavproxyConsole, name: str, value: str) -> None:
    """MAVProxy's `param show NAME` says `value` (once the vehicle's echo reached it)."""
    for _ in range(20):
        proxy.say(f"param show {name}")
        if re.search(rf"{name}\s+{re.escape(value)}\b", proxy.expect(f"{name} ")):
            return
        time.sleep(0.1)
    raise AssertionError(f"MAVProxy never showed {name} {value}:\n{''.join(proxy.seen)}")


@pytest.mark.slow
def test_the_sitl_vehicle_serves_its_parameters_to_us_and_to_mavproxy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port = free_udp_port()
    # The vehicle listens, so that both ground stations reach it; it answers both.
    with sitl_process(SCENARIO, f"udpin:{LOCALHOST}:{port}"):
        link = ("--connect", f"udpout:{LOCALHOST}:{port}", *SITL_FLAGS)
        pulled = tmp_path / "sitl.param"
        assert uavplan("params", "pull", "--out", str(pulled), *link) == 0
        values = read_param_file(pulled)
        assert {"AIRSPEED_MAX", "ROLL_LIMIT_DEG", "THR_MAX"} <= set(values)
        capsys.readouterr()
        with MavproxyConsole(f"udpout:{LOCALHOST}:{port}", tmp_path) as proxy:
            proxy.expect(f"Received {len(values)} parameters")
            # MAVProxy's set, read by us...
            proxy.say("param set AIRSPEED_MAX 35")
            _shown(proxy, "AIRSPEED_MAX", "35.0")
            assert uavplan("params", "get", "AIRSPEED_MAX", *link) == 0
            assert _value(capsys.readouterr().out, "AIRSPEED_MAX") == 35
            # ...ours, seen by MAVProxy (the echo goes to every ground station)...
            assert uavplan("params", "set", "AIRSPEED_MAX", "31", *link) == 0
            _shown(proxy, "AIRSPEED_MAX", "31.0")
            # ...and a value the vehicle clamps (INT8 THR_MAX), seen by both.
            proxy.say("param set THR_MAX 300")
            proxy.expect("Failed to set THR_MAX to 300 (invalid returned value 127.0)")
            capsys.readouterr()
            assert uavplan("params", "get", "THR_MAX", "ROLL_LIMIT_DEG", *link) == 0
            out = capsys.readouterr().out
            assert _value(out, "THR_MAX") == 127
            assert _value(out, "ROLL_LIMIT_DEG") == values["ROLL_LIMIT_DEG"]


@pytest.mark.slow
def test_upload_to_the_sitl_vehicle_refuses_then_applies_and_uploads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    port = free_udp_port()
    with sitl_process(SCENARIO, f"udpin:{LOCALHOST}:{port}"):
        link = ("--connect", f"udpout:{LOCALHOST}:{port}", *SITL_FLAGS)
        assert uavplan("params", "get", "AIRSPEED_MAX", "ROLL_LIMIT_DEG", *link) == 0
        before = parse_param_file(capsys.readouterr().out)
        needs = {"AIRSPEED_MAX": before["AIRSPEED_MAX"] + 8, "ROLL_LIMIT_DEG": 30}
        plan = mission_files(tmp_path, needs)
        assert uavplan("upload", str(plan), *link) == 1
        err = capsys.readouterr().err
        had, need = format_value(before["AIRSPEED_MAX"]), format_value(needs["AIRSPEED_MAX"])
        assert f"AIRSPEED_MAX is {had} on the vehicle" in err and f"at least {need}" in err
        assert uavplan("upload", str(plan), "--apply-params", *link) == 0
        assert "1 set" in capsys.readouterr().out
        assert uavplan("params", "get", "AIRSPEED_MAX", *link) == 0
        assert _value(capsys.readouterr().out, "AIRSPEED_MAX") == needs["AIRSPEED_MAX"]
        downloaded = tmp_path / "back.plan"
        assert uavplan("download", "--out", str(downloaded), *link) == 0
        assert "wrote 5 mission items" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------
# Issue 30: silence is not absence; numbers by one rule; values a type cannot hold.


class _Deaf(ParamServer):
    """The vehicle side with some answers always lost: reads by name of `deaf` names (as
    a lossy link can lose every one), and with `no_list` every PARAM_REQUEST_LIST."""

    def __init__(self, store: VehicleParams, *, deaf: set[str], no_list: bool = False) -> None:
        super().__init__(store)
        self.deaf = deaf
        self.no_list = no_list

    def handle(self, message: ParamRequest, sender: Sender, now: float) -> list[Reply]:
        by_name = isinstance(message, ParamRequestRead) and message.index < 0
        if by_name and message.name in self.deaf:  # type: ignore[union-attr]
            return []
        if isinstance(message, ParamRequestList) and self.no_list:
            return []
        return super().handle(message, sender, now)


@contextmanager
def _deaf_vehicle(deaf: set[str], *, no_list: bool = False) -> Iterator[PymavlinkVehicle]:
    store = VehicleParams(specs=TABLE)
    with PymavlinkVehicle(params=store) as vehicle:
        # The serving thread looks the server up on each message: this one answers from now.
        vehicle.param_server = _Deaf(store, deaf=deaf, no_list=no_list)
        yield vehicle


@pytest.mark.slow
def test_a_name_whose_answers_are_all_lost_is_read_from_the_list_not_called_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every PARAM_VALUE for WP_RADIUS by name lost: it was reported as a parameter the
    vehicle lacks ("the vehicle has none of ..." in the upload's check). The vehicle's
    list has it, and the check reads it there."""
    plan = mission_files(tmp_path, {"AIRSPEED_MAX": 20, "WP_RADIUS": 60})
    with _deaf_vehicle({"WP_RADIUS", "NOPE"}) as vehicle:
        link = ("--connect", vehicle.url, *FAST)
        assert uavplan("params", "get", "WP_RADIUS", "NOPE", *link) == 1
        captured = capsys.readouterr()
        assert captured.out == "WP_RADIUS,90\n"  # from the list
        assert "the vehicle has no parameter NOPE" in captured.err  # not in the list
        assert uavplan("upload", str(plan), "--apply-params", *link) == 0
        captured = capsys.readouterr()
        assert "set WP_RADIUS to 60 on the vehicle (was 90" in captured.err, captured.err
        assert "has none of" not in captured.err
        assert vehicle.params is not None and vehicle.params.get("WP_RADIUS") == 60


@pytest.mark.slow
def test_a_name_neither_answered_nor_listed_is_a_link_failure_naming_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """No answer by name and no list either: nothing says the vehicle lacks it, so the
    refusal says what is known, exit 1, and nothing is uploaded."""
    plan = mission_files(tmp_path, {"AIRSPEED_MAX": 20, "WP_RADIUS": 60})
    with _deaf_vehicle({"WP_RADIUS"}, no_list=True) as vehicle:
        link = ("--connect", vehicle.url, *FAST)
        assert uavplan("params", "get", "WP_RADIUS", *link) == 1
        err = capsys.readouterr().err
        assert "no answer for WP_RADIUS after 6 requests by name" in err, err
        # Said as every give-up of a lossy link is: why, then the counts.
        assert "the link lost messages: no answer for WP_RADIUS" in err, err
        assert "by name: 6 messages sent, 0 received)" in err, err
        assert "no answer to PARAM_REQUEST_LIST after 6 requests" in err
        assert "the vehicle has no parameter" not in err
        assert uavplan("upload", str(plan), "--apply-params", *link) == 1
        err = capsys.readouterr().err
        assert "no answer for WP_RADIUS after 6 requests" in err and "has none of" not in err
        assert vehicle.server.uploads_completed == 0
        assert vehicle.param_server is not None and vehicle.param_server.sets == 0


def test_numbers_follow_one_rule_on_the_command_line_and_in_files(tmp_path: Path) -> None:
    good = {"12": 12.0, "-3.5": -3.5, "+7": 7.0, ".5": 0.5, "5.": 5.0, "1e-3": 0.001,
            "-1E3": -1000.0, "4294967295": 4294967295.0}  # fmt: skip
    for text, value in good.items():
        assert parse_number(text) == value
        assert parse_param_file(f"A,{text}\n") == {"A": value}
    bad = ["4_5", "0x10", "nan", "-inf", "Infinity", "1e999", " 5", "5 ", "١٢", "５", "1e",
           "e5", "", "1,5", "--5", "1" * 65]  # fmt: skip
    for text in bad:
        with pytest.raises(InputError):
            parse_number(text)
    with pytest.raises(MissionFileError, match=r"line 2: not a number: '4_5'"):
        parse_param_file("A,1\nB,4_5\n", source="x.param")
    with pytest.raises(MissionFileError, match=r"line 1: A: expected a finite number"):
        parse_param_file("A,1e999\n", source="x.param")


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        ("4_5", "not a number: '4_5'"),
        ("0x2d", "not a number: '0x2d'"),
        ("nan", "expected a finite number"),
        ("1e999", "expected a finite number"),
        ("١٢", "not a number"),
    ],
)
def test_a_value_outside_the_number_rule_is_exit_2(
    value: str, problem: str, capsys: pytest.CaptureFixture[str]
) -> None:
    nobody = f"udpout:{LOCALHOST}:{free_udp_port()}"  # no vehicle: reaching it would be exit 1
    with pytest.raises(SystemExit) as exited:
        uavplan("params", "set", "AIRSPEED_MAX", value, "--connect", nobody)
    assert exited.value.code == 2
    assert problem in capsys.readouterr().err


@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (("--timeout", "1e-300"), "--timeout"),
        (("--timeout", "0.05"), "--timeout"),
        (("--timeout", "61"), "--timeout"),
        (("--timeout", "1_0"), "--timeout"),
        (("--wait", "1e300"), "--wait"),
        (("--wait", "3601"), "--wait"),
        (("--wait", "nan"), "--wait"),
        (("--retries", "101"), "--retries"),
        (("--attempts", "0"), "--attempts"),
        (("--attempts", "101"), "--attempts"),
    ],
)
@pytest.mark.parametrize("command", [("params", "get", "AIRSPEED_MAX"), ("clear",)])
def test_link_options_out_of_range_are_exit_2_naming_the_option(
    command: tuple[str, ...],
    flags: tuple[str, str],
    named: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    nobody = f"udpout:{LOCALHOST}:{free_udp_port()}"
    with pytest.raises(SystemExit) as exited:
        uavplan(*command, *flags, "--connect", nobody)
    assert exited.value.code == 2
    assert f"argument {named}" in capsys.readouterr().err


def test_the_api_holds_the_same_ranges() -> None:
    for bad in (
        Session(timeout_s=1e-300),
        Session(timeout_s=float("nan")),
        Session(wait_s=1e300),
        Session(retries=101),
        Session(attempts=0),
    ):
        with pytest.raises(UavplanError, match="expected") as caught:
            bad.timing  # noqa: B018
        assert exit_code(caught.value) == 2 and caught.value.field is not None
    assert Session(timeout_s=0.1, wait_s=3600, retries=100, attempts=100).timing.retries == 100


@pytest.mark.slow
def test_a_negative_or_unrepresentable_value_and_what_the_vehicle_stores(
    capsys: pytest.CaptureFixture[str],
) -> None:
    store = LimitedParams(specs=TABLE, limits={"EXTRA_01": (-1e6, 1e6)})
    with PymavlinkVehicle(params=store) as vehicle:
        link = ("--connect", vehicle.url, *FAST)
        # A negative number in exponent form is a value, not an option.
        assert uavplan("params", "set", "ROLL_LIMIT_DEG", "-1e3", *link) == 0
        assert store.get("ROLL_LIMIT_DEG") == -1000.0
        capsys.readouterr()
        assert vehicle.param_server is not None
        sets = vehicle.param_server.sets
        # Below float32's smallest normal: the vehicle would store 0 (or a subnormal).
        for tiny in ("1e-50", "1e-40", "-1e-39"):
            assert uavplan("params", "set", "ROLL_LIMIT_DEG", tiny, *link) == 2
            err = capsys.readouterr().err
            assert "ROLL_LIMIT_DEG (REAL32)" in err and "below what a float32 holds" in err
        assert uavplan("params", "set", "ROLL_LIMIT_DEG", "1e39", *link) == 2
        assert "expected a float32" in capsys.readouterr().err
        assert vehicle.param_server.sets == sets and store.get("ROLL_LIMIT_DEG") == -1000.0
        assert uavplan("params", "set", "ROLL_LIMIT_DEG", "0", *link) == 0  # 0 itself is fine
        # Stored otherwise than asked: asked and stored both named, exit 1.
        assert uavplan("params", "set", "EXTRA_01", "2e6", *link) == 1
        assert "did not store EXTRA_01 = 2000000: it holds 1000000" in capsys.readouterr().err


@pytest.mark.slow
def test_values_an_integer_parameter_cannot_hold_are_refused_before_any_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = VehicleParams(specs=TABLE)
    with PymavlinkVehicle(params=store) as vehicle:
        link = ("--connect", vehicle.url, *FAST)
        assert vehicle.param_server is not None
        for value in ("300", "2.5", "-129"):  # THR_MAX is an INT8
            path = tmp_path / f"thr{value}.param"
            path.write_text(f"AIRSPEED_MAX,30\nTHR_MAX,{value}\n")
            assert uavplan("params", "set", "--file", str(path), *link) == 2
            err = capsys.readouterr().err
            assert f"{path}: THR_MAX (INT8): expected a whole number in -128..127" in err, err
            assert "nothing was set" in err
        # The upload's --apply-params: AIRSPEED_MAX would be settable, FENCE_ENABLE (INT8)
        # cannot be 300; neither is written, and nothing is uploaded.
        plan = mission_files(tmp_path, {"AIRSPEED_MAX": 30, "FENCE_ENABLE": 300})
        assert uavplan("upload", str(plan), "--apply-params", *link) == 1
        err = capsys.readouterr().err
        assert "cannot set FENCE_ENABLE (INT8)" in err and "-128..127, found 300" in err, err
        assert "nothing was set or uploaded" in err
        assert vehicle.param_server.sets == 0 and vehicle.server.uploads_completed == 0
        assert store.get("AIRSPEED_MAX") == 22 and store.get("THR_MAX") == 100
