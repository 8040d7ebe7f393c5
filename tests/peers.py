"""Real MAVLink peers on 127.0.0.1 for tests: a MAVSDK autopilot, our own pymavlink vehicle
(error ACKs, signature checks), and a seeded lossy UDP relay. Ports are picked free."""

from __future__ import annotations

import ctypes
import random
import select
import socket
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from mission_planner.link.mavlink import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_TYPE_FIXED_WING,
    MavlinkLink,
)
from mission_planner.link.transfer import MissionServer, Timing
from mission_planner.mission.model import MissionItem

LOCALHOST = "127.0.0.1"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((LOCALHOST, 0))
        return int(sock.getsockname()[1])


# ---------------------------------------------------------------------------------------


def _item_from_mavsdk(raw: Any) -> MissionItem:
    frame = int(raw.frame)
    scale = 1.0 if frame == 2 else 1e7  # MAVSDK keeps MISSION_ITEM_INT's raw integers
    return MissionItem(
        seq=int(raw.seq),
        frame=frame,
        command=int(raw.command),
        param1=float(raw.param1),
        param2=float(raw.param2),
        param3=float(raw.param3),
        param4=float(raw.param4),
        latitude_deg=int(raw.x) / scale,
        longitude_deg=int(raw.y) / scale,
        altitude_m=float(raw.z),
        autocontinue=bool(raw.autocontinue),
        current=bool(raw.current),
    )


class MavsdkAutopilot:
    """MAVSDK configured as an autopilot with the MissionRawServer plugin, listening on a
    free UDP port. `url` is what our client connects to; `uploads` holds each incoming
    list MAVSDK reported, as (result name, mission_type, items).

    `timeout_s` is MAVSDK's own re-request interval (`Mavsdk::set_timeout_s`, 0.5 s by
    default); the lossy tests shorten it for a 127.0.0.1 round trip of well under 1 ms.
    """

    def __init__(self, *, timeout_s: float | None = None) -> None:
        import mavsdk
        from mavsdk.cmavsdk_loader import _cmavsdk_lib
        from mavsdk.plugins.mission_raw_server import MissionRawServer

        self.port = free_udp_port()
        self.url = f"udpout:{LOCALHOST}:{self.port}"
        self.uploads: list[tuple[str, int, tuple[MissionItem, ...]]] = []
        self._changed = threading.Condition()
        config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT)
        self._mavsdk = mavsdk.Mavsdk(config)
        if timeout_s is not None:
            # Not wrapped by the Python binding; the C API takes (handle, seconds).
            _cmavsdk_lib.mavsdk_set_timeout_s.argtypes = [ctypes.c_void_p, ctypes.c_double]
            _cmavsdk_lib.mavsdk_set_timeout_s.restype = None
            _cmavsdk_lib.mavsdk_set_timeout_s(self._mavsdk._handle, timeout_s)
        result = self._mavsdk.add_any_connection(f"udpin://{LOCALHOST}:{self.port}")
        if int(result) != 0:
            raise RuntimeError(f"MAVSDK could not listen on {self.port}: {result!r}")
        self._server = MissionRawServer(self._mavsdk.server_component())
        self._server.subscribe_incoming_mission(self._on_mission)

    def _on_mission(self, result: Any, plan: Any, _user_data: Any) -> None:
        items = tuple(_item_from_mavsdk(raw) for raw in plan.mission_items)
        mission_type = int(plan.mission_items[0].mission_type) if plan.mission_items else -1
        with self._changed:
            self.uploads.append((result.name, mission_type, items))
            self._changed.notify_all()

    def wait_uploads(
        self, count: int, timeout_s: float = 10.0
    ) -> list[tuple[str, int, tuple[MissionItem, ...]]]:
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while len(self.uploads) < count:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._changed.wait(left)
            return list(self.uploads)

    def close(self) -> None:
        self._mavsdk.destroy()

    def __enter__(self) -> MavsdkAutopilot:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------


