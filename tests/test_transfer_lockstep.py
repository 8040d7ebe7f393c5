"""The mission protocol's timeouts and retries, measured in simulated time: our ground
station's transfer against our SITL vehicle's mission protocol, in one process, stepped in
lockstep (tests/lockstep.py). QGroundControl's real timing (1.5 s, 0.25 s, 5 retries, 3
attempts) is used as it is: a give-up after 27 s, or after 327 s, takes milliseconds."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace

import pytest
from lockstep import LockstepLink
from test_transfer import HOME, paper_mission

from flightsim.sitl.missions import VehicleMissions
from mission_planner import errors
from mission_planner.cli import EXIT_CODES, exit_code
from mission_planner.firmware import Firmware
from mission_planner.link import errors as link_errors
from mission_planner.link import protocol
from mission_planner.link.errors import (
    MissionRefused,
    Result,
    TransferTimeout,
    UploadCancelled,
)
from mission_planner.link.mavlink import (
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemMessage,
    MissionMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionType,
)
from mission_planner.link.transfer import (
    ArduPilotRules,
    Timing,
    clear,
    download_mission,
    held_mission,
    upload_items,
    upload_mission,
)
from mission_planner.mission.model import home_item

QGC = Timing()  # 1.5 s for the vehicle, 0.25 s for an item, 5 retries, 3 attempts
ARDUPLANE = ArduPilotRules(home_at_0=True, fixed_wing=True)
LATENCY_S = 0.005


def vehicle() -> VehicleMissions:
    return VehicleMissions(home=home_item(HOME), timing=QGC)


def once(match: Callable[[MissionMessage], bool]) -> Callable[[MissionMessage], bool]:
    """Lose the first message `match` accepts, and no other."""
    lost: list[MissionMessage] = []

    def drop(message: MissionMessage) -> bool:
        if not lost and match(message):
            lost.append(message)
            return True
        return False

    return drop


def item(seq: int) -> Callable[[MissionMessage], bool]:
    return lambda m: isinstance(m, MissionItemMessage) and m.item.seq == seq and m.mission_type == 0


def test_the_machine_alone_answers_each_event_with_what_to_send_and_until_when() -> None:
    items = paper_mission().items[:1]
    upload = protocol.Upload(items, mission_type=MissionType.MISSION, timing=QGC)
    step = upload.start(0.0)
    assert step == protocol.Step((MissionCount(count=1),), 1.5)
    step = upload.on_tick(1.5)  # the count or its request lost: the count again
    assert step == protocol.Step((MissionCount(count=1),), 3.0)
    step = upload.on_message(MissionRequest(seq=0), 3.1)
    assert step.send == (MissionItemMessage(item=items[0]),) and step.until == pytest.approx(4.6)
    other_list = MissionRequest(seq=0, mission_type=MissionType.FENCE)
    assert upload.on_message(other_list, 3.2) == protocol.Step((), step.until)  # not ours
    assert not upload.done
    upload.on_message(MissionAck(result=MissionResult.ACCEPTED), 3.3)
    assert upload.done


def test_a_clean_upload_waits_on_nothing() -> None:
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S)
    report = upload_mission(link, paper_mission(), timing=QGC, rules=ARDUPLANE)
    assert report.verified and report.attempts == 1 and report.fence == "verified"
    assert len(link.vehicle.mission) == len(paper_mission().items)
    # Every message sent up but the two read-backs' final ACKs was answered one round trip
    # later, and nothing else took any time: not one timeout ran out.
    up = [s for s in link.wire if s.up]
    final_acks = len(link.sent(MissionAck))
    assert final_acks == 2
    assert link.clock.now() == pytest.approx((len(up) - final_acks) * 2 * LATENCY_S)


def test_a_lost_item_is_asked_for_again_after_the_vehicles_item_timeout() -> None:
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S, drop_up=once(item(5)))
    report = upload_mission(link, paper_mission(), timing=QGC, rules=ARDUPLANE)
    assert report.verified and report.attempts == 1
    asked = [
        s.at
        for s in link.sent(MissionRequest, up=False)
        if (s.message.seq, s.message.mission_type) == (5, 0)
    ]
    assert asked[1] - asked[0] == pytest.approx(QGC.item_timeout_s)
    assert len([s for s in link.sent(MissionItemMessage) if s.message.item.seq == 5]) >= 2


def test_a_lost_item_of_the_read_back_is_requested_again_after_item_timeout() -> None:
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S, drop_down=once(item(4)))
    report = upload_mission(link, paper_mission(), timing=QGC, rules=ARDUPLANE)
    assert report.verified and report.attempts == 1
    requests = [
        s.at for s in link.sent(MissionRequest) if (s.message.seq, s.message.mission_type) == (4, 0)
    ]
    assert len(requests) == 2
    assert requests[1] - requests[0] == pytest.approx(QGC.item_timeout_s)


def test_a_lost_final_ack_is_settled_by_the_read_back_one_timeout_later() -> None:
    accepted = once(lambda m: isinstance(m, MissionAck) and m.mission_type == 0)
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S, drop_down=accepted)
    report = upload_mission(link, paper_mission(), timing=QGC, rules=ARDUPLANE)
    assert report.verified and report.attempts == 1
    assert report.notes == (
        "attempt 1: no MISSION_ACK from the vehicle after the last mission item (silent for 1.5 s)",
    )
    last_item = max(s.at for s in link.sent(MissionItemMessage) if s.message.mission_type == 0)
    read = link.sent(MissionRequestList)[0].at
    assert read - last_item == pytest.approx(QGC.timeout_s)


def test_a_vehicle_that_stops_answering_fails_after_the_documented_budget(
    caplog: pytest.LogCaptureFixture,
) -> None:
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S, drop_down=lambda _m: True)
    with (
        caplog.at_level(logging.DEBUG, logger="mission_planner"),
        pytest.raises(TransferTimeout) as caught,
    ):
        upload_mission(link, paper_mission(), timing=QGC, rules=ARDUPLANE)
    message = str(caught.value)
    assert "did not answer MISSION_COUNT" in message and "gave up after 3 attempts" in message
    assert exit_code(caught.value) == 1 and caught.value.result is Result.TIMEOUT
    # The budget is structural: (retries + 1) counts per attempt, `attempts` attempts,
    # each count `timeout_s` after the last: 27 s of silence, to the microsecond.
    counts = link.sent(MissionCount)
    assert len(counts) == QGC.attempts * (QGC.retries + 1)
    assert link.clock.now() == pytest.approx(QGC.attempts * QGC.step_budget_s)
    # The vehicle heard every count and asked for item 0: it holds its home only.
    assert link.vehicle.mission == (link.vehicle.home,)
    lines = [(r.levelno, r.getMessage()) for r in caplog.records]
    assert (logging.INFO, "uploading 20 mission items") in lines
    assert (
        logging.DEBUG,
        "no request for mission items after 1.5 s: MISSION_COUNT again (retry 5 of 5)",
    ) in lines
    assert any(level == logging.INFO and t.startswith("attempt 1 failed") for level, t in lines)


def _items_from(seq: int) -> Callable[[MissionMessage], bool]:
    return lambda m: isinstance(m, MissionItemMessage) and m.item.seq >= seq


def test_the_vehicle_cancels_an_upload_whose_items_stop_coming() -> None:
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S, drop_up=_items_from(3))
    items = paper_mission().items
    with pytest.raises(UploadCancelled) as caught:
        upload_items(link, items, timing=QGC)
    assert "cancelled the mission upload after 4 of 20 items" in str(caught.value)
    assert caught.value.result is Result.CANCELLED
    # ArduPilot's rule, as our vehicle keeps it: the first request for item 3, then
    # `retries` more `item_timeout_s` apart, and the cancel one period after the last.
    first = next(s.at for s in link.sent(MissionRequest, up=False) if s.message.seq == 3)
    cancel = link.sent(MissionAck, up=False)[-1]
    assert cancel.message.result == MissionResult.OPERATION_CANCELLED
    assert cancel.at - first == pytest.approx((QGC.retries + 1) * QGC.item_timeout_s)
    assert link.clock.now() == pytest.approx(cancel.at + LATENCY_S)
    assert link.vehicle.mission == (link.vehicle.home,)  # the old list stays whole


def test_uploads_cancelled_every_time_give_up_at_the_lists_budget() -> None:
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S, drop_up=_items_from(3))
    mission = replace(paper_mission(), fence_circles=())
    with pytest.raises(TransferTimeout) as caught:
        upload_mission(link, mission, timing=QGC, rules=ARDUPLANE)
    budget = QGC.list_budget_s(len(mission.items))
    assert budget == 327.0
    message = str(caught.value)
    assert message.startswith("the link lost messages: the vehicle cancelled the mission upload")
    assert f"the {budget:g} s the mission may take ran out" in message
    # Given up at the first failure past the budget: at most one cancel period later.
    cancel_period = (QGC.retries + 1) * QGC.item_timeout_s + 4 * 2 * LATENCY_S
    assert budget <= link.clock.now() <= budget + cancel_period


def test_another_stations_upload_is_refused_as_denied() -> None:
    sitl = vehicle()
    sitl.handle(MissionCount(count=3), (255, 230), 0.0)  # MAVProxy's upload is running
    link = LockstepLink(vehicle=sitl, latency_s=LATENCY_S)
    with pytest.raises(MissionRefused) as caught:
        upload_mission(link, paper_mission(), timing=QGC, rules=ARDUPLANE)
    refused = caught.value
    assert refused.result is Result.DENIED and refused.mission_result == MissionResult.DENIED
    assert exit_code(refused) == 1
    assert "another ground station is uploading to it" in str(refused)
    assert link.clock.now() == pytest.approx(2 * LATENCY_S)  # refused at once, not waited


def test_a_lost_clear_ack_is_cleared_again_one_timeout_later() -> None:
    sitl = vehicle()
    lost = once(lambda m: isinstance(m, MissionAck))
    link = LockstepLink(vehicle=sitl, latency_s=LATENCY_S, drop_down=lost)
    clear(link, mission_type=MissionType.MISSION, timing=QGC)
    sent = [s.at for s in link.sent(MissionClearAll)]
    assert sent == pytest.approx([0.0, QGC.timeout_s])


def test_every_link_error_carries_a_result_and_is_one_of_the_two_kinds() -> None:
    kinds = [
        value
        for value in vars(link_errors).values()
        if isinstance(value, type) and issubclass(value, errors.UavplanError)
    ]
    assert len(kinds) >= 19
    for kind in kinds:
        if kind in (errors.LinkError, errors.InputError):
            continue
        assert isinstance(kind.result, Result), kind  # type: ignore[attr-defined]
        assert issubclass(kind, errors.LinkError) != issubclass(kind, errors.InputError), kind
        code = next(code for base, code in EXIT_CODES.items() if issubclass(kind, base))
        assert code == (1 if issubclass(kind, errors.LinkError) else 2), kind


@pytest.mark.parametrize("firmware", list(Firmware))
def test_held_mission_is_what_the_vehicle_reads_back_and_holding_it_again_changes_nothing(
    firmware: Firmware,
) -> None:
    # What validate flies (held_mission) against what our ArduPlane SITL keeps of the same
    # upload and hands back to a download: item for item, bit for bit, home aside (the
    # vehicle's own). The packer's rules are the firmware profile's, so a PX4 mission is held
    # as PX4 keeps it; holding it twice is holding it once.
    mission = paper_mission(firmware=firmware)
    held = held_mission(mission)
    assert held_mission(held) == held
    assert held.items != mission.items  # the file's doubles are not what a vehicle holds
    if firmware is not Firmware.ARDUPILOT:
        return
    link = LockstepLink(vehicle=vehicle(), latency_s=LATENCY_S)
    upload_mission(link, mission, timing=QGC, rules=ARDUPLANE)
    down = download_mission(link, firmware=firmware, timing=QGC, rules=ARDUPLANE)
    assert down.items[1:] == held.items[1:]
