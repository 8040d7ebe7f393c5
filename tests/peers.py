"""Real MAVLink peers on 127.0.0.1 for tests: a MAVSDK autopilot, our own pymavlink vehicle
(error ACKs, signature checks) with its minimal vehicle side `MissionServer`, a seeded lossy
UDP relay, `uavplan sitl` as a child process, and `RecordingLink`, a `Link` wrapper that
keeps what went each way. Ports are picked free."""

from __future__ import annotations

import ctypes
import os
import queue
import random
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mission_planner.link.mavlink import (
    Link,
    MavlinkLink,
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
from mission_planner.link.transfer import Timing
from mission_planner.mission.model import MavAutopilot, MavFrame, MavType, MissionItem

LOCALHOST = "127.0.0.1"
ROOT = Path(__file__).resolve().parents[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind((LOCALHOST, 0))
        return int(sock.getsockname()[1])


# ---------------------------------------------------------------------------------------


def _item_from_mavsdk(raw: Any) -> MissionItem:
    frame = int(raw.frame)
    scale = (
        1.0 if frame == MavFrame.MISSION else 1e7
    )  # MAVSDK keeps MISSION_ITEM_INT's raw integers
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
    """MAVSDK configured as an autopilot with the MissionRawServer plugin on a free UDP port.
    `url` is what our client connects with; `uploads` holds each incoming list MAVSDK
    reported, as (result name, mission_type, items).

    By default MAVSDK listens and our client sends first (`udpout:`). With `sends=True` it
    sends to the port instead, as PX4 SITL sends to 14540, and our client listens there
    with MAVSDK's own spelling (`udp://:PORT`).

    `timeout_s` is MAVSDK's own re-request interval (`Mavsdk::set_timeout_s`, 0.5 s by
    default); the lossy tests shorten it for a 127.0.0.1 round trip of well under 1 ms.
    """

    def __init__(self, *, timeout_s: float | None = None, sends: bool = False) -> None:
        import mavsdk
        from mavsdk.cmavsdk_loader import _cmavsdk_lib
        from mavsdk.plugins.mission_raw_server import MissionRawServer

        self.port = free_udp_port()
        self.url = f"udp://:{self.port}" if sends else f"udpout:{LOCALHOST}:{self.port}"
        self.uploads: list[tuple[str, int, tuple[MissionItem, ...]]] = []
        self._changed = threading.Condition()
        config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT)
        self._mavsdk = mavsdk.Mavsdk(config)
        if timeout_s is not None:
            # Not wrapped by the Python binding; the C API takes (handle, seconds).
            _cmavsdk_lib.mavsdk_set_timeout_s.argtypes = [ctypes.c_void_p, ctypes.c_double]
            _cmavsdk_lib.mavsdk_set_timeout_s.restype = None
            _cmavsdk_lib.mavsdk_set_timeout_s(self._mavsdk._handle, timeout_s)
        direction = "udpout" if sends else "udpin"
        result = self._mavsdk.add_any_connection(f"{direction}://{LOCALHOST}:{self.port}")
        if int(result) != 0:
            raise RuntimeError(f"MAVSDK could not open {direction} {self.port}: {result!r}")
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
# Test doubles: a minimal vehicle side, and a recording wrapper.


@dataclass(kw_only=True)
class RecordingLink:
    """A `Link` wrapper that keeps what went each way."""

    inner: Link
    sent: list[MissionMessage] = field(default_factory=list)
    received: list[MissionMessage] = field(default_factory=list)

    def send(self, message: MissionMessage) -> None:
        self.sent.append(message)
        self.inner.send(message)

    def receive(self, deadline: float) -> MissionMessage | None:
        message = self.inner.receive(deadline)
        if message is not None:
            self.received.append(message)
        return message


@dataclass
class _Incoming:
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    deadline: float = 0.0
    requests: int = 0


class MissionServer:
    """The vehicle side of the mission protocol, as a message-in/messages-out machine, for
    one peer and without item checks (the SITL vehicle's `VehicleMissions` has both).

    It asks for items in order and re-requests on silence (`timing.item_timeout_s`,
    `timing.retries`), commits a list only once every item arrived, and serves downloads
    statelessly. `refuse` maps a mission_type to the MAV_MISSION_RESULT to answer every
    upload of it with (for error ACKs); `capacity` bounds a list; `legacy_requests` asks
    with the deprecated MISSION_REQUEST, as old firmware does.
    """

    def __init__(
        self,
        *,
        timing: Timing | None = None,
        refuse: Mapping[int, int] | None = None,
        capacity: int = 718,
        accepted_types: Sequence[int] = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY),
        legacy_requests: bool = False,
    ) -> None:
        self.timing = timing or Timing()
        self.refuse = dict(refuse or {})
        self.capacity = capacity
        self.accepted_types = tuple(accepted_types)
        self.legacy_requests = legacy_requests
        self.lists: dict[int, tuple[MissionItem, ...]] = {t: () for t in self.accepted_types}
        self.uploads_completed = 0
        self._incoming: _Incoming | None = None
        self._lock = threading.Lock()

    def handle(self, message: MissionMessage, now: float) -> list[MissionMessage]:
        with self._lock:
            return self._handle(message, now)

    def _handle(self, message: MissionMessage, now: float) -> list[MissionMessage]:
        match message:
            case MissionCount(count=count, mission_type=mt):
                if mt in self.refuse:
                    return [MissionAck(result=self.refuse[mt], mission_type=mt)]
                if mt not in self.accepted_types:
                    return [MissionAck(result=MissionResult.UNSUPPORTED, mission_type=mt)]
                if count > self.capacity:
                    return [MissionAck(result=MissionResult.NO_SPACE, mission_type=mt)]
                if count == 0:
                    self.lists[mt] = ()
                    self.uploads_completed += 1
                    return [MissionAck(result=MissionResult.ACCEPTED, mission_type=mt)]
                self._incoming = _Incoming(mission_type=mt, count=count)
                return [self._request(now)]
            case MissionItemMessage(item=item, mission_type=mt):
                incoming = self._incoming
                if incoming is None or mt != incoming.mission_type:
                    return []
                if item.seq != len(incoming.items):
                    return [self._request(now)]  # a repeat or a stray: ask for what we need
                incoming.items.append(item)
                if len(incoming.items) < incoming.count:
                    incoming.requests = 0
                    return [self._request(now)]
                self.lists[mt] = tuple(incoming.items)
                self.uploads_completed += 1
                self._incoming = None
                return [MissionAck(result=MissionResult.ACCEPTED, mission_type=mt)]
            case MissionRequestList(mission_type=mt):
                if mt not in self.accepted_types:
                    return [MissionAck(result=MissionResult.UNSUPPORTED, mission_type=mt)]
                return [MissionCount(count=len(self.lists[mt]), mission_type=mt)]
            case MissionRequest(seq=seq, mission_type=mt):
                held = self.lists.get(mt, ())
                if seq >= len(held):
                    return [MissionAck(result=MissionResult.INVALID_SEQUENCE, mission_type=mt)]
                return [MissionItemMessage(item=held[seq], mission_type=mt)]
            case MissionClearAll(mission_type=mt):
                for t in self.lists:
                    if mt in (t, MissionType.ALL):
                        self.lists[t] = ()
                return [MissionAck(result=MissionResult.ACCEPTED, mission_type=mt)]
        return []

    def _request(self, now: float) -> MissionMessage:
        incoming = self._incoming
        assert incoming is not None
        incoming.requests += 1
        incoming.deadline = now + self.timing.item_timeout_s
        return MissionRequest(
            seq=len(incoming.items),
            mission_type=incoming.mission_type,
            legacy=self.legacy_requests,
        )

    def poll(self, now: float) -> list[MissionMessage]:
        """Re-request on silence; abandon (OPERATION_CANCELLED) once retries are spent."""
        with self._lock:
            incoming = self._incoming
            if incoming is None or now < incoming.deadline:
                return []
            if incoming.requests > self.timing.retries:
                self._incoming = None
                return [
                    MissionAck(
                        result=MissionResult.OPERATION_CANCELLED,
                        mission_type=incoming.mission_type,
                    )
                ]
            return [self._request(now)]

    def serve(self, link: Link, stop: threading.Event, *, tick_s: float = 0.02) -> None:
        """Answer `link` until `stop` is set."""
        while not stop.is_set():
            message = link.receive(time.monotonic() + tick_s)
            now = time.monotonic()
            replies = self.handle(message, now) if message is not None else []
            for reply in replies + self.poll(now):
                link.send(reply)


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
            mav_type=MavType.FIXED_WING,
            autopilot=MavAutopilot.ARDUPILOTMEGA,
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


