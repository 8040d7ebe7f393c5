"""Real MAVLink peers on 127.0.0.1 for tests: a MAVSDK autopilot, our own pymavlink vehicle
(error ACKs, signature checks) with its minimal vehicle side `MissionServer`, a seeded lossy
UDP relay, `uavplan sitl` as a child process, and `RecordingLink`, a `Link` wrapper that
keeps what went each way. Ports are picked free. For the parameter protocol: MAVSDK's
ParamServer (`MavsdkAutopilot(params=...)`) and our vehicle with the SITL vehicle's
parameter server (`PymavlinkVehicle(params=...)`, `LimitedParams` to clamp or refuse)."""

from __future__ import annotations

import ctypes
import math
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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from flightsim.sitl.param_server import ParamServer, ParamStore
from flightsim.sitl.params import VehicleParams
from mission_planner.firmware.ardupilot import PARAMETERS
from mission_planner.firmware.params import ParamSpec
from mission_planner.link.clock import Clock
from mission_planner.link.mavlink import (
    Link,
    MavlinkLink,
    MavState,
    MissionAck,
    MissionClearAll,
    MissionCount,
    MissionItemMessage,
    MissionMessage,
    MissionRequest,
    MissionRequestList,
    MissionResult,
    MissionType,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
)
from mission_planner.link.transfer import ArduPilotRules, Timing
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

    def __init__(
        self,
        *,
        timeout_s: float | None = None,
        sends: bool = False,
        params: Mapping[str, int | float] | None = None,
    ) -> None:
        import mavsdk
        from mavsdk.cmavsdk_loader import _cmavsdk_lib
        from mavsdk.plugins.mission_raw_server import MissionRawServer
        from mavsdk.plugins.param_server import ParamServer as MavsdkParamServer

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
        # `params`: MAVSDK's ParamServer plugin serves them (ints as INT32, floats as
        # REAL32, both bytewise: MAVSDK's heartbeat says MAV_AUTOPILOT_GENERIC).
        self.param_server: Any = None
        if params is not None:
            self.param_server = MavsdkParamServer(self._mavsdk.server_component())
            for name, value in params.items():
                if isinstance(value, int):
                    self.param_server.provide_param_int(name, value)
                else:
                    self.param_server.provide_param_float(name, value)
        self._param_types = {name: type(value) for name, value in (params or {}).items()}

    def param(self, name: str) -> int | float:
        """What MAVSDK's ParamServer holds for `name` (its own view, not over MAVLink)."""
        if self._param_types[name] is int:
            return int(self.param_server.retrieve_param_int(name))
        return float(self.param_server.retrieve_param_float(name))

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

    @property
    def clock(self) -> Clock:
        return self.inner.clock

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


class LimitedParams(VehicleParams):
    """The SITL vehicle's parameter table with some values clamped to a range (as PX4's
    and some ArduPilot parameters are) and some read-only (ArduPilot answers a write to
    those with the value it keeps)."""

    def __init__(
        self,
        overrides: Mapping[str, float] | None = None,
        *,
        limits: Mapping[str, tuple[float, float]] | None = None,
        read_only: Sequence[str] = (),
        specs: Sequence[ParamSpec] = PARAMETERS,
    ) -> None:
        self.limits = dict(limits or {})
        self.read_only = frozenset(read_only)
        super().__init__(overrides, specs=specs)

    def set(self, name: str, value: float) -> float | None:
        if name in self.read_only:
            return self.get(name)
        if name in self.limits:
            low, high = self.limits[name]
            value = min(max(value, low), high)
        return super().set(name, value)


# What ArduPlane keeps of a list: ArduPilot's profile's packer, the one verify expects and
# our SITL stores by (tests/test_firmware_storage.py holds it to hand-computed values).
ARDUPLANE = ArduPilotRules(fixed_wing=True)


class ArduPlaneServer(MissionServer):
    """`MissionServer` keeping lists as ArduPlane does (`ARDUPLANE.stored`): whole
    truncated centimetres, params packed per command, frame 0 for commands without a
    position, autocontinue 1; fence items with autocontinue 0, frame 0 and z 0; seq 0 read
    back as its own `home`. Until
    `ready_at` (time.monotonic(); `PymavlinkVehicle(boot_s=...)` sets it) it answers every
    MISSION_COUNT with MAV_MISSION_NO_SPACE, as a booting ArduPilot does."""

    def __init__(self, *, home: MissionItem, timing: Timing | None = None) -> None:
        super().__init__(timing=timing or Timing(item_timeout_s=0.1))
        self.home = home
        self.ready_at = 0.0
        self.refused_while_starting = 0

    def _handle(self, message: MissionMessage, now: float) -> list[MissionMessage]:
        if isinstance(message, MissionCount) and now < self.ready_at:
            self.refused_while_starting += 1
            return [MissionAck(result=MissionResult.NO_SPACE, mission_type=message.mission_type)]
        before = self.uploads_completed
        replies = super()._handle(message, now)
        if self.uploads_completed != before:
            mt = message.mission_type  # type: ignore[union-attr]
            held = self.lists[mt]
            if mt == MissionType.MISSION:
                kept = [ARDUPLANE.stored(item, mt) for item in held[1:]]
                self.lists[mt] = (replace(self.home, seq=0), *kept) if held else ()
            elif mt == MissionType.FENCE:
                self.lists[mt] = tuple(ARDUPLANE.stored(item, mt) for item in held)
        return replies


