"""Telemetry: PX4's onboard-link stream rates, their scheduling, and the message builders.

Rates are PX4 ``configure_streams_to_default()`` for the onboard (API) link; a stream faster
than the caller's update rate is capped at one message per update. Field conventions follow
PX4 v1.16 (see ``shared/reference/px4-mavlink.md`` section 3).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs_swarm.map_projection import LocalGeodetic
from sim_bridge.autopilot.frames import frd_from_flu, quat_from_yaw, quat_ned_frd_from_enu_flu
from sim_bridge.autopilot.modes import base_mode, custom_mode
from sim_bridge.autopilot.status import AttitudeEcho, VehicleStatus

#: the flight controller's last attitude setpoint: (quaternion FLU -> ENU, body rates FLU,
#: thrust 0..1), `FlightController.attitude_setpoint` of one vehicle
AttitudeSource = Callable[[], tuple[tuple[float, float, float, float],
                                    tuple[float, float, float], float]]

M = mavlink
#: Fixed UNIX epoch of simulation time 0 (2025-01-01T00:00:00Z), for SYSTEM_TIME.
EPOCH_UNIX_S = 1_735_689_600

#: Default stream rates, Hz (0 = only on request).
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    M.MAVLINK_MSG_ID_PING: 1.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1.0,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: 0.0,
}

_SENSORS_PRESENT = 0x0200402F
_SENSORS_ENABLED = 0x0201402F
_HEALTH_ALL = 0x1320C83F
_HEALTH_GPS = 0x20
_HEALTH_PREARM = 0x10000000
_HEALTH_BATTERY = 0x02000000

#: MAV_PROTOCOL_CAPABILITY bits PX4 reports (0xE8FF).
CAPABILITIES = 0xE8FF
#: 1.16.0 release: major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE_OFFICIAL.
FLIGHT_SW_VERSION = (1 << 24) | (16 << 16) | (0 << 8) | 0xFF
_UID_BASE = 0x4E4F5458_00000000  # arbitrary board uid; PX4 SITL adds sysid - 1


class StreamScheduler:
    """Per-stream intervals (s) and due times in a heap: O(log n) per message sent."""

    _EPS_S = 1e-6

    def __init__(self, start_s: float) -> None:
        self._interval_s: dict[int, float] = {}
        self._generation: dict[int, int] = {}
        self._heap: list[tuple[float, int, int]] = []  # (due_s, msg_id, generation)
        for msg_id, rate in DEFAULT_RATES_HZ.items():
            if rate > 0.0:
                self._interval_s[msg_id] = 1.0 / rate
        self.reset(start_s)

    @staticmethod
    def is_known(msg_id: int) -> bool:
        """Whether a stream for this message id exists (SET_MESSAGE_INTERVAL FAILED otherwise)."""
        return msg_id in DEFAULT_RATES_HZ

    def interval_s(self, msg_id: int) -> float | None:
        """Current interval of a stream, s; None when it is off."""
        return self._interval_s.get(msg_id)

    def _schedule(self, msg_id: int, due_s: float) -> None:
        gen = self._generation.get(msg_id, 0) + 1
        self._generation[msg_id] = gen
        heapq.heappush(self._heap, (due_s, msg_id, gen))

    def set_interval(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 stop, 0 default, >0 microseconds."""
        if not self.is_known(msg_id) or not math.isfinite(interval_us):
            return False
        if interval_us < 0.0:
            interval = None
        elif interval_us == 0.0:
            rate = DEFAULT_RATES_HZ[msg_id]
            interval = 1.0 / rate if rate > 0.0 else None
        else:
            interval = interval_us * 1e-6
        if interval is None:
            self._interval_s.pop(msg_id, None)
            self._generation[msg_id] = self._generation.get(msg_id, 0) + 1  # drop its entry
        else:
            self._interval_s[msg_id] = interval
            self._schedule(msg_id, now_s)
        return True

    def reset(self, start_s: float) -> None:
        """Every active stream due at ``start_s`` (boot / reboot)."""
        self._heap = []
        for msg_id in self._interval_s:
            self._schedule(msg_id, start_s)

    def due(self, now_s: float) -> list[int]:
        """Message ids due at now_s, advancing their due times."""
        heap = self._heap
        limit = now_s + self._EPS_S
        if not heap or heap[0][0] > limit:
            return []
        out = []
        reschedule = []
        while heap and heap[0][0] <= limit:
            due_s, msg_id, gen = heapq.heappop(heap)
            if gen != self._generation.get(msg_id):
                continue  # stale entry of a re-configured or stopped stream
            out.append(msg_id)
            interval = self._interval_s[msg_id]
            due_s += interval
            if due_s <= limit:  # fell behind by a whole interval: re-anchor
                due_s = now_s + interval
            reschedule.append((due_s, msg_id, gen))
        for entry in reschedule:
            heapq.heappush(heap, entry)
        return out


