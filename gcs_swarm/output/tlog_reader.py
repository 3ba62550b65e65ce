"""Attitude and thrust histories per vehicle from a `fly` run's flight.tlog (figures 24-25).

Walks the tlog's records (8-byte timestamp, one packet: `gcs_swarm.mavlink.TlogWriter`'s
format) and decodes only the three messages used, with the project's parser (CRC checked);
a file that is not laid out that way is read with ``pymavlink.mavutil.mavlink_connection``
instead (the tlog is a file, not a link, so its polling API is harmless here). Times are
the vehicle's ``time_boot_ms`` in seconds (its own clock since boot, which under a
``--speed`` run is scaled mission time, not wall time).

- attitude: ATTITUDE (roll, pitch, yaw in rad; FRD body relative to NED) per source system id;
- thrust (normalised 0..1): ATTITUDE_TARGET sent by the vehicle (what the autopilot tracks);
  when a vehicle sent none, the SET_ATTITUDE_TARGET the coordinator sent it (keyed by
  ``target_system``). Runs flown with velocity setpoints have neither: ``thrust`` is empty.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.mavlink import (
    FrameParser,
    MAVLinkMessage,
    dialect,  # noqa: F401  (sets MAVLINK20 before mavutil loads)
    mavlink2,
)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AttitudeSeries:
    """One vehicle's attitude: t_s (K,), roll/pitch/yaw (K,) rad."""

    t_s: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray


@dataclass(frozen=True)
class ThrustSeries:
    """One vehicle's normalised thrust: t_s (K,), thrust (K,) 0..1, and its message name."""

    t_s: FloatArray
    thrust: FloatArray
    source: str  # "ATTITUDE_TARGET" or "SET_ATTITUDE_TARGET"


@dataclass(frozen=True)
class FlightAttitude:
    """Per system id: attitude and thrust series (either may lack a vehicle)."""

    attitude: dict[int, AttitudeSeries] = field(default_factory=dict)
    thrust: dict[int, ThrustSeries] = field(default_factory=dict)


_WANTED = (mavlink2.MAVLINK_MSG_ID_ATTITUDE, mavlink2.MAVLINK_MSG_ID_ATTITUDE_TARGET,
           mavlink2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET)
_TS_BYTES = 8


def _tlog_messages(data: bytes) -> list[MAVLinkMessage] | None:
    """The wanted messages of a tlog laid out as TlogWriter writes it, in order; None if a
    record is not a MAVLink 1 or 2 packet (another layout: read it with mavutil)."""
    parser = FrameParser(wanted_ids=_WANTED, keep_undecoded=False)
    wanted = frozenset(_WANTED)
    out: list[MAVLinkMessage] = []
    i, n = 0, len(data)
    while i < n:
        start = i + _TS_BYTES
        if start + 8 > n:
            return None
        magic = data[start]
        if magic == 0xFD:  # MAVLink 2: 10-byte header, payload, CRC, optional signature
            msg_id = data[start + 7] | (data[start + 8] << 8) | (data[start + 9] << 16)
            end = start + 12 + data[start + 1] + (13 if data[start + 2] & 0x01 else 0)
        elif magic == 0xFE:  # MAVLink 1: 6-byte header
            msg_id = data[start + 5]
            end = start + 8 + data[start + 1]
        else:
            return None
        if end > n:
            return None
        if msg_id in wanted:
            out.extend(f.msg for f in parser.feed_datagram(data[start:end]) if f.msg is not None)
        i = end
    return out


def _mavutil_messages(path: str | Path) -> list[MAVLinkMessage]:
    from pymavlink import mavutil  # after the dialect import above: MAVLink 2

    conn = mavutil.mavlink_connection(str(path))
    out: list[MAVLinkMessage] = []
    try:
        while True:
            msg = conn.recv_match(type=["ATTITUDE", "ATTITUDE_TARGET", "SET_ATTITUDE_TARGET"])
            if msg is None:
                return out
            out.append(msg)
    finally:
        conn.close()


def read_flight_attitude(path: str | Path) -> FlightAttitude:
    """Attitude and thrust per system id from a tlog (module docstring for sources and units)."""
    att: dict[int, list[tuple[float, float, float, float]]] = defaultdict(list)
    echoed: dict[int, list[tuple[float, float]]] = defaultdict(list)
    commanded: dict[int, list[tuple[float, float]]] = defaultdict(list)
    messages = _tlog_messages(Path(path).read_bytes())
    if messages is None:
        messages = _mavutil_messages(path)
    for msg in messages:
        kind = msg.get_type()
        t_s = msg.time_boot_ms / 1000.0
        if kind == "ATTITUDE":
            att[msg.get_srcSystem()].append((t_s, msg.roll, msg.pitch, msg.yaw))
        elif kind == "ATTITUDE_TARGET":
            echoed[msg.get_srcSystem()].append((t_s, msg.thrust))
        else:
            commanded[msg.target_system].append((t_s, msg.thrust))
    attitude = {}
    for sys_id, rows in sorted(att.items()):
        a = np.asarray(rows, dtype=float)
        attitude[sys_id] = AttitudeSeries(a[:, 0], a[:, 1], a[:, 2], a[:, 3])
    thrust = {}
    for sys_id in sorted(set(echoed) | set(commanded)):
        source = "ATTITUDE_TARGET" if echoed.get(sys_id) else "SET_ATTITUDE_TARGET"
        a = np.asarray(echoed.get(sys_id) or commanded[sys_id], dtype=float)
        thrust[sys_id] = ThrustSeries(a[:, 0], a[:, 1], source)
    return FlightAttitude(attitude, thrust)
