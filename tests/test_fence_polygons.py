"""Polygon geofences (issue #14) from the file to the vehicle and back: the fence items in
QGroundControl's order, the polygons rebuilt from a read-back (and malformed ones refused),
what ArduPilot would refuse refused before anything is sent, the SITL vehicle storing them
by ArduPlane's rules; and over UDP on 127.0.0.1 against `uavplan sitl`, our pymavlink
vehicle and MAVSDK: upload, verify, download to a .plan that reads back the same."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from flightsim.sitl import storage
from flightsim.sitl.missions import VehicleMissions
from mission_planner import cli, link
from mission_planner.cli import exit_code
from mission_planner.errors import UavplanError
from mission_planner.firmware import Firmware
from mission_planner.firmware.ardupilot import AP_FENCE_STORAGE_BYTES
from mission_planner.firmware.storage import f32
from mission_planner.link.errors import FenceRefused, MalformedFence, TransferError
from mission_planner.link.mavlink import (
    MavlinkLink,
    MissionAck,
    MissionCount,
    MissionItemMessage,
    MissionResult,
    MissionType,
    over_the_wire,
)
from mission_planner.link.transfer import (
    ArduPilotRules,
    Timing,
    VerifyRules,
    ardupilot_fence_bytes,
    check_fence,
    compare_items,
    download_items,
    fence_circles,
    fence_items,
    fence_polygons,
    upload_mission,
    verify_rules,
)
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import read_mission, write_mission
from mission_planner.mission.formats.qgc_plan import read_plan
from mission_planner.mission.model import (
    FenceCircle,
    FencePolygon,
    MavAutopilot,
    Mission,
    MissionItem,
)
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m
from peers import LOCALHOST, MavsdkAutopilot, PymavlinkVehicle, SitlProcess, free_udp_port

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "missions" / "paper.yaml"
INCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
EXCLUSION = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
CIRCLE_IN = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
CIRCLE_OUT = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
E7 = 1e-7  # MISSION_ITEM_INT's x and y: int32 in 1e-7 degrees

# Around the paper scenario's home (47.397742, 8.545594), with more decimals than MAVLink
# carries so the read-back is a quantised one.
KEEP_IN = FencePolygon(
    vertices=(
        (47.3801234567, 8.5201234567),
        (47.4498765432, 8.5198765432),
        (47.4501111111, 8.6102222222),
        (47.3799999999, 8.6100000001),
    ),
    inclusion=True,
)
KEEP_OUT = FencePolygon(
    vertices=((47.3900000004, 8.5900000004), (47.3950000005, 8.5990000006), (47.3870000007, 8.6)),
    inclusion=False,
)
KEEP_IN_CIRCLE = FenceCircle(
    latitude_deg=47.41, longitude_deg=8.56, radius_m=5000.25, inclusion=True
)


def polygon(count: int, *, inclusion: bool = True, radius_deg: float = 0.01) -> FencePolygon:
    return FencePolygon(
        vertices=tuple(
            (
                47.4 + radius_deg * math.sin(2 * math.pi * k / count),
                8.55 + radius_deg * math.cos(2 * math.pi * k / count),
            )
            for k in range(count)
        ),
        inclusion=inclusion,
    )


def circle(k: int = 0) -> FenceCircle:
    return FenceCircle(latitude_deg=47.39 + 0.001 * k, longitude_deg=8.54, radius_m=100.0)


@pytest.fixture(scope="module")
def paper() -> Mission:
    """The hand-made paper zig-zag as the exporter builds it (six threat circles)."""
    scenario = load_scenario(SCENARIO)
    return build_mission_from(scenario, paper_zigzag_m(scenario))


@pytest.fixture(scope="module")
def fenced(paper: Mission) -> Mission:
    """The paper mission with an inclusion and an exclusion polygon and a keep-in circle
    added to its six threat circles."""
    return replace(
        paper,
        fence_polygons=(KEEP_IN, KEEP_OUT),
        fence_circles=(*paper.fence_circles, KEEP_IN_CIRCLE),
    )


def uavplan(*argv: str) -> int:
    return cli.main(list(argv))


def same_polygons(a: tuple[FencePolygon, ...], b: tuple[FencePolygon, ...]) -> bool:
    """Equal within the 1e-7 degrees MISSION_ITEM_INT carries a position in."""
    return len(a) == len(b) and all(
        p.inclusion == q.inclusion
        and len(p.vertices) == len(q.vertices)
        and all(
            abs(x[0] - y[0]) <= 0.5 * E7 + 1e-12 and abs(x[1] - y[1]) <= 0.5 * E7 + 1e-12
            for x, y in zip(p.vertices, q.vertices, strict=True)
        )
        for p, q in zip(a, b, strict=True)
    )


# ---------------------------------------------------------------------------------------
# The items, and the polygons rebuilt from them: no peer needed.


def test_polygons_go_first_one_item_per_vertex_then_the_circles() -> None:
    items = fence_items((KEEP_IN_CIRCLE,), (KEEP_IN, KEEP_OUT))
    assert [item.seq for item in items] == list(range(8))
    assert [item.command for item in items] == [INCLUSION] * 4 + [EXCLUSION] * 3 + [CIRCLE_IN]
    assert [item.param1 for item in items] == [4.0] * 4 + [3.0] * 3 + [5000.25]
    # The ring is not closed: the last vertex is the polygon's last, not its first again.
    assert [(i.latitude_deg, i.longitude_deg) for i in items[:4]] == list(KEEP_IN.vertices)
    assert (items[6].latitude_deg, items[6].longitude_deg) == KEEP_OUT.vertices[-1]
    assert {item.frame for item in items} == {mavlink.MAV_FRAME_GLOBAL}


vertex = st.tuples(
    st.floats(-89.9, 89.9, allow_nan=False), st.floats(-179.9, 179.9, allow_nan=False)
)
polygons = st.builds(
    lambda vertices, inclusion: FencePolygon(vertices=tuple(vertices), inclusion=inclusion),
    st.lists(vertex, min_size=3, max_size=12),
    st.booleans(),
)
circles = st.builds(
    lambda centre, radius, inclusion: FenceCircle(
        latitude_deg=centre[0], longitude_deg=centre[1], radius_m=radius, inclusion=inclusion
    ),
    vertex,
    st.floats(1.0, 1e5),
    st.booleans(),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(polygons, max_size=4), st.lists(circles, max_size=4))
def test_a_read_back_rebuilds_the_polygons_and_circles_sent(
    sent_polygons: list[FencePolygon], sent_circles: list[FenceCircle]
) -> None:
    wire = [over_the_wire(item) for item in fence_items(sent_circles, sent_polygons)]
    assert same_polygons(fence_polygons(wire), tuple(sent_polygons))
    assert len(fence_circles(wire)) == len(sent_circles)
    # What the vehicle holds is what a second upload sends, item for item.
    again = fence_items(fence_circles(wire), fence_polygons(wire))
    assert [(i.command, i.param1, i.latitude_deg) for i in again] == [
        (i.command, i.param1, i.latitude_deg) for i in wire
    ]


def _vertices(command: int, counts: list[float]) -> list[MissionItem]:
    return [
        MissionItem(seq=k, frame=0, command=command, param1=n, latitude_deg=47.4 + k * 1e-3)
        for k, n in enumerate(counts)
    ]


@pytest.mark.parametrize(
    ("items", "says"),
    [
        (_vertices(INCLUSION, [3, 3]), "has only 2: the list ends"),
        (
            _vertices(INCLUSION, [4, 4, 3, 4]),
            "item 2 (NAV_FENCE_POLYGON_VERTEX_INCLUSION, count 3)",
        ),
        (_vertices(INCLUSION, [2, 2]), "starts a polygon of 2 vertices"),
        (_vertices(INCLUSION, [3.5, 3.5, 3.5]), "starts a polygon of 3.5 vertices"),
        (
            [*_vertices(INCLUSION, [3, 3]), replace(_vertices(EXCLUSION, [3])[0], seq=2)],
            "item 2 (NAV_FENCE_POLYGON_VERTEX_EXCLUSION, count 3) is inside the polygon",
        ),
        (
            [
                *_vertices(INCLUSION, [3]),
                MissionItem(seq=1, frame=0, command=CIRCLE_OUT, param1=3.0),
            ],
            "item 1 (NAV_FENCE_CIRCLE_EXCLUSION, count 3) is inside the polygon of 3",
        ),
    ],
)
def test_a_read_back_that_is_not_whole_polygons_is_refused_by_name(
    items: list[MissionItem], says: str
) -> None:
    with pytest.raises(MalformedFence) as caught:
        fence_polygons(items)
    assert says in str(caught.value)
    assert exit_code(caught.value) == 1  # the vehicle's list, not the user's input


def test_verify_compares_each_vertex_by_what_arduplane_keeps() -> None:
    sent = fence_items((), (KEEP_IN,))
    kept = [storage.stored_fence_item(item) for item in sent]
    assert compare_items(sent, kept, ArduPilotRules(), mission_type=MissionType.FENCE) == []
    moved = [*kept[:2], replace(kept[2], latitude_deg=kept[2].latitude_deg + 2e-7), kept[3]]
    assert compare_items(sent, moved, ArduPilotRules(), mission_type=MissionType.FENCE) == [
        "item 2: latitude_deg 47.4501111 != 47.4501113"
    ]
    recounted = [*kept[:3], replace(kept[3], param1=5.0)]
    assert compare_items(sent, recounted, ArduPilotRules(), mission_type=MissionType.FENCE) == [
        "item 3: param1 4 != 5"
    ]


# ---------------------------------------------------------------------------------------
# What is refused before anything is sent.


@pytest.mark.parametrize(
    ("mission_fence", "field", "says"),
    [
        (
            {"fence_polygons": (KEEP_IN, FencePolygon(vertices=KEEP_IN.vertices[:2]))},
            "geofence polygon 1",
            "2 vertices: a polygon needs at least 3",
        ),
        (
            {"fence_circles": (replace(KEEP_IN_CIRCLE, radius_m=0.0),)},
            "geofence circle 0",
            "radius 0 m",
        ),
        (
            {"fence_polygons": (FencePolygon(vertices=((47.4, 8.5), (91.0, 8.5), (47.5, 8.6))),)},
            "geofence item 1",
            "outside -90..90",
        ),
    ],
)
def test_a_fence_no_firmware_takes_is_refused_naming_it(
    paper: Mission, mission_fence: dict[str, object], field: str, says: str
) -> None:
    with pytest.raises(UavplanError) as caught:
        check_fence(replace(paper, **mission_fence))  # type: ignore[arg-type]
    assert caught.value.field == field and says in str(caught.value)
    assert exit_code(caught.value) == 2


# ArduPlane 4.7.0-dev SITL (git 90700977c5) measured: (fence, its answer). NO_SPACE for a
# count above 84 items ("Only 84 items are supported"); ERROR ("Fence exceeds storage size")
# above 672 bytes.
STORAGE_TABLE = [
    ((polygon(83),), (), MissionResult.ACCEPTED),  # 4 + 2 + 8 * 83 = 670 bytes
    ((polygon(84),), (), MissionResult.ERROR),  # 678
    ((polygon(40), polygon(40, inclusion=False)), (), MissionResult.ACCEPTED),  # 648
    ((), tuple(circle(k) for k in range(51)), MissionResult.ACCEPTED),  # 4 + 13 * 51 = 667
    ((), tuple(circle(k) for k in range(52)), MissionResult.ERROR),  # 680
    ((polygon(85),), (), MissionResult.NO_SPACE),
]


@pytest.mark.parametrize(("polygons_", "circles_", "firmware_says"), STORAGE_TABLE)
def test_arduplanes_fence_storage_is_refused_before_sending_as_the_firmware_would(
    polygons_: tuple[FencePolygon, ...],
    circles_: tuple[FenceCircle, ...],
    firmware_says: int,
) -> None:
    items = fence_items(circles_, polygons_)
    fits = firmware_says == MissionResult.ACCEPTED
    assert (ardupilot_fence_bytes(items) <= AP_FENCE_STORAGE_BYTES) == fits
    if fits:
        ArduPilotRules().check_fence_items(items)
    else:
        with pytest.raises(FenceRefused, match="bytes of ArduPilot's fence storage"):
            ArduPilotRules().check_fence_items(items)
    VerifyRules().check_fence_items(items)  # other firmwares: their own storage, unknown
    # Our SITL vehicle answers as the firmware did, from the same rules.
    server = VehicleMissions(home=None)
    answer = _upload(server, items)
    assert answer == firmware_says
    assert server.fence == (tuple(storage.stored_fence_item(i) for i in items) if fits else ())


def test_more_than_255_vertices_are_refused_before_sending() -> None:
    big = fence_items((), (polygon(256),))
    with pytest.raises(FenceRefused, match="256 vertices: ArduPilot keeps a polygon's vertex"):
        ArduPilotRules(fence_storage_bytes=0xFFFF).check_fence_items(big)
    # The firmware answers the first such item with MAV_MISSION_INVALID_PARAM1 (measured
    # with param1 255.5); the SITL vehicle does so too.
    assert storage.check_fence_item(big[0]) == MissionResult.INVALID_PARAM1
    assert storage.check_fence_item(replace(big[0], param1=255.0)) == MissionResult.ACCEPTED


def _upload(server: VehicleMissions, items: tuple[MissionItem, ...]) -> int:
    sender = (255, 190)
    replies = server.handle(MissionCount(count=len(items), mission_type=1), sender, 0.0)
    for item in items:
        if any(isinstance(reply, MissionAck) for reply, _ in replies):
            break
        replies = server.handle(MissionItemMessage(item=item, mission_type=1), sender, 0.0)
    acks = [reply for reply, _ in replies if isinstance(reply, MissionAck)]
    assert acks, replies
    return int(acks[-1].result)


def test_the_sitl_stores_polygons_as_arduplane_does() -> None:
    """ArduPlane 4.7 read back: counts as bytes (3.7 -> 3), a bow tie taken as it came,
    a circle's radius as a float32, FENCE_TOTAL the vertices and circles plus 2."""
    bow_tie = FencePolygon(vertices=((47.39, 8.54), (47.40, 8.55), (47.39, 8.55), (47.40, 8.54)))
    items = fence_items((replace(KEEP_IN_CIRCLE, radius_m=500.0004),), (bow_tie,))
    server = VehicleMissions(home=None)
    assert _upload(server, items) == MissionResult.ACCEPTED
    assert [item.param1 for item in server.fence] == [4.0] * 4 + [f32(500.0004)]
    assert storage.fence_total(server.fence) == 7
    assert storage.fence_total(fence_items(tuple(circle(k) for k in range(51)))) == 53
    truncated = [replace(item, param1=3.7) for item in fence_items((), (polygon(3),))]
    assert [storage.stored_fence_item(item).param1 for item in truncated] == [3.0] * 3