def _clamp_int(value: float, lo: int, hi: int) -> int:
    if value != value or value == math.inf or value == -math.inf:
        return 0
    r = round(value)
    return lo if r < lo else hi if r > hi else r


def _cdeg_heading(yaw_rad: float) -> int:
    return round(math.degrees(yaw_rad) * 100.0) % 36000


class TelemetryBuilder:
    """Builds each telemetry message from a :class:`VehicleStatus` (plain pymavlink objects)."""

    def __init__(self, status: VehicleStatus, geo: LocalGeodetic, rng: np.random.Generator) -> None:
        #: set by the world that flies this vehicle: ATTITUDE_TARGET outside attitude offboard
        self.controller_attitude: AttitudeSource | None = None
        self.status = status
        self.geo = geo
        self.rng = rng
        self._ping_seq = 0
        self._geo_cache_key: tuple[float, float, float] | None = None
        self._geo_cache: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._builders: dict[int, Callable[[float], mavlink.MAVLink_message | None]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: self.system_time,
            M.MAVLINK_MSG_ID_PING: self.ping,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_ALTITUDE: self.altitude,
            M.MAVLINK_MSG_ID_VFR_HUD: self.vfr_hud,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: self.gps_global_origin,
            M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: self.position_target_local_ned,
            M.MAVLINK_MSG_ID_ATTITUDE_TARGET: self.attitude_target,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
        }

    def build(self, msg_id: int, now_s: float) -> mavlink.MAVLink_message | None:
        """The message with this id now, or None if the vehicle has nothing to say (no home...)."""
        builder = self._builders.get(msg_id)
        return builder(now_s) if builder is not None else None

    # -- helpers -------------------------------------------------------------------------------
    def _boot_ms(self, now_s: float) -> int:
        return _clamp_int((now_s - self.status.boot_s) * 1000.0, 0, 0xFFFFFFFF)

    def _usec(self, now_s: float) -> int:
        return max(0, int((now_s - self.status.boot_s) * 1e6))

    def _geodetic(self) -> tuple[float, float, float]:
        pos = self.status.pos_ned_m
        if pos != self._geo_cache_key:
            self._geo_cache = self.geo.geodetic_from_ned(*pos)
            self._geo_cache_key = pos
        return self._geo_cache

    # -- builders ------------------------------------------------------------------------------
    def heartbeat(self, now_s: float) -> mavlink.MAVLink_message:
        st = self.status
        return M.MAVLink_heartbeat_message(
            type=M.MAV_TYPE_QUADROTOR,
            autopilot=M.MAV_AUTOPILOT_PX4,
            base_mode=base_mode(st.nav_state, st.armed),
            custom_mode=custom_mode(st.nav_state),
            system_status=st.system_status,
            mavlink_version=3,
        )

    def sys_status(self, now_s: float) -> mavlink.MAVLink_message:
        st = self.status
        health = _HEALTH_ALL
        if not st.ekf_valid:
            health &= ~_HEALTH_GPS
        if not st.armable:
            health &= ~_HEALTH_PREARM
        if st.battery.warning >= 3:
            health &= ~_HEALTH_BATTERY
        bat = st.battery
        return M.MAVLink_sys_status_message(
            onboard_control_sensors_present=_SENSORS_PRESENT,
            onboard_control_sensors_enabled=_SENSORS_ENABLED,
            onboard_control_sensors_health=health,
            load=100,
            voltage_battery=_clamp_int(bat.voltage_v * 1000.0, 0, 65535),
            current_battery=_clamp_int(bat.current_a * 100.0, -1, 32767),
            battery_remaining=_clamp_int(bat.remaining * 100.0, 0, 100),
            drop_rate_comm=0,
            errors_comm=0,
            errors_count1=0,
            errors_count2=0,
            errors_count3=0,
            errors_count4=0,
        )

    def extended_sys_state(self, now_s: float) -> mavlink.MAVLink_message:
        return M.MAVLink_extended_sys_state_message(
            vtol_state=M.MAV_VTOL_STATE_UNDEFINED, landed_state=self.status.landed_state
        )

    def system_time(self, now_s: float) -> mavlink.MAVLink_message:
        return M.MAVLink_system_time_message(
            time_unix_usec=int((EPOCH_UNIX_S + now_s) * 1e6), time_boot_ms=self._boot_ms(now_s)
        )

    def ping(self, now_s: float) -> mavlink.MAVLink_message:
        self._ping_seq = (self._ping_seq + 1) & 0xFFFFFFFF
        return M.MAVLink_ping_message(
            time_usec=self._usec(now_s), seq=self._ping_seq, target_system=0, target_component=0
        )

    def attitude(self, now_s: float) -> mavlink.MAVLink_message:
        st = self.status
        roll, pitch, yaw = st.euler_rad
        p, q, r = st.rates_frd_rad_s
        return M.MAVLink_attitude_message(self._boot_ms(now_s), roll, pitch, yaw, p, q, r)

    def attitude_quaternion(self, now_s: float) -> mavlink.MAVLink_message:
        st = self.status
        w, x, y, z = st.q_ned_frd
        p, q, r = st.rates_frd_rad_s
        return M.MAVLink_attitude_quaternion_message(
            self._boot_ms(now_s), w, x, y, z, p, q, r, [0.0, 0.0, 0.0, 0.0]
        )

    def local_position_ned(self, now_s: float) -> mavlink.MAVLink_message | None:
        st = self.status
        if not st.ekf_valid:
            return None
        x, y, z = st.pos_ned_m
        vx, vy, vz = st.vel_ned_m_s
        return M.MAVLink_local_position_ned_message(self._boot_ms(now_s), x, y, z, vx, vy, vz)

    def global_position_int(self, now_s: float) -> mavlink.MAVLink_message | None:
        st = self.status
        if not st.ekf_valid:
            return None
        lat, lon, alt = self._geodetic()
        home_alt = st.home.alt_amsl_m if st.home is not None else self.geo.origin_alt_m
        vn, ve, vd = st.vel_ned_m_s
        return M.MAVLink_global_position_int_message(
            time_boot_ms=self._boot_ms(now_s),
            lat=_clamp_int(lat * 1e7, -900000000, 900000000),
            lon=_clamp_int(lon * 1e7, -1800000000, 1800000000),
            alt=_clamp_int(alt * 1000.0, -(2**31), 2**31 - 1),
            relative_alt=_clamp_int((alt - home_alt) * 1000.0, -(2**31), 2**31 - 1),
            vx=_clamp_int(vn * 100.0, -32768, 32767),
            vy=_clamp_int(ve * 100.0, -32768, 32767),
            vz=_clamp_int(vd * 100.0, -32768, 32767),
            hdg=_cdeg_heading(st.euler_rad[2]),
        )

    def gps_raw_int(self, now_s: float) -> mavlink.MAVLink_message:
        st = self.status
        n, e, d = st.pos_ned_m
        # Receiver noise (metres): about the reported h_acc/v_acc of 0.9 / 1.8 m, divided by 3.
        noise = self.rng.normal(0.0, (0.3, 0.3, 0.6))
        lat, lon, alt = self.geo.geodetic_from_ned(n + noise[0], e + noise[1], d + noise[2])
        vn, ve, _ = st.vel_ned_m_s
        speed = math.hypot(vn, ve)
        cog = _cdeg_heading(math.atan2(ve, vn)) if speed > 0.2 else 65535
        alt_mm = _clamp_int(alt * 1000.0, -(2**31), 2**31 - 1)
        return M.MAVLink_gps_raw_int_message(
            time_usec=self._usec(now_s),
            fix_type=M.GPS_FIX_TYPE_3D_FIX,
            lat=_clamp_int(lat * 1e7, -900000000, 900000000),
            lon=_clamp_int(lon * 1e7, -1800000000, 1800000000),
            alt=alt_mm,
            eph=70,
            epv=110,
            vel=_clamp_int(speed * 100.0, 0, 65534),
            cog=cog,
            satellites_visible=10,
            alt_ellipsoid=alt_mm,  # no geoid model: ellipsoid = AMSL
            h_acc=900,
            v_acc=1780,
            vel_acc=400,
            hdg_acc=0,
            yaw=0,
        )

    def home_position(self, now_s: float) -> mavlink.MAVLink_message | None:
        home = self.status.home
        if home is None:
            return None
        x, y, z = home.pos_ned_m
        return M.MAVLink_home_position_message(
            latitude=_clamp_int(home.lat_deg * 1e7, -900000000, 900000000),
            longitude=_clamp_int(home.lon_deg * 1e7, -1800000000, 1800000000),
            altitude=_clamp_int(home.alt_amsl_m * 1000.0, -(2**31), 2**31 - 1),
            x=x,
            y=y,
            z=z,
            q=list(quat_from_yaw(home.yaw_ned_rad)),
            approach_x=0.0,
            approach_y=0.0,
            approach_z=0.0,
            time_usec=self._usec(now_s),
        )

    def altitude(self, now_s: float) -> mavlink.MAVLink_message | None:
        st = self.status
        if not st.ekf_valid:
            return None
        _, _, alt = self._geodetic()
        home_alt = st.home.alt_amsl_m if st.home is not None else self.geo.origin_alt_m
        local = -st.pos_ned_m[2]
        return M.MAVLink_altitude_message(
            time_usec=self._usec(now_s),
            altitude_monotonic=alt,
            altitude_amsl=alt,
            altitude_local=local,
            altitude_relative=alt - home_alt,
            altitude_terrain=math.nan,
            bottom_clearance=math.nan,
        )

    def vfr_hud(self, now_s: float) -> mavlink.MAVLink_message | None:
        st = self.status
        if not st.ekf_valid:
            return None
        _, _, alt = self._geodetic()
        vn, ve, vd = st.vel_ned_m_s
        speed = math.hypot(vn, ve)
        return M.MAVLink_vfr_hud_message(
            airspeed=speed,
            groundspeed=speed,
            heading=_cdeg_heading(st.euler_rad[2]) // 100,
            throttle=0,  # not modelled
            alt=alt,
            climb=-vd,
        )

    def battery_status(self, now_s: float) -> mavlink.MAVLink_message:
        bat = self.status.battery
        voltages = [65535] * 10
        voltages[0] = _clamp_int(bat.voltage_v * 1000.0, 0, 65534)
        return M.MAVLink_battery_status_message(
            id=0,
            battery_function=M.MAV_BATTERY_FUNCTION_ALL,
            type=M.MAV_BATTERY_TYPE_LIPO,
            temperature=32767,
            voltages=voltages,
            current_battery=_clamp_int(bat.current_a * 100.0, -1, 32767),
            current_consumed=_clamp_int(bat.consumed_mah, 0, 2**31 - 1),
            energy_consumed=-1,
            battery_remaining=_clamp_int(bat.remaining * 100.0, 0, 100),
            time_remaining=0,
            charge_state=int(bat.warning) + 1,  # MAV_BATTERY_CHARGE_STATE OK..EMERGENCY
            voltages_ext=[0, 0, 0, 0],
            mode=0,
            fault_bitmask=0,
        )

    def gps_global_origin(self, now_s: float) -> mavlink.MAVLink_message | None:
        if not self.status.ekf_valid:
            return None
        g = self.geo
        return M.MAVLink_gps_global_origin_message(
            latitude=_clamp_int(g.origin_lat_deg * 1e7, -900000000, 900000000),
            longitude=_clamp_int(g.origin_lon_deg * 1e7, -1800000000, 1800000000),
            altitude=_clamp_int(g.origin_alt_m * 1000.0, -(2**31), 2**31 - 1),
            time_usec=self._usec(now_s),
        )

    def position_target_local_ned(self, now_s: float) -> mavlink.MAVLink_message | None:
        tr = self.status.trajectory
        if tr is None:
            return None
        values = (
            *tr.pos_ned_m, *tr.vel_ned_m_s, *tr.acc_ned_m_s2, tr.yaw_ned_rad, tr.yaw_rate_rad_s
        )
        bits = (1, 2, 4, 8, 16, 32, 64, 128, 256, 1024, 2048)
        mask = 0
        clean = []
        for v, bit in zip(values, bits, strict=True):
            if math.isnan(v):
                mask |= bit
                clean.append(0.0)
            else:
                clean.append(v)
        return M.MAVLink_position_target_local_ned_message(
            self._boot_ms(now_s), M.MAV_FRAME_LOCAL_NED, mask, *clean
        )

    def attitude_target(self, now_s: float) -> mavlink.MAVLink_message | None:
        at = self.status.attitude_target
        if at is None:  # no offboard attitude target: the flight controller's own, as PX4
            if not self.status.armed or self.controller_attitude is None:
                return None
            q_enu_flu, rates_flu, thrust_norm = self.controller_attitude()
            at = AttitudeEcho(quat_ned_frd_from_enu_flu(q_enu_flu), frd_from_flu(rates_flu),
                              thrust_norm, 0)
        p, q, r = at.rates_frd_rad_s
        thrust = 0.0 if math.isnan(at.thrust_norm) else at.thrust_norm
        return M.MAVLink_attitude_target_message(
            self._boot_ms(now_s), at.type_mask, list(at.q_ned_frd), p, q, r, thrust
        )

    def autopilot_version(self, now_s: float) -> mavlink.MAVLink_message:
        return M.MAVLink_autopilot_version_message(
            capabilities=CAPABILITIES,
            flight_sw_version=FLIGHT_SW_VERSION,
            middleware_sw_version=FLIGHT_SW_VERSION,
            os_sw_version=0,
            board_version=0,
            flight_custom_version=[0] * 8,
            middleware_custom_version=[0] * 8,
            os_custom_version=[0] * 8,
            vendor_id=0,
            product_id=0,
            uid=_UID_BASE + self.status.system_id - 1,
            uid2=[0] * 18,
        )
