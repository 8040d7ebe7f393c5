"""`.plan` and `.waypoints` files: fixtures from real ground stations, round trips, errors."""

from __future__ import annotations

import argparse
import json
import locale
import math
import os
import shutil
import subprocess
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mission_planner.cli import exit_code
from mission_planner.cli import inspect as inspect_cli
from mission_planner.errors import MissionFileError, UavplanError
from mission_planner.firmware import Firmware
from mission_planner.mission.formats import (
    MissionFormat,
    inspect_mission_file,
    read_mission,
    write_mission,
)
from mission_planner.mission.formats.qgc_plan import format_plan, parse_plan
from mission_planner.mission.formats.wpl import format_waypoints, parse_waypoints
from mission_planner.mission.model import (
    FenceCircle,
    HomePosition,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    home_item,
)

DATA = Path(__file__).parent / "data"
NAN = math.nan


def _same(a: MissionItem, b: MissionItem) -> bool:
    return a.same_as(b) and a.current == b.current


# ----------------------------------------------------------------- fixtures from others


def test_qgc_ardupilot_plane_plan_loads_with_its_items_frames_and_altitudes() -> None:
    mission = read_mission(DATA / "qgc-ardupilot-plane.plan")
    assert mission.firmware is Firmware.ARDUPILOT
    assert mission.vehicle_type == 1
    assert mission.planned_home == HomePosition(
        latitude_deg=-35.363261, longitude_deg=149.16523, altitude_m=584.0
    )
    # (command, frame, latitude, longitude, altitude), read off the file by hand; home
    # comes back at seq 0 from plannedHomePosition.
    expected = [
        (16, 0, -35.363261, 149.16523, 584.0),
        (22, 3, -35.3605661, 149.16523, 50.0),
        (16, 3, -35.3497863, 149.1817532, 120.0),
        (16, 0, -35.363261, 149.1982764, 784.0),
        (18, 0, -35.3902103, 149.1982764, NAN),  # AltitudeMode 3, AMSL never computed
        (16, 10, -35.3902103, 149.16523, 100.0),
        (31, 3, -35.3902103, 149.1321836, 80.0),
        (178, 2, 0.0, 0.0, 0.0),
        (16, 3, -35.363261, 149.1321836, 60.0),
        (16, 3, -35.3408032, 149.143199, 40.0),
        (21, 3, -35.3659559, 149.16523, 0.0),
    ]
    assert len(mission.items) == len(expected)
    for item, (command, frame, lat, lon, alt) in zip(mission.items, expected, strict=True):
        assert (item.command, item.frame) == (command, frame)
        assert item.latitude_deg == pytest.approx(lat, abs=1e-9)
        assert item.longitude_deg == pytest.approx(lon, abs=1e-9)
        assert item.altitude_m == pytest.approx(alt, nan_ok=True)
    assert mission.items[1].param1 == 15.0 and math.isnan(mission.items[1].param4)  # null yaw
    assert mission.items[4].params == (2.0, 0.0, 250.0, 1.0)  # 2 turns, radius 250 m
    assert mission.items[7].params == (1.0, 18.0, -1.0, 0.0)  # ground speed 18 m/s
    assert [i.seq for i in mission.items] == list(range(11))
    notes = inspect_mission_file(DATA / "qgc-ardupilot-plane.plan").notes
    assert len(notes) == 1 and "mission.items[3]" in notes[0] and "150 m above terrain" in notes[0]


def test_mavsdk_sample_plan_is_px4_numbered_with_non_positional_items() -> None:
    mission = read_mission(DATA / "mavsdk-qgc-sample.plan")
    assert mission.firmware is Firmware.PX4
    assert mission.vehicle_type == 2
    assert [(i.seq, i.command, i.frame) for i in mission.items] == [
        (0, 22, 3),
        (1, 16, 3),
        (2, 2000, 2),
        (3, 16, 3),
        (4, 16, 3),
        (5, 20, 2),
    ]
    assert mission.items[0].current and not any(i.current for i in mission.items[1:])
    assert mission.items[2].params == (0.0, 0.0, 1.0, 0.0)
    assert mission.items[3].latitude_deg == 47.39827377
    assert all(i.altitude_m == 50.0 for i in mission.items if i.frame == 3)
    assert mission.planned_home.altitude_m == pytest.approx(488.93101752001763)