class PymavlinkVehicle:
    """Our own small vehicle: `MissionServer` behind a pymavlink link on a free UDP port,
    with ArduPilot's heartbeat. For what MAVSDK cannot do: error ACKs (`refuse`), signature
    checks (`signing_key`). Without `params` it has no parameter protocol (it answers no
    PARAM_* request); with them it serves them with the SITL vehicle's `ParamServer`.

    `boot_s`: its heartbeat says `boot_state` (BOOT) for that long, then STANDBY (never,
    for math.inf); an `ArduPlaneServer` refuses uploads until `storage_lag_s` after that."""

    def __init__(
        self,
        *,
        refuse: Mapping[int, int] | None = None,
        signing_key: bytes | None = None,
        timing: Timing | None = None,
        server: MissionServer | None = None,
        params: ParamStore | None = None,
        boot_s: float = 0.0,
        boot_state: int = MavState.BOOT,
        storage_lag_s: float = 0.0,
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
        self._boot_timer: threading.Timer | None = None
        if boot_s > 0:
            self.link.heartbeat_state = (0, 0, boot_state)
            if math.isfinite(boot_s):
                self._boot_timer = threading.Timer(boot_s, self._booted)
                self._boot_timer.start()
        if isinstance(self.server, ArduPlaneServer):
            self.server.ready_at = time.monotonic() + boot_s + storage_lag_s
        self._stop = threading.Event()
        self.params = params
        self.param_server = ParamServer(params) if params is not None else None
        self._thread = threading.Thread(
            target=self.server.serve if params is None else self._serve,
            args=(self.link, self._stop),
            daemon=True,
        )
        self._thread.start()

    def _serve(self, link: MavlinkLink, stop: threading.Event) -> None:
        """`MissionServer.serve` with parameter requests answered too."""
        assert self.param_server is not None
        mission_peer = (0, 0)
        while not stop.is_set():
            received = link.receive_from(time.monotonic() + 0.02)
            now = time.monotonic()
            replies: list[Any] = []
            if received is not None:
                message = received.message
                if isinstance(message, ParamRequestRead | ParamRequestList | ParamSet):
                    replies += self.param_server.handle(message, received.sender, now)
                elif isinstance(message, MissionMessage):
                    mission_peer = received.sender
                    replies += [(m, mission_peer) for m in self.server.handle(message, now)]
            replies += [(m, mission_peer) for m in self.server.poll(now)]
            replies += self.param_server.poll(now)
            for reply, target in replies:
                link.send_to(reply, target)

    def _booted(self) -> None:
        self.link.heartbeat_state = (0, 0, MavState.STANDBY)

    def close(self) -> None:
        if self._boot_timer is not None:
            self._boot_timer.cancel()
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
        ready: str = "ready:",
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
        self.wait_for(ready, timeout_s=30)  # "ready:" once booted; "link up:" before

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


# ---------------------------------------------------------------------------------------

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


class MavproxyConsole:
    """MAVProxy as a second ground station, driven through its stdin (`say`) and read line
    by line (`expect`): an independent client of a vehicle's protocols."""

    def __init__(self, master: str, state_dir: Path, *, modules: str = "param") -> None:
        self.proc = subprocess.Popen(
            [str(MAVPROXY), f"--master={master}", "--mav20", f"--default-modules={modules}",
             f"--state-basedir={state_dir}"],
            cwd=state_dir, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.seen.append(line)
            self.lines.put(line)

    def expect(self, text: str, timeout_s: float = 20) -> str:
        """The next line holding `text` (AssertionError, with all output, if none comes)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                continue
            if text in line:
                return line
        raise AssertionError(f"MAVProxy never said {text!r}:\n{''.join(self.seen)}")

    def say(self, text: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.terminate()
        self.proc.wait(timeout=10)

    def __enter__(self) -> MavproxyConsole:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
