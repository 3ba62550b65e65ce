"""Attitude and thrust histories per vehicle from a `fly` run's flight.tlog (figures 24-25).

Reads with ``pymavlink.mavutil.mavlink_connection`` (the tlog is a file, not a link, so its
polling API is harmless here). Times are the vehicle's ``time_boot_ms`` in seconds (its own
clock since boot, which under a ``--speed`` run is scaled mission time, not wall time).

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

from gcs_swarm.mavlink import dialect  # noqa: F401  (sets MAVLINK20 before mavutil loads)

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


def read_flight_attitude(path: str | Path) -> FlightAttitude:
    """Attitude and thrust per system id from a tlog (module docstring for sources and units)."""
    att: dict[int, list[tuple[float, float, float, float]]] = defaultdict(list)
    echoed: dict[int, list[tuple[float, float]]] = defaultdict(list)
    commanded: dict[int, list[tuple[float, float]]] = defaultdict(list)
    from pymavlink import mavutil  # after the dialect import above: MAVLink 2

    conn = mavutil.mavlink_connection(str(path))
    try:
        while True:
            msg = conn.recv_match(type=["ATTITUDE", "ATTITUDE_TARGET", "SET_ATTITUDE_TARGET"])
            if msg is None:
                break
            kind = msg.get_type()
            t_s = msg.time_boot_ms / 1000.0
            if kind == "ATTITUDE":
                att[msg.get_srcSystem()].append((t_s, msg.roll, msg.pitch, msg.yaw))
            elif kind == "ATTITUDE_TARGET":
                echoed[msg.get_srcSystem()].append((t_s, msg.thrust))
            else:
                commanded[msg.target_system].append((t_s, msg.thrust))
    finally:
        conn.close()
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