def test_mission_planner_waypoints_load_with_home_at_row_0() -> None:
    mission = read_mission(DATA / "mission-planner.waypoints")
    assert mission.firmware is Firmware.ARDUPILOT
    home = mission.items[0]
    assert (home.frame, home.command, home.current) == (0, 16, True)
    assert (home.latitude_deg, home.longitude_deg, home.altitude_m) == (
        47.660459,
        -122.103167,
        5.21,
    )
    assert mission.planned_home.altitude_m == 5.21
    assert len(mission.items) == 6
    assert all((i.frame, i.command, i.altitude_m) == (3, 16, 100.0) for i in mission.items[1:])
    assert mission.items[5].longitude_deg == -122.105538
    px4 = read_mission(DATA / "mission-planner.waypoints", firmware=Firmware.PX4)
    assert len(px4.items) == 5 and px4.items[0].latitude_deg == 47.661298


# ----------------------------------------------------------------- round trips

_lat = st.floats(-90, 90, allow_nan=False)
_lon = st.floats(-180, 180, allow_nan=False)
_alt = st.floats(-500, 12000, allow_nan=False)
_param = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), st.just(NAN))
_home = st.builds(HomePosition, latitude_deg=_lat, longitude_deg=_lon, altitude_m=_alt)


@st.composite
def _body_item(draw: st.DrawFn) -> MissionItem:
    frame = draw(st.sampled_from([0, 2, 3, 10]))
    positional = frame != 2
    return MissionItem(
        seq=0,
        frame=frame,
        command=draw(st.sampled_from([16, 17, 18, 19, 20, 21, 22, 31, 178, 189, 2000])),
        param1=draw(_param),
        param2=draw(_param),
        param3=draw(_param),
        param4=draw(_param),
        latitude_deg=draw(_lat) if positional else 0.0,
        longitude_deg=draw(_lon) if positional else 0.0,
        altitude_m=draw(st.one_of(_alt, st.just(NAN))) if positional else 0.0,
        autocontinue=draw(st.booleans()),
    )


@st.composite
def _missions(draw: st.DrawFn, firmware: Firmware) -> Mission:
    home = draw(_home)
    body = draw(st.lists(_body_item(), max_size=8))
    items = [home_item(home)] if firmware is Firmware.ARDUPILOT else []
    items += body
    numbered = tuple(replace(item, seq=i, current=i == 0) for i, item in enumerate(items))
    fences = draw(
        st.lists(
            st.builds(
                FenceCircle,
                latitude_deg=_lat,
                longitude_deg=_lon,
                radius_m=st.floats(1, 1e5),
                inclusion=st.booleans(),
            ),
            max_size=3,
        )
    )
    return Mission(
        items=numbered,
        planned_home=home,
        firmware=firmware,
        vehicle_type=draw(st.sampled_from([1, 2, 20])),
        fence_circles=tuple(fences),
    )


def _roundtrip(mission: Mission, kind: MissionFormat) -> tuple[str, Mission, str]:
    if kind is MissionFormat.PLAN:
        first = format_plan(mission)
        back = parse_plan(first).mission
        return first, back, format_plan(back)
    first = format_waypoints(mission)
    back = parse_waypoints(first, firmware=mission.firmware)
    return first, back, format_waypoints(back)