class PymavlinkVehicle:
    """Our own small vehicle: `MissionServer` behind a pymavlink link on a free UDP port,
    with ArduPilot's heartbeat. For what MAVSDK cannot do: error ACKs (`refuse`), signature
    checks (`signing_key`)."""

    def __init__(
        self,
        *,
        refuse: Mapping[int, int] | None = None,
        signing_key: bytes | None = None,
        timing: Timing | None = None,
        server: MissionServer | None = None,
    ) -> None:
        self.port = free_udp_port()
        self.url = f"udpout:{LOCALHOST}:{self.port}"
        self.server = server or MissionServer(
            timing=timing or Timing(item_timeout_s=0.1), refuse=refuse
        )
        self.link = MavlinkLink(
            f"udpin:{LOCALHOST}:{self.port}",
            system_id=1,
            component_id=1,
            mav_type=MAV_TYPE_FIXED_WING,
            autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA,
            signing_key=signing_key,
            learn_peer=True,
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self.server.serve, args=(self.link, self._stop), daemon=True
        )
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.link.close()

    def __enter__(self) -> PymavlinkVehicle:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------


@dataclass(kw_only=True)
class RelayStats:
    forwarded: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0


@dataclass(kw_only=True)
class _Direction:
    rng: random.Random
    stats: RelayStats = field(default_factory=RelayStats)
    held: bytes | None = None  # a datagram kept back to be sent after the next one
    held_since: float = 0.0


class LossyRelay:
    """A UDP relay between our client (`url`) and a vehicle listening on `vehicle_port`
    that drops, duplicates and reorders datagrams in both directions, from seeded RNGs.

    Reordering holds one datagram back and sends it after the next one in the same
    direction (or after `hold_s`, so that a lone last message is late, not lost).
    """

    def __init__(
        self,
        vehicle_port: int,
        *,
        seed: int,
        drop: float = 0.2,
        duplicate: float = 0.05,
        reorder: float = 0.05,
        hold_s: float = 0.02,
    ) -> None:
        self.drop = drop
        self.duplicate = duplicate
        self.reorder = reorder
        self.hold_s = hold_s
        self._vehicle = (LOCALHOST, vehicle_port)
        self._gcs: tuple[str, int] | None = None
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind((LOCALHOST, 0))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind((LOCALHOST, 0))
        self.port = int(self._front.getsockname()[1])
        self.url = f"udpout:{LOCALHOST}:{self.port}"
        self.up = _Direction(rng=random.Random(seed))  # GCS -> vehicle
        self.down = _Direction(rng=random.Random(seed + 1))  # vehicle -> GCS
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _emit(self, direction: _Direction, data: bytes) -> None:
        if direction is self.up:
            self._back.sendto(data, self._vehicle)
        elif self._gcs is not None:
            self._front.sendto(data, self._gcs)
        direction.stats.forwarded += 1

    def _pass(self, direction: _Direction, data: bytes) -> None:
        rng = direction.rng
        # Draw all three every time so one knob does not shift the others' sequence.
        lost, doubled, late = rng.random(), rng.random(), rng.random()
        if lost < self.drop:
            direction.stats.dropped += 1
            return
        if late < self.reorder and direction.held is None:
            direction.held, direction.held_since = data, time.monotonic()
            direction.stats.reordered += 1
            return
        self._emit(direction, data)
        if doubled < self.duplicate:
            self._emit(direction, data)
            direction.stats.duplicated += 1
        if direction.held is not None:
            self._emit(direction, direction.held)
            direction.held = None

    def _run(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self._front, self._back], [], [], 0.005)
            for sock in readable:
                data, address = sock.recvfrom(65535)
                if sock is self._front:
                    self._gcs = address
                    self._pass(self.up, data)
                else:
                    self._pass(self.down, data)
            now = time.monotonic()
            for direction in (self.up, self.down):
                if direction.held is not None and now - direction.held_since > self.hold_s:
                    held, direction.held = direction.held, None
                    self._emit(direction, held)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._front.close()
        self._back.close()

    def __enter__(self) -> LossyRelay:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
