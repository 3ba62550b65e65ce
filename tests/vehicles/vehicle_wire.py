"""Test helper: messages as they arrive off the wire (packed by a sender, parsed back)."""

from __future__ import annotations

import math

from gcs_swarm.mavlink import FrameParser, Packer
from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2

_packers: dict[tuple[int, int], Packer] = {}


def px4_metres_per_metre(lat_deg: float, alt_m: float) -> tuple[float, float]:
    """(north, east): PX4 local metres per true metre at a latitude, from the radii alone:
    PX4's projection sphere (6 371 000 m) over WGS-84's meridian and prime-vertical radii
    of curvature (+ altitude). About (1.0005, 0.9972) at 47 deg."""
    a, e2 = 6378137.0, 6.69437999014e-3
    w = 1.0 - e2 * math.sin(math.radians(lat_deg)) ** 2
    meridian, prime = a * (1.0 - e2) / w**1.5, a / math.sqrt(w)
    return 6_371_000.0 / (meridian + alt_m), 6_371_000.0 / (prime + alt_m)


def wire(msg: MAVLinkMessage, sys_id: int, comp_id: int = 1) -> MAVLinkMessage:
    """``msg`` as sent by sys_id/comp_id and decoded by the coordinator's parser."""
    packer = _packers.setdefault((sys_id, comp_id), Packer(sys_id, comp_id))
    frames = FrameParser().feed_datagram(packer.pack(msg))
    assert len(frames) == 1 and frames[0].msg is not None
    return frames[0].msg


def heartbeat(sys_id: int, custom_mode: int, *, armed: bool = False, status: int = 3,
              comp_id: int = 1, mav_type: int = 2) -> MAVLinkMessage:
    base = 1 | (128 if armed else 0)
    return wire(
        mavlink2.MAVLink_heartbeat_message(mav_type, 12, base, custom_mode, status, 3),
        sys_id, comp_id,
    )


def gps_origin(sys_id: int, lat_deg: float, lon_deg: float, alt_m: float) -> MAVLinkMessage:
    return wire(
        mavlink2.MAVLink_gps_global_origin_message(
            round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1e3), 0
        ),
        sys_id,
    )


def local_position(sys_id: int, ned_m, vel_ned_m_s=(0.0, 0.0, 0.0), t_ms: int = 0):
    return wire(
        mavlink2.MAVLink_local_position_ned_message(t_ms, *ned_m, *vel_ned_m_s), sys_id
    )


def home_position(sys_id: int, lat_deg: float, lon_deg: float, alt_m: float, ned_m):
    return wire(
        mavlink2.MAVLink_home_position_message(
            round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1e3), *ned_m,
            [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        ),
        sys_id,
    )


def command_ack(sys_id: int, command: int, result: int, *, target_system: int = 245,
                target_component: int = 190, comp_id: int = 1, progress: int = 0):
    return wire(
        mavlink2.MAVLink_command_ack_message(
            command, result, progress, 0, target_system, target_component
        ),
        sys_id, comp_id,
    )
