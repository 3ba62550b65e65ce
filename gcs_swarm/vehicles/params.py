"""Read named parameters (PARAM_REQUEST_READ -> PARAM_VALUE) with retries and a deadline.

Sans-IO like `commands`: ``read(...)`` returns the requests to transmit, ``handle_value``
takes PARAM_VALUE, ``poll(now_s)`` resends and times out. Integer parameters travel
byte-wise encoded (the int's bits in the float field), as PX4 sends them and MAVSDK reads them;
a read or write with ``bytewise=False`` uses the plain float value instead (C-cast: ArduPilot's
encoding; the vehicle's autopilot strategy says which).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2

MAV_PARAM_TYPE_REAL32 = 9
_INT_TYPES = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}


def decode_param_value(value: float, param_type: int, bytewise: bool = True) -> float:
    """The numeric value of a PARAM_VALUE field (byte-wise encoded, or a plain float)."""
    fmt = _INT_TYPES.get(param_type)
    if fmt is None or not bytewise:
        return float(value)
    raw = struct.pack("<f", value)
    size = struct.calcsize(fmt)
    return float(struct.unpack(fmt, raw[:size])[0])


def encode_param_value(value: float, param_type: int, bytewise: bool = True) -> float:
    """The wire float of a value: byte-wise for integer types (PX4's convention), else the
    value as a float."""
    fmt = _INT_TYPES.get(param_type)
    if fmt is None or not bytewise:
        return float(value)
    raw = struct.pack(fmt, int(value)).ljust(4, b"\x00")
    return float(struct.unpack("<f", raw)[0])


@dataclass(eq=False)
class ParamRead:
    """One parameter read (or write, when ``set_value`` is given): ``value`` once answered
    (for a write: the value the vehicle echoes back); ``timed_out`` if never."""

    target_system: int
    target_component: int
    name: str
    value: float | None = None
    timed_out: bool = False
    tries: int = 0
    set_value: float | None = None
    param_type: int = MAV_PARAM_TYPE_REAL32
    #: integers byte-wise in the float field (PX4), else as a plain float (ArduPilot)
    bytewise: bool = True
    _deadline_s: float = field(default=math.inf, repr=False)

    @property
    def done(self) -> bool:
        """Answered or given up."""
        return self.value is not None or self.timed_out

    def message(self) -> MAVLinkMessage:
        """PARAM_REQUEST_READ by name (index -1), or PARAM_SET (byte-wise ints, as PX4)."""
        if self.set_value is not None:
            return mavlink2.MAVLink_param_set_message(
                self.target_system, self.target_component, self.name.encode("ascii"),
                encode_param_value(self.set_value, self.param_type, self.bytewise),
                self.param_type)
        return mavlink2.MAVLink_param_request_read_message(
            self.target_system, self.target_component, self.name.encode("ascii"), -1
        )


class ParamReader:
    """Pending parameter reads to any number of vehicles."""

    def __init__(self, *, timeout_s: float = 1.0, retries: int = 3) -> None:
        self.timeout_s = timeout_s
        self.retries = retries
        self._pending: dict[tuple[int, str], ParamRead] = {}

    def read(
        self, target_system: int, target_component: int, name: str, now_s: float,
        *, bytewise: bool = True,
    ) -> tuple[ParamRead, list[MAVLinkMessage]]:
        """Start reading ``name``; returns the read and the request to transmit."""
        key = (target_system, name)
        existing = self._pending.get(key)
        if existing is not None:
            return existing, []
        req = ParamRead(target_system, target_component, name, tries=1, bytewise=bytewise)
        req._deadline_s = now_s + self.timeout_s
        self._pending[key] = req
        return req, [req.message()]

    def write(
        self, target_system: int, target_component: int, name: str, value: float,
        param_type: int, now_s: float, *, bytewise: bool = True,
    ) -> tuple[ParamRead, list[MAVLinkMessage]]:
        """Start setting ``name`` to ``value``; done when the vehicle echoes PARAM_VALUE."""
        req = ParamRead(target_system, target_component, name, tries=1, set_value=value,
                        param_type=param_type, bytewise=bytewise)
        req._deadline_s = now_s + self.timeout_s
        self._pending[(target_system, name)] = req
        return req, [req.message()]

    def handle_value(self, msg: MAVLinkMessage) -> ParamRead | None:
        """Complete the read a PARAM_VALUE answers (None if it answers none)."""
        name = msg.param_id
        if isinstance(name, bytes):
            name = name.decode("ascii", "replace")
        name = name.rstrip("\x00")
        req = self._pending.pop((msg.get_header().srcSystem, name), None)
        if req is None:
            return None
        req.value = decode_param_value(msg.param_value, int(msg.param_type), req.bytewise)
        return req

    def poll(self, now_s: float) -> list[MAVLinkMessage]:
        """Resend overdue requests; give up on those out of retries. Messages to transmit."""
        out: list[MAVLinkMessage] = []
        for key, req in list(self._pending.items()):
            if now_s < req._deadline_s:
                continue
            if req.tries > self.retries:
                req.timed_out = True
                del self._pending[key]
                continue
            req.tries += 1
            req._deadline_s = now_s + self.timeout_s
            out.append(req.message())
        return out
