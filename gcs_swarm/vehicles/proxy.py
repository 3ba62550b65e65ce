"""VehicleProxy: one vehicle's state, rebuilt from decoded telemetry (sans-IO).

Feed it every decoded message from its system id with ``handle(msg, now_s)``; read positions
and velocities in the mission frame (local ENU metres about the mission origin), computed
through the vehicle's own NED origin: GPS_GLOBAL_ORIGIN when it has been received, otherwise
derived from HOME_POSITION (home geodetic minus home's local x/y/z). ``now_s`` is mission-clock
seconds (monotonic); nothing here reads a clock.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.mavlink.dialect import MAVLinkMessage
from gcs_swarm.mission.domain import Origin

from .autopilots.base import AutopilotStrategy, FlightMode
from .frames import VehicleFrame, origin_from_home, rotmat_from_quat_wxyz

FloatArray = NDArray[np.float64]

MAV_COMP_ID_AUTOPILOT1 = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_CRITICAL, MAV_STATE_EMERGENCY, MAV_STATE_FLIGHT_TERMINATION = 5, 6, 7
MAV_SYS_STATUS_SENSOR_GPS = 0x20
MAV_SYS_STATUS_PREARM_CHECK = 0x10000000
MAV_TYPE_GCS = 6
DEFAULT_LINK_TIMEOUT_S = 3.0  # MAVSDK DEFAULT_HEARTBEAT_TIMEOUT_S

LANDED_UNDEFINED, LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 0, 1, 2, 3, 4

#: Message ids the proxy consumes (decode these, request their streams).
HEARTBEAT, SYS_STATUS, ATTITUDE, LOCAL_POSITION_NED, GPS_GLOBAL_ORIGIN = 0, 1, 30, 32, 49
BATTERY_STATUS, HOME_POSITION, EXTENDED_SYS_STATE, ATTITUDE_QUATERNION = 147, 242, 245, 31
SYSTEM_TIME = 2
CONSUMED_MESSAGE_IDS = frozenset(
    {
        HEARTBEAT,
        SYS_STATUS,
        ATTITUDE,
        LOCAL_POSITION_NED,
        ATTITUDE_QUATERNION,
        GPS_GLOBAL_ORIGIN,
        BATTERY_STATUS,
        HOME_POSITION,
        EXTENDED_SYS_STATE,
    }
)


@dataclass(frozen=True)
class Attitude:
    """Body FRD attitude w.r.t. the vehicle's NED frame, rad (yaw 0 north, + clockwise)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rollspeed_rad_s: float
    pitchspeed_rad_s: float
    yawspeed_rad_s: float


@dataclass(frozen=True)
class Battery:
    """Battery as reported: remaining 0..100 % (None if unknown), voltage V (None if unknown)."""

    remaining_pct: float | None
    voltage_v: float | None


