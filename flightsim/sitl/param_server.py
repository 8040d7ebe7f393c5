"""The vehicle side of the MAVLink parameter protocol, over a parameter table (the SITL
vehicle's `VehicleParams`): reads by name or index, the whole list, and sets answered with
what was stored.

As ArduPilot (libraries/GCS_MAVLink/GCS_Param.cpp) and MAVSDK's ParamServer behave: a read
or set of a name the vehicle does not have gets no answer at all; a set is answered with a
PARAM_VALUE of the value stored (clamped or truncated to the type, or unchanged when the
table refuses it), broadcast, index -1; the list is streamed a few values per poll, so
that a ground station's UDP buffer is not flooded, and a new list request starts it again.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from dataclasses import replace
from typing import Protocol

from mission_planner.link.mavlink import (
    ParamRequest,
    ParamRequestList,
    ParamRequestRead,
    ParamSet,
    ParamValue,
)

log = logging.getLogger(__name__)

Sender = tuple[int, int]  # (system, component); (0, 0) broadcasts
Reply = tuple[ParamValue, Sender]
BROADCAST: Sender = (0, 0)
VALUES_PER_POLL = 20  # list values sent per poll: about 1000/s from the SITL loop


class ParamStore(Protocol):
    """What the server needs of a parameter table (`flightsim.sitl.params.VehicleParams`)."""

    def __len__(self) -> int: ...

    def names(self) -> tuple[str, ...]: ...

    def index(self, name: str) -> int | None: ...

    def get(self, name: str) -> float | None: ...

    def type_of(self, name: str) -> int: ...

    def set(self, name: str, value: float) -> float | None: ...


class ParamServer:
    """Answers PARAM_REQUEST_READ, PARAM_REQUEST_LIST and PARAM_SET from `store`.

    `handle` answers one request at once; `poll` sends the next values of a list being
    streamed.
    """

    def __init__(self, store: ParamStore, *, values_per_poll: int = VALUES_PER_POLL) -> None:
        self.store = store
        self.values_per_poll = values_per_poll
        self.sets = 0  # PARAM_SETs that changed a value (what a ground station wrote)
        self._streaming: tuple[Sender, deque[str]] | None = None  # to whom, names left
        self._lock = threading.Lock()

    def _value(self, name: str, *, index: int | None = None) -> ParamValue | None:
        value = self.store.get(name)
        if value is None:
            return None
        at = self.store.index(name) if index is None else index
        return ParamValue(
            name=name,
            value=value,
            param_type=self.store.type_of(name),
            count=len(self.store),
            index=-1 if at is None else at,
        )

    def handle(self, message: ParamRequest, sender: Sender, now: float) -> list[Reply]:
        with self._lock:
            match message:
                case ParamRequestRead(name=name, index=index) if index < 0:
                    found = self._value(name)
                    return [] if found is None else [(found, sender)]
                case ParamRequestRead(index=index):
                    names = self.store.names()
                    if index >= len(names):
                        return []
                    found = self._value(names[index], index=index)
                    return [] if found is None else [(found, sender)]
                case ParamRequestList():
                    self._streaming = (sender, deque(self.store.names()))
                    return self._stream()
                case ParamSet(name=name, value=value):
                    before = self.store.get(name)
                    if before is None:
                        log.debug("PARAM_SET of %s, which the vehicle does not have", name)
                        return []
                    stored = self.store.set(name, value)
                    if stored is not None and stored != before:
                        self.sets += 1
                        log.info("parameter %s set to %g (was %g)", name, stored, before)
                    # Answered with what the vehicle holds now, to every ground station.
                    echo = self._value(name)
                    if echo is None:
                        return []
                    return [(replace(echo, index=-1), BROADCAST)]
        return []

    def poll(self, now: float) -> list[Reply]:
        """The next values of a list being streamed (none when no list was asked for)."""
        with self._lock:
            return self._stream()

    def _stream(self) -> list[Reply]:
        if self._streaming is None:
            return []
        target, left = self._streaming
        out: list[Reply] = []
        while left and len(out) < self.values_per_poll:
            found = self._value(left.popleft())
            if found is not None:
                out.append((found, target))
        if not left:
            self._streaming = None
        return out