# ---------------------------------------------------------------------------------------


class SitlProcess:
    """`uavplan sitl --scenario SCENARIO --connect URL` as a child process, its output read
    line by line; ready once it said so."""

    def __init__(
        self,
        scenario: Path,
        connect: str | None,
        *extra: str,
        speedup: float = 50.0,
        out: Path | None = None,
    ) -> None:
        args = [sys.executable, "-m", "mission_planner", "sitl", "--scenario", str(scenario)]
        if connect is not None:  # None: the vehicle's default URL
            args += ["--connect", connect]
        args += ["--speedup", str(speedup)]
        if out is not None:
            args += ["--out", str(out)]
        self.proc = subprocess.Popen(
            [*args, *extra],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()
        self.wait_for("ready:", timeout_s=30)

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line)

    def wait_for(self, text: str, timeout_s: float = 20) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            if text in line:
                return line
        raise AssertionError(f"the vehicle never said {text!r}:\n{''.join(self.output)}")

    def stop(self, sig: int = signal.SIGTERM) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise


@contextmanager
def sitl_process(
    scenario: Path, connect: str | None, *extra: str, speedup: float = 50.0
) -> Iterator[SitlProcess]:
    """A `uavplan sitl` vehicle for the duration of the block, stopped (SIGTERM) after."""
    vehicle = SitlProcess(scenario, connect, *extra, speedup=speedup)
    try:
        yield vehicle
    finally:
        vehicle.stop()