@pytest.mark.parametrize("kind", list(MissionFormat))
@pytest.mark.parametrize("firmware", list(Firmware))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_write_read_write_gives_identical_items(
    kind: MissionFormat, firmware: Firmware, data: st.DataObject
) -> None:
    mission = data.draw(_missions(firmware))
    first, back, second = _roundtrip(mission, kind)
    assert first == second
    assert back.firmware is firmware
    assert len(back.items) == len(mission.items)
    assert all(_same(a, b) for a, b in zip(mission.items, back.items, strict=True))
    home, got = mission.planned_home, back.planned_home
    assert abs(home.latitude_deg - got.latitude_deg) <= 1e-7
    assert abs(home.longitude_deg - got.longitude_deg) <= 1e-7
    assert abs(home.altitude_m - got.altitude_m) <= 0.01
    if kind is MissionFormat.PLAN:  # .waypoints has no place for these
        assert back.vehicle_type == mission.vehicle_type
        assert back.fence_circles == mission.fence_circles


def test_fixture_round_trips_through_both_formats(tmp_path: Path) -> None:
    original = read_mission(DATA / "qgc-ardupilot-plane.plan")
    for name in ("again.plan", "again.waypoints"):
        path = write_mission(original, tmp_path / name)
        back = read_mission(path)
        assert all(_same(a, b) for a, b in zip(original.items, back.items, strict=True))


# ----------------------------------------------------------------- the written format


def _example() -> Mission:
    home = HomePosition(latitude_deg=47.397742, longitude_deg=8.545594, altitude_m=497.5)
    items = (
        home_item(home),
        MissionItem(
            seq=1,
            frame=MavFrame.GLOBAL_RELATIVE_ALT,
            command=MavCmd.NAV_TAKEOFF,
            param1=15.0,
            latitude_deg=47.397742,
            longitude_deg=8.545594,
            altitude_m=100.0,
        ),
        MissionItem(
            seq=2, frame=MavFrame.MISSION, command=MavCmd.DO_CHANGE_SPEED, param2=45.0, param3=-1.0
        ),
        MissionItem(
            seq=3,
            frame=MavFrame.GLOBAL_TERRAIN_ALT,
            command=MavCmd.NAV_WAYPOINT,
            param2=57.5,
            param4=NAN,
            latitude_deg=47.41,
            longitude_deg=8.56,
            altitude_m=812.25,
        ),
    )
    fence = FenceCircle(latitude_deg=47.40, longitude_deg=8.55, radius_m=450.0)
    return Mission(items=items, planned_home=home, fence_circles=(fence,))


def test_plan_layout_follows_qgroundcontrol() -> None:
    doc = json.loads(format_plan(_example()))
    assert (doc["fileType"], doc["version"]) == ("Plan", 1)
    assert doc["mission"]["version"] == 2 and doc["mission"]["firmwareType"] == 3
    assert doc["rallyPoints"] == {"points": [], "version": 2}
    assert doc["geoFence"]["circles"] == [
        {"circle": {"center": [47.40, 8.55], "radius": 450.0}, "inclusion": False, "version": 1}
    ]
    assert doc["mission"]["plannedHomePosition"] == [47.397742, 8.545594, 497.5]
    items = doc["mission"]["items"]
    assert [i["doJumpId"] for i in items] == [1, 2, 3]  # home is not an item in a .plan
    takeoff, speed, waypoint = items
    assert takeoff["params"] == [15.0, 0.0, 0.0, 0.0, 47.397742, 8.545594, 100.0]
    assert (takeoff["AltitudeMode"], takeoff["Altitude"]) == (1, 100.0)
    assert takeoff["AMSLAltAboveTerrain"] is None
    assert not {"AltitudeMode", "Altitude", "AMSLAltAboveTerrain"} & speed.keys()
    assert waypoint["params"][3] is None  # NaN is written as null
    assert (waypoint["AltitudeMode"], waypoint["frame"]) == (4, 10)
    assert doc["mission"]["cruiseSpeed"] == 45.0