class VehicleProxy:
    """State of one vehicle (one MAVLink system id, its autopilot component).

    Positions before the vehicle's origin is known are None; so is everything not yet heard.
    """

    def __init__(
        self, system_id: int, autopilot_strategy: AutopilotStrategy, mission_origin: Origin | None
    ) -> None:
        self.system_id = system_id
        self.component_id = MAV_COMP_ID_AUTOPILOT1
        self.strategy = autopilot_strategy
        self.mission_origin = mission_origin
        self.frame: VehicleFrame | None = None
        self.origin: Origin | None = None
        self.origin_source: str | None = None  # "GPS_GLOBAL_ORIGIN" | "HOME_POSITION"
        self.mode = FlightMode.UNKNOWN
        self.armed = False
        self.system_status = 0
        self.autopilot_id: int | None = None
        self.last_heartbeat_s: float | None = None
        self.first_heartbeat_s: float | None = None
        self.heartbeats = 0
        #: counts the messages that carry health (HEARTBEAT, SYS_STATUS, BATTERY_STATUS,
        #: EXTENDED_SYS_STATE): a per-tick health check re-reads a vehicle only when it moved
        self.status_seq = 0
        #: the latest LOCAL_POSITION_NED x, y, z m, vx, vy, vz m/s (vehicle NED), as received:
        #: arrays and mission-frame vectors are built from it on first use, not per message
        self._local_ned: tuple[float, float, float, float, float, float] | None = None
        self._pos_ned_cache: FloatArray | None = None
        self._vel_ned_cache: FloatArray | None = None
        self.position_time_s: float | None = None
        self.position_boot_ms: int | None = None
        self.attitude: Attitude | None = None
        #: body FRD w.r.t. the vehicle's NED (ATTITUDE_QUATERNION), w, x, y, z
        self.quat_ned_frd_wxyz: FloatArray | None = None
        self.attitude_time_s: float | None = None
        self.battery = Battery(None, None)
        self.landed_state = LANDED_UNDEFINED
        self.sensors_present = 0
        self.sensors_health = 0
        self.sys_status_seen = False
        self.home_lat_lon_alt: tuple[float, float, float] | None = None
        self.home_ned_m: FloatArray | None = None
        self._gps_origin: Origin | None = None
        self._home_origin: Origin | None = None
        #: pos_enu_m / vel_enu_m_s of the latest position (read several times per control
        #: tick; `refresh_enu` fills them for a whole fleet at once)
        self._pos_enu_cache: FloatArray | None = None
        self._vel_enu_cache: FloatArray | None = None
        self._rot_enu_cache: FloatArray | None = None

    # ---- input -------------------------------------------------------------------------

    def handle(self, msg: MAVLinkMessage, now_s: float) -> None:
        """Update the state from one decoded message of this vehicle (others are ignored)."""
        header = msg.get_header()
        if header.srcSystem != self.system_id:
            return
        msg_id = header.msgId
        if msg_id == LOCAL_POSITION_NED:
            self.on_local_position(msg.time_boot_ms, msg.x, msg.y, msg.z, msg.vx, msg.vy,
                                   msg.vz, now_s)
        elif msg_id == HEARTBEAT:
            if header.srcComponent != self.component_id or msg.type == MAV_TYPE_GCS:
                return  # only the autopilot's heartbeat carries mode/armed (MAVSDK rule)
            self._on_heartbeat(msg, now_s)
            self.status_seq += 1
        elif msg_id == ATTITUDE_QUATERNION:
            self.quat_ned_frd_wxyz = np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float)
            self.attitude_time_s = now_s
            self._rot_enu_cache = None
        elif msg_id == ATTITUDE:
            self.attitude = Attitude(
                msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed
            )
            if self.quat_ned_frd_wxyz is None or self.attitude_time_s is None:
                self.quat_ned_frd_wxyz = _quat_from_euler(msg.roll, msg.pitch, msg.yaw)
                self._rot_enu_cache = None
        elif msg_id == SYS_STATUS:
            self.status_seq += 1
            self.sys_status_seen = True
            self.sensors_present = int(msg.onboard_control_sensors_present)
            self.sensors_health = int(msg.onboard_control_sensors_health)
            remaining = None if msg.battery_remaining < 0 else float(msg.battery_remaining)
            voltage = None if msg.voltage_battery == 0xFFFF else msg.voltage_battery / 1000.0
            if self.battery.remaining_pct is None or remaining is not None:
                self.battery = Battery(remaining, voltage)
        elif msg_id == BATTERY_STATUS:
            self.status_seq += 1
            if msg.id == 0 and msg.battery_remaining >= 0:
                cells = [v for v in msg.voltages if v != 0xFFFF]
                voltage = sum(cells) / 1000.0 if cells else self.battery.voltage_v
                self.battery = Battery(float(msg.battery_remaining), voltage)
        elif msg_id == EXTENDED_SYS_STATE:
            self.status_seq += 1
            self.landed_state = int(msg.landed_state)
        elif msg_id == GPS_GLOBAL_ORIGIN:
            self._gps_origin = Origin(
                msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3
            )
            self._update_frame()
        elif msg_id == HOME_POSITION:
            self.home_lat_lon_alt = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
            self.home_ned_m = np.array([msg.x, msg.y, msg.z], dtype=float)
            self._home_origin = origin_from_home(*self.home_lat_lon_alt, self.home_ned_m)
            self._update_frame()

    def on_local_position(self, time_boot_ms: int, x_m: float, y_m: float, z_m: float,
                          vx_m_s: float, vy_m_s: float, vz_m_s: float, now_s: float) -> None:
        """LOCAL_POSITION_NED's fields (vehicle NED m, m/s), from `handle` or straight from
        the wire (the coordinator core's fast path: 30-50 Hz per vehicle). Stores the floats;
        arrays and mission-frame vectors are built on first use."""
        self._local_ned = (x_m, y_m, z_m, vx_m_s, vy_m_s, vz_m_s)
        self._pos_ned_cache = self._vel_ned_cache = None
        self._pos_enu_cache = self._vel_enu_cache = None
        self.position_time_s = now_s
        self.position_boot_ms = int(time_boot_ms)

    def _on_heartbeat(self, msg: MAVLinkMessage, now_s: float) -> None:
        self.autopilot_id = int(msg.autopilot)
        self.mode = self.strategy.decode_mode(int(msg.base_mode), int(msg.custom_mode))
        self.armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = int(msg.system_status)
        if self.first_heartbeat_s is None:
            self.first_heartbeat_s = now_s
        self.last_heartbeat_s = now_s
        self.heartbeats += 1

    def set_mission_origin(self, mission_origin: Origin) -> None:
        """Set (or replace) the mission origin, e.g. taken from the first vehicle's home."""
        self.mission_origin = mission_origin
        self.frame = None
        self._pos_enu_cache = self._vel_enu_cache = self._rot_enu_cache = None
        self._update_frame()

    def _update_frame(self) -> None:
        origin = self._gps_origin or self._home_origin
        source = "GPS_GLOBAL_ORIGIN" if self._gps_origin is not None else "HOME_POSITION"
        if origin is None:
            return
        if self.origin is not None and _same_origin(origin, self.origin) and self.frame:
            self.origin_source = source
            return
        self.origin, self.origin_source = origin, source
        if self.mission_origin is not None:
            # once per origin: pymap3d is not called per message
            self.frame = VehicleFrame.between(origin, self.mission_origin)
            self._pos_enu_cache = self._vel_enu_cache = self._rot_enu_cache = None

    # ---- derived state -----------------------------------------------------------------

    @property
    def pos_ned_m(self) -> FloatArray | None:
        """The latest LOCAL_POSITION_NED position, vehicle NED m (None until heard)."""
        if self._pos_ned_cache is None:
            if self._local_ned is None:
                return None
            self._pos_ned_cache = np.array(self._local_ned[:3], dtype=float)
            self._pos_ned_cache.setflags(write=False)
        return self._pos_ned_cache

    @property
    def vel_ned_m_s(self) -> FloatArray | None:
        """The latest LOCAL_POSITION_NED velocity, vehicle NED m/s (None until heard)."""
        if self._vel_ned_cache is None:
            if self._local_ned is None:
                return None
            self._vel_ned_cache = np.array(self._local_ned[3:], dtype=float)
            self._vel_ned_cache.setflags(write=False)
        return self._vel_ned_cache

    @property
    def pos_enu_m(self) -> FloatArray | None:
        """Position in the mission frame, ENU m (None until origin and position are known);
        read-only."""
        cached = self._pos_enu_cache
        if cached is not None:
            return cached
        if self.frame is None or self._local_ned is None:
            return None
        self._pos_enu_cache = self.frame.pos_enu_from_ned(self._local_ned[:3])
        self._pos_enu_cache.setflags(write=False)
        return self._pos_enu_cache

    @property
    def vel_enu_m_s(self) -> FloatArray | None:
        """Velocity in the mission frame, ENU m/s (None until known); read-only."""
        cached = self._vel_enu_cache
        if cached is not None:
            return cached
        if self.frame is None or self._local_ned is None:
            return None
        self._vel_enu_cache = self.frame.vec_enu_from_ned(self._local_ned[3:])
        self._vel_enu_cache.setflags(write=False)
        return self._vel_enu_cache

    @property
    def rot_enu_flu(self) -> FloatArray | None:
        """Attitude in the mission frame: (3, 3), columns = body FLU axes in ENU (None until
        the origin and ATTITUDE_QUATERNION (or ATTITUDE) are known)."""
        if self.frame is None or self.quat_ned_frd_wxyz is None:
            return None
        if self._rot_enu_cache is None:
            rot_ned_frd = rotmat_from_quat_wxyz(self.quat_ned_frd_wxyz)[0]
            self._rot_enu_cache = self.frame.rot_enu_flu_from_ned_frd(rot_ned_frd)
            self._rot_enu_cache.setflags(write=False)
        return self._rot_enu_cache

    @property
    def home_enu_m(self) -> FloatArray | None:
        """Home in the mission frame, ENU m (None until HOME_POSITION and the origin)."""
        if self.frame is None or self.home_ned_m is None:
            return None
        return self.frame.pos_enu_from_ned(self.home_ned_m)

    @property
    def connected(self) -> bool:
        """True once an autopilot heartbeat has been heard."""
        return self.last_heartbeat_s is not None

    def link_age_s(self, now_s: float) -> float:
        """Seconds since the autopilot was last heard: its last heartbeat or, once it has
        sent one, its last position (inf if never). A lossy link may lose three 1 Hz
        heartbeats in a row while the 30 Hz positions still come: the link is alive."""
        if self.last_heartbeat_s is None:
            return math.inf
        last = self.last_heartbeat_s
        if self.position_time_s is not None and self.position_time_s > last:
            last = self.position_time_s
        return now_s - last

    def is_lost(self, now_s: float, timeout_s: float = DEFAULT_LINK_TIMEOUT_S) -> bool:
        """Not heard for ``timeout_s`` (`link_age_s`): the vehicle is gone for the coordinator."""
        return self.link_age_s(now_s) > timeout_s

    def position_age_s(self, now_s: float) -> float:
        """Seconds since the last LOCAL_POSITION_NED (inf if never)."""
        return math.inf if self.position_time_s is None else now_s - self.position_time_s

    @property
    def failsafe(self) -> bool:
        """The autopilot reports a failsafe (system_status CRITICAL, EMERGENCY or
        FLIGHT_TERMINATION)."""
        return self.system_status in (
            MAV_STATE_CRITICAL,
            MAV_STATE_EMERGENCY,
            MAV_STATE_FLIGHT_TERMINATION,
        )

    @property
    def gps_ok(self) -> bool:
        """SYS_STATUS says GPS present and healthy (MAVSDK's global_position_ok)."""
        gps = MAV_SYS_STATUS_SENSOR_GPS
        return bool(self.sensors_present & gps and self.sensors_health & gps)

    @property
    def armable(self) -> bool:
        """SYS_STATUS PREARM_CHECK health bit (MAVSDK's is_armable)."""
        return bool(self.sensors_health & MAV_SYS_STATUS_PREARM_CHECK)

    @property
    def in_air(self) -> bool:
        """EXTENDED_SYS_STATE landed_state IN_AIR, TAKEOFF or LANDING."""
        return self.landed_state in (LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING)

    @property
    def in_setpoint_mode(self) -> bool:
        """The vehicle follows streamed setpoints (PX4 OFFBOARD / ArduPilot GUIDED)."""
        return self.mode is self.strategy.setpoint_mode