# ---------------------------------------------------------------------------------------
# Over UDP on 127.0.0.1.


@pytest.fixture
def sitl() -> Iterator[SitlProcess]:
    """`uavplan sitl` sending to a free port, as ArduPilot SITL does; `.url` to listen on."""
    port = free_udp_port()
    vehicle = SitlProcess(SCENARIO, f"udpout:{LOCALHOST}:{port}", speedup=50.0)
    vehicle.url = f"udpin:{LOCALHOST}:{port}"  # type: ignore[attr-defined]
    yield vehicle
    vehicle.stop()


@pytest.mark.slow
def test_polygons_upload_verify_and_download_to_a_plan_with_the_same_polygons(
    sitl: SitlProcess, fenced: Mission, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = write_mission(fenced, tmp_path / "fenced.plan")
    url = sitl.url  # type: ignore[attr-defined]
    assert uavplan("upload", str(source), "--connect", url) == 0
    out = capsys.readouterr().out
    assert "verified; geofence verified: 7 geofence circles and 2 polygons (7 vertices)" in out
    back = tmp_path / "back.plan"
    assert uavplan("download", "--connect", url, "--out", str(back)) == 0
    assert "and 7 geofence circles and 2 polygons (7 vertices) to" in capsys.readouterr().out
    got = read_plan(back)
    assert same_polygons(got.fence_polygons, fenced.fence_polygons)
    assert [c.inclusion for c in got.fence_circles] == [c.inclusion for c in fenced.fence_circles]
    for mine, held in zip(fenced.fence_circles, got.fence_circles, strict=True):
        assert held.radius_m == f32(mine.radius_m)  # ArduPlane 4.7: a float32
        assert abs(held.latitude_deg - mine.latitude_deg) <= 0.5 * E7 + 1e-12
    # The download uploads again, and verifies: what the vehicle holds is sendable as is.
    assert uavplan("upload", str(back), "--connect", url) == 0
    assert "geofence verified: 7 geofence circles and 2 polygons" in capsys.readouterr().out
    # `uavplan inspect` lists the polygons.
    assert uavplan("inspect", str(back)) == 0
    shown = capsys.readouterr().out
    assert "fence: inclusion polygon of 4 vertices: (47.3801235, 8.5201235)," in shown
    assert "fence: exclusion polygon of 3 vertices:" in shown


@pytest.mark.slow
def test_a_two_vertex_polygon_is_refused_before_anything_is_sent(
    sitl: SitlProcess, fenced: Mission, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = replace(fenced, fence_polygons=(KEEP_IN, FencePolygon(vertices=KEEP_OUT.vertices[:2])))
    source = write_mission(bad, tmp_path / "bad.plan")
    assert uavplan("upload", str(source), "--connect", sitl.url) == 2  # type: ignore[attr-defined]
    captured = capsys.readouterr()
    assert captured.out == ""
    assert f"{source}: geoFence.polygons[1].polygon: 2 vertices: a polygon needs 3" in captured.err
    # A Mission built in code is refused the same, by the upload, before it connects.
    with pytest.raises(FenceRefused, match="geofence polygon 1: 2 vertices: a polygon needs"):
        link.upload(bad, sitl.url)  # type: ignore[attr-defined]
    # A polygon ArduPlane cannot store is refused once its heartbeat names it, still before
    # any mission message: the mission is not left on board without its fence.
    big = write_mission(replace(fenced, fence_polygons=(polygon(84),)), tmp_path / "big.plan")
    assert uavplan("upload", str(big), "--connect", sitl.url) == 2  # type: ignore[attr-defined]
    captured = capsys.readouterr()
    assert captured.out == ""
    assert (
        "geofence: 7 geofence circles and 1 polygon (84 vertices) need 769 bytes of "
        "ArduPilot's fence storage, and it holds 672"
    ) in captured.err
    assert sitl.proc.poll() is None
    assert not any(line.startswith("uavplan sitl: mission:") for line in sitl.output)


@pytest.mark.slow
def test_a_fence_the_sitl_cannot_store_is_refused_by_it_and_the_old_one_kept(
    sitl: SitlProcess, fenced: Mission
) -> None:
    """Sent without ArduPilot's rules (as to a vehicle whose firmware is unknown), the fence
    reaches the SITL vehicle, which refuses it as ArduPlane does and keeps the one it had."""
    with MavlinkLink(sitl.url) as link:  # type: ignore[attr-defined]
        link.wait_heartbeat(10.0)
        ardupilot = verify_rules(
            autopilot=MavAutopilot.ARDUPILOTMEGA, mav_type=None, numbering=Firmware.ARDUPILOT
        )
        report = upload_mission(link, fenced, rules=ardupilot)
        assert report.fence == "verified"
        held = download_items(link, mission_type=MissionType.FENCE)
        for fence, says in (
            ((polygon(84),), "MAV_MISSION_ERROR"),  # 678 bytes: "Fence exceeds storage size"
            ((polygon(85),), "MAV_MISSION_NO_SPACE"),  # "Only 84 items are supported"
        ):
            with pytest.raises(TransferError) as caught:
                unknown = VerifyRules(home_at_0=True)
                # MAVLink's own rules compare the float32 sent, and ArduPlane keeps whole
                # centimetres, truncated: the items in whole metres, so the mission itself
                # verifies and the fence is what is refused.
                items = tuple(
                    replace(i, altitude_m=float(round(i.altitude_m))) for i in fenced.items
                )
                alone = replace(fenced, items=items, fence_polygons=fence, fence_circles=())
                upload_mission(link, alone, rules=unknown)
            assert str(caught.value).startswith(
                "the mission was uploaded and verified, but the geofence was not: vehicle "
                "refused the geofence upload"
            )
            assert f"): {says} (" in str(caught.value) or f"upload: {says} (" in str(caught.value)
            assert exit_code(caught.value) == 1
            assert download_items(link, mission_type=MissionType.FENCE) == held


@pytest.mark.slow
def test_a_vehicle_that_refuses_the_fence_exits_1_without_done(
    fenced: Mission, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = write_mission(fenced, tmp_path / "fenced.plan")
    with PymavlinkVehicle(
        refuse={MissionType.FENCE: MissionResult.ERROR}, timing=Timing(item_timeout_s=0.1)
    ) as vehicle:
        code = uavplan("upload", str(source), "--connect", vehicle.url, "--timeout", "0.3")
    captured = capsys.readouterr()
    assert code == 1 and captured.out == ""
    assert "but the geofence was not: vehicle refused the geofence upload: MAV_MISSION_ERROR" in (
        captured.err
    )


@pytest.mark.slow
def test_mavsdk_holds_the_polygons_and_a_download_reads_them_back(
    fenced: Mission, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    source = write_mission(fenced, tmp_path / "fenced.plan")
    with MavsdkAutopilot(timeout_s=0.05) as autopilot:
        assert uavplan("upload", str(source), "--connect", autopilot.url, "--timeout", "0.3") == 0
        assert "geofence verified: 7 geofence circles and 2 polygons" in capsys.readouterr().out
        # MAVSDK reports each list from its own thread, after its ACK: waited for.
        uploads = autopilot.wait_uploads(2)  # the mission, then the geofence
        fences = [items for _, kind, items in uploads if kind == MissionType.FENCE]
        assert [i.command for i in fences[-1]] == [INCLUSION] * 4 + [EXCLUSION] * 3 + [
            CIRCLE_OUT
        ] * 6 + [CIRCLE_IN]
        back = tmp_path / "back.plan"
        assert uavplan("download", "--connect", autopilot.url, "--out", str(back),
                       "--timeout", "0.3") == 0  # fmt: skip
    got = read_mission(back)
    assert same_polygons(got.fence_polygons, fenced.fence_polygons)
    assert [c.radius_m for c in got.fence_circles] == [
        f32(c.radius_m) for c in fenced.fence_circles
    ]


def test_a_fence_beyond_672_bytes_asks_for_brd_sd_fence_and_only_then(
    paper: Mission, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mission_planner.link import params, session

    asked: list[str] = []

    def read_param(_link: object, name: str, _timing: Timing) -> float | None:
        asked.append(name)
        return sd_kb

    monkeypatch.setattr(params, "read_param", read_param)
    small, big = (
        replace(paper, fence_polygons=(KEEP_IN,)),
        replace(paper, fence_polygons=(polygon(100),)),
    )
    sd_kb: float | None = 4.0
    rules = ArduPilotRules()
    assert session._fence_room(None, rules, small, Timing()) is rules  # type: ignore[arg-type]
    assert asked == []
    roomy = session._fence_room(None, rules, big, Timing())  # type: ignore[arg-type]
    assert asked == ["BRD_SD_FENCE"] and isinstance(roomy, ArduPilotRules)
    assert roomy.fence_storage_bytes == 4096
    roomy.check_fence_items(fence_items(big.fence_circles, big.fence_polygons))
    sd_kb = 0.0  # not set: the built-in 672 bytes, and the upload refuses the fence
    assert session._fence_room(None, rules, big, Timing()) is rules  # type: ignore[arg-type]
    assert session._fence_room(None, VerifyRules(), big, Timing()) == VerifyRules()  # type: ignore[arg-type]