def test_waypoints_layout_is_12_tab_separated_fields_home_first() -> None:
    lines = format_waypoints(_example().with_firmware(Firmware.PX4)).splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [line.split("\t") for line in lines[1:]]
    assert all(len(row) == 12 for row in rows)
    assert rows[0][:4] == ["0", "1", "0", "16"] and rows[0][10] == "497.500000"
    assert rows[3][2:4] == ["10", "16"] and rows[3][7] == "nan"
    assert rows[3][8:11] == ["47.41000000", "8.56000000", "812.250000"]


@pytest.fixture
def comma_locale(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A German locale (',' as decimal separator), compiled here if the system lacks it."""
    saved = locale.setlocale(locale.LC_ALL)
    name = "de_DE.UTF-8"
    try:
        locale.setlocale(locale.LC_ALL, name)
    except locale.Error:
        localedef = shutil.which("localedef")
        if localedef is None:
            pytest.skip("no de_DE locale and no localedef to build one")
        where = tmp_path_factory.mktemp("locales")
        subprocess.run(
            [localedef, "-i", "de_DE", "-f", "UTF-8", str(where / name)],
            check=False,
            capture_output=True,
        )
        os.environ["LOCPATH"] = str(where)
        try:
            locale.setlocale(locale.LC_ALL, name)
        except locale.Error:
            pytest.skip("cannot build a de_DE locale here")
    assert locale.localeconv()["decimal_point"] == ","
    try:
        yield name
    finally:
        locale.setlocale(locale.LC_ALL, saved)
        os.environ.pop("LOCPATH", None)


@pytest.mark.slow
def test_decimal_point_whatever_the_locale(comma_locale: str, tmp_path: Path) -> None:
    mission = _example()
    text = format_waypoints(mission)
    for row in text.splitlines()[1:]:
        assert "," not in row
    assert "812.250000" in text
    plan = write_mission(mission, tmp_path / "m.plan")
    assert '"radius": 450.0' in plan.read_text()
    back = read_mission(write_mission(mission, tmp_path / "m.waypoints"))
    assert all(_same(a, b) for a, b in zip(mission.items, back.items, strict=True))


# ----------------------------------------------------------------- malformed files

_ROW = "1\t0\t3\t16\t0\t0\t0\t0\t47.1\t8.5\t100\t1"
_HOME = "0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.5\t400\t1"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "line 1: expected the header 'QGC WPL 110', found an empty file"),
        ("QGC WPL 120\n" + _HOME, "line 1: expected the header 'QGC WPL 110', found 'QGC WPL 120'"),
        ("QGC WPL 110\n", "no rows after the header"),
        (
            f"QGC WPL 110\n{_HOME}\n1\t0\t3\t16\t0",
            "line 3: expected 12 tab-separated fields, found 5",
        ),
        (
            f"QGC WPL 110\n{_HOME}\n" + _ROW.replace("47.1", "47,1"),
            "line 3: field 9 (latitude): expected a number ('.' is the decimal separator), "
            "found '47,1'",
        ),
        (
            f"QGC WPL 110\n{_HOME}\n" + _ROW.replace("\t16\t", "\tabc\t"),
            "line 3: field 4 (command): expected an integer, found 'abc'",
        ),
        (
            f"QGC WPL 110\n{_HOME}\n" + _ROW.replace("1\t", "2\t", 1),
            "line 3: field 1 (seq): expected 1",
        ),
        (
            f"QGC WPL 110\n{_HOME}\n" + _ROW[:-1] + "7",
            "line 3: field 12 (autocontinue): expected 0 or 1",
        ),
    ],
)
def test_malformed_waypoints_name_the_line(text: str, expected: str) -> None:
    with pytest.raises(MissionFileError) as caught:
        parse_waypoints(text, source="bad.waypoints")
    assert str(caught.value).startswith("bad.waypoints: ")
    assert expected in str(caught.value)


def _plan_text(**changes: object) -> str:
    doc = json.loads((DATA / "mavsdk-qgc-sample.plan").read_text())
    for path, value in changes.items():
        *parents, last = path.split("__")
        node = doc
        for part in parents:
            node = node[int(part)] if part.isdigit() else node[part]
        if value is KeyError:
            del node[int(last) if last.isdigit() else last]
        else:
            node[int(last) if last.isdigit() else last] = value
    return json.dumps(doc)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('{"fileType": "Plan",\n "version": 1,,}', "line 2, column 15: invalid JSON"),
        ("[1, 2]", "(top level): expected an object"),
        (_plan_text(fileType="Mission"), "fileType: expected 'Plan'"),
        (_plan_text(version=2), "version: expected plan version 1, found 2"),
        (_plan_text(mission__version=1), "mission.version: expected mission version 2, found 1"),
        (_plan_text(mission__items=KeyError), "mission.items: required key is missing"),
        (_plan_text(mission__items__1__command=KeyError), "mission.items[1].command: required key"),
        (
            _plan_text(mission__items__1__params=[0, 0, 0]),
            "mission.items[1].params: expected 7 entries, found 3",
        ),
        (
            _plan_text(mission__items__1__params__4="47.3"),
            "mission.items[1].params[4]: expected a number or null, found the string '47.3'",
        ),
        (
            _plan_text(mission__items__0__Altitude=KeyError),
            "mission.items[0].Altitude: required key is missing (QGroundControl needs",
        ),
        (_plan_text(mission__items__0__type="Nonsense"), "mission.items[0].type: expected"),
        (
            _plan_text(mission__plannedHomePosition=[47.3, 8.5]),
            "mission.plannedHomePosition: expected 3 entries, found 2",
        ),
        (_plan_text(geoFence__version=1), "geoFence.version: expected geofence version 2"),
    ],
)
def test_malformed_plans_name_the_key(text: str, expected: str) -> None:
    with pytest.raises(MissionFileError) as caught:
        parse_plan(text, source="bad.plan")
    assert str(caught.value).startswith("bad.plan: ")
    assert expected in str(caught.value)


def _complex_plan(tmp_path: Path) -> Path:
    doc = json.loads((DATA / "mavsdk-qgc-sample.plan").read_text())
    doc["mission"]["items"].insert(2, {"type": "ComplexItem", "complexItemType": "survey"})
    path = tmp_path / "survey.plan"
    path.write_text(json.dumps(doc))
    return path


def test_complex_items_are_named_not_dropped_silently(tmp_path: Path) -> None:
    path = _complex_plan(tmp_path)
    with pytest.raises(
        MissionFileError, match=r"mission.items\[2\] is a complex item \('survey'\)"
    ):
        read_mission(path)
    found = inspect_mission_file(path)
    assert len(found.mission.items) == 6 and len(found.unsupported) == 1


def test_unknown_extension_is_refused(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match=r"expected \.plan or \.waypoints"):
        read_mission(tmp_path / "mission.txt")


def test_write_is_atomic_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "m.plan"
    target.write_text("old")
    write_mission(_example(), target)
    assert json.loads(target.read_text())["fileType"] == "Plan"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.plan"]


# ----------------------------------------------------------------- uavplan inspect


def _inspect(*argv: str) -> int:
    # What mission_planner.cli.main does with a UavplanError, for a command not yet registered.
    parser = argparse.ArgumentParser(prog="uavplan")
    inspect_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["inspect", *argv])
    try:
        return int(args.func(args))
    except UavplanError as exc:
        print(f"uavplan inspect: error: {exc}")
        return exit_code(exc)


def test_inspect_prints_the_items_of_each_fixture(capsys: pytest.CaptureFixture[str]) -> None:
    assert _inspect(str(DATA / "qgc-ardupilot-plane.plan")) == 0
    out = capsys.readouterr().out
    assert "NAV_LOITER_TURNS" in out and "GLOBAL_TERRAIN_ALT" in out and "-35.3902103" in out
    assert "11 items" in out and "150 m above terrain" in out
    assert _inspect(str(DATA / "mission-planner.waypoints")) == 0
    assert "-122.105538" in capsys.readouterr().out
    assert _inspect(str(DATA / "mavsdk-qgc-sample.plan")) == 0
    assert "IMAGE_START_CAPTURE" in capsys.readouterr().out


def _row(out: str, seq: int) -> list[str]:
    """The cells of item `seq`'s row (two spaces apart; labels hold single spaces)."""
    for line in out.splitlines():
        cells = line.split("  ")
        if cells[0].rstrip("*") == str(seq):
            return [cell.strip() for cell in cells if cell.strip()]
    raise AssertionError(f"no row for seq {seq}:\n{out}")


def test_inspect_names_each_items_params_as_pymavlink_does(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert _inspect(str(DATA / "qgc-ardupilot-plane.plan")) == 0
    out = capsys.readouterr().out
    assert "params named by pymavlink's MAV_CMD labels" in out
    assert _row(out, 1)[:7] == ["1", "NAV_TAKEOFF", "GLOBAL_RELATIVE_ALT", "Pitch=15", "0",
                                "Flags=0", "Yaw=NaN"]  # fmt: skip
    assert _row(out, 4)[3:7] == ["Turns=2", "0", "Radius=250", "Forward moving aircraft…=1"]
    assert _row(out, 6)[3:7] == ["Heading Required=0", "Radius=-200", "0", "Xtrack Location=0"]
    assert _row(out, 7)[3:11] == ["Speed Type=1", "Speed=18", "Throttle=-1", "0", "0", "0",
                                  "0", "yes"]  # fmt: skip
    assert _row(out, 10)[3:7] == ["Abort Alt=0", "Land Mode=0", "0", "Yaw Angle=NaN"]
    # Positions keep their columns unnamed.
    assert _row(out, 2)[7:10] == ["-35.3497863", "149.1817532", "120"]
    assert _inspect(str(DATA / "mavsdk-qgc-sample.plan")) == 0
    out = capsys.readouterr().out
    assert _row(out, 2)[3:7] == ["Target Camera ID=0", "Interval=0", "Total Images=1",
                                 "Sequence Number=0"]  # fmt: skip
    assert _row(out, 5)[1:7] == ["NAV_RETURN_TO_LAUNCH", "MISSION", "0", "0", "0", "0"]
    assert "vehicle type QUADROTOR (2)" in out
    assert _inspect(str(DATA / "mission-planner.waypoints")) == 0
    out = capsys.readouterr().out
    assert _row(out, 3)[3:7] == ["Hold=0", "Accept Radius=0", "Pass Radius=0", "Yaw=0"]


def test_inspect_names_the_position_columns_of_a_command_without_a_position(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # CONDITION_CHANGE_ALT keeps its target altitude in param7 (the alt_m column), and
    # an unknown command shows its numbers bare.
    path = tmp_path / "m.waypoints"
    path.write_text(
        "QGC WPL 110\n"
        f"{_HOME}\n"
        "1\t0\t2\t113\t2.5\t0\t0\t0\t0\t0\t150\t1\n"
        "2\t0\t2\t31337\t1\t2\t3\t4\t5\t6\t7\t1\n"
    )
    assert _inspect(str(path)) == 0
    out = capsys.readouterr().out
    assert _row(out, 1)[1:10] == ["CONDITION_CHANGE_ALT", "MISSION", "Rate=2.5", "0", "0", "0",
                                  "0", "0", "Altitude=150"]  # fmt: skip
    assert _row(out, 2)[1:10] == ["31337", "MISSION", "1", "2", "3", "4", "5", "6", "7"]


def test_inspect_names_complex_items_and_malformed_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _inspect(str(_complex_plan(tmp_path))) == 1
    captured = capsys.readouterr()
    assert "complex item ('survey')" in captured.err and "NAV_TAKEOFF" in captured.out
    bad = tmp_path / "bad.waypoints"
    bad.write_text(f"QGC WPL 110\n{_HOME}\n1\t0\t3\n")
    assert _inspect(str(bad)) == 2
    assert "line 3: expected 12 tab-separated fields, found 3" in capsys.readouterr().out