class FrameStack:
    """The linear maps ENU <- NED (N, 3, 3) and NED origins in ENU (N, 3) of a list of vehicle
    frames, stacked again only when the list changes (frames change once per vehicle origin,
    positions every tick)."""

    def __init__(self) -> None:
        self._frames: list[VehicleFrame] = []
        self._rot = np.empty((0, 3, 3))
        self._origin = np.empty((0, 3))

    def of(self, frames: list[VehicleFrame]) -> tuple[FloatArray, FloatArray]:
        """(rotations, origins) of ``frames``, row k for ``frames[k]``; read-only."""
        cached = self._frames
        if len(frames) != len(cached) or not all(map(operator.is_, frames, cached)):
            self._frames = list(frames)
            self._rot = np.array([f.enu_from_ned for f in frames]).reshape(-1, 3, 3)
            self._origin = np.array([f.origin_enu_m for f in frames]).reshape(-1, 3)
            self._rot.setflags(write=False)
            self._origin.setflags(write=False)
        return self._rot, self._origin


def refresh_enu(proxies: Iterable[VehicleProxy], stack: FrameStack | None = None) -> None:
    """Fill ``pos_enu_m`` and ``vel_enu_m_s`` of every proxy with a new position in one batched
    conversion (the same affine map as the per-vehicle properties): the control tick reads
    every vehicle's position, and per-vehicle 3-vector numpy calls cost more than the maths.
    ``stack``: keep one per caller to reuse the stacked frames from one call to the next."""
    known = [v for v in proxies if v.frame is not None and v._local_ned is not None]
    stale = [k for k, v in enumerate(known) if v._pos_enu_cache is None]
    if len(stale) < _BATCH_MIN:
        return  # the properties convert on first read
    rot_all, origin_all = (stack or FrameStack()).of([v.frame for v in known])  # type: ignore[misc]
    if len(stale) == len(known):
        rot, origin = rot_all, origin_all
    else:
        rot, origin = rot_all[stale], origin_all[stale]
    ned = np.array([known[k]._local_ned for k in stale], dtype=float)
    pos = np.einsum("nij,nj->ni", rot, ned[:, :3]) + origin
    vel = np.einsum("nij,nj->ni", rot, ned[:, 3:])
    pos.setflags(write=False)
    vel.setflags(write=False)
    for k, p, u in zip(stale, pos, vel, strict=True):
        v = known[k]
        v._pos_enu_cache, v._vel_enu_cache = p, u


#: fewer stale vehicles than this are converted one by one (no gain in batching them)
_BATCH_MIN = 4


def _quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> FloatArray:
    """w, x, y, z of a ZYX (yaw, pitch, roll) rotation."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def _same_origin(a: Origin, b: Origin) -> bool:
    # 1e-9 deg is ~0.1 mm; altitude to 1 mm
    return (
        abs(a.lat_deg - b.lat_deg) < 1e-9
        and abs(a.lon_deg - b.lon_deg) < 1e-9
        and abs(a.alt_m - b.alt_m) < 1e-3
    )
