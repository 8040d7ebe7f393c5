"""One packer per firmware: what the verifier expects, what our SITL stores and what the
tests' peers store of an uploaded item are the firmware profile's one rule
(mission_planner.firmware), checked here over randomised items for both firmwares and
against values worked out by hand from ArduPilot's C conversions."""

from __future__ import annotations

import math
from dataclasses import replace

from hypothesis import given, settings
from hypothesis import strategies as st

from flightsim.sitl import storage
from mission_planner.firmware.storage import f32
from mission_planner.link.mavlink import MissionResult, MissionType
from mission_planner.link.transfer import ArduPilotRules, Px4Rules, compare_items
from mission_planner.mission.model import MavCmd, MavFrame, MissionItem

from peers import ARDUPLANE

PX4 = Px4Rules()
MISSION, FENCE = MissionType.MISSION, MissionType.FENCE
# Values every integer a firmware packs a param into can hold (uint8 and int8 alike).
_PARAM = st.floats(min_value=0.0, max_value=127.0, allow_nan=False, width=32)
_FRAMES = st.sampled_from(
    [MavFrame.GLOBAL, MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT]
)


@st.composite
def items(draw: st.DrawFn, commands: frozenset[int]) -> MissionItem:
    return MissionItem(
        seq=draw(st.integers(1, 20)),
        frame=draw(_FRAMES),
        command=draw(st.sampled_from(sorted(commands))),
        param1=draw(_PARAM),
        param2=draw(_PARAM),
        param3=draw(_PARAM),
        param4=draw(_PARAM),
        latitude_deg=draw(st.floats(-89.0, 89.0)),
        longitude_deg=draw(st.floats(-179.0, 179.0)),
        altitude_m=draw(st.floats(-500.0, 8000.0)),
        autocontinue=draw(st.booleans()),
    )


@settings(max_examples=200, deadline=None)
@given(items(storage.SUPPORTED_MISSION_COMMANDS))
def test_sitl_peers_and_verify_keep_an_arduplane_item_alike(item: MissionItem) -> None:
    assert storage.check_mission_item(item) == MissionResult.ACCEPTED
    held = storage.stored_mission_item(item)
    assert held == replace(ARDUPLANE.stored(item, MISSION), current=False)  # the tests' peer
    assert compare_items([item], [held], ArduPilotRules()) == []  # what verify expects


@settings(max_examples=100, deadline=None)
@given(items(frozenset({MavCmd.NAV_FENCE_CIRCLE_INCLUSION, MavCmd.NAV_FENCE_RETURN_POINT})))
def test_sitl_peers_and_verify_keep_an_arduplane_fence_item_alike(item: MissionItem) -> None:
    held = storage.stored_fence_item(item)
    assert held == replace(ARDUPLANE.stored(item, FENCE), current=False)
    assert compare_items([item], [held], ArduPilotRules(), mission_type=FENCE) == []


@settings(max_examples=200, deadline=None)
@given(items(frozenset(MavCmd)), st.sampled_from([MISSION, FENCE]))
def test_verify_expects_what_px4_keeps(item: MissionItem, mission_type: int) -> None:
    held = PX4.stored(item, mission_type)
    assert compare_items([item], [held], PX4, mission_type=mission_type) == []


def test_what_arduplane_keeps_by_hand() -> None:
    # ArduPlane's waypoint: acceptance and pass-by radius a byte each (MIN(0xFF, uint16)),
    # hold time and yaw dropped; z * 100.0f truncated to centimetres, read back * 0.01f.
    sent = MissionItem(
        seq=1, frame=3, command=16, param1=9.0, param2=300.0, param3=2.7, param4=45.0,
        latitude_deg=47.4, longitude_deg=8.5, altitude_m=-1.999,
    )  # fmt: skip
    held = storage.stored_mission_item(sent)
    assert held.params == (0.0, 255.0, 2.0, 0.0)
    assert held.altitude_m == f32(f32(-199.0) * f32(0.01))
    # A loiter's turns radius above 255 m: tens of metres (2559 * 0.1 in double: 255);
    # turns at most 255, and of param4 only whether it is above 0.
    turns = replace(sent, command=MavCmd.NAV_LOITER_TURNS, param1=300.0, param3=-2559.0)
    assert storage.stored_mission_item(turns).params == (255.0, 0.0, -2550.0, 1.0)
    # Outside a uint8 the x86 build keeps the low byte, and verify names it unstorable.
    speed = MissionItem(seq=1, frame=2, command=178, param1=300.0, param2=12.5)
    assert storage.stored_mission_item(speed).param1 == 300 % 256
    (line,) = compare_items([speed], [storage.stored_mission_item(speed)], ArduPilotRules())
    assert "ArduPilot cannot store 300: a whole number 0..255" in line
    assert math.isnan(PX4.stored(replace(sent, param4=math.nan), MISSION).param4)
