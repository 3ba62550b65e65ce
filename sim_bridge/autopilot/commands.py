"""Incoming MAVLink of one vehicle: commands/ACKs, setpoints, params, PING/TIMESYNC, missions.

Command semantics are PX4 v1.16's (``Commander::handle_command``, ``mavlink_receiver.cpp``):
accepted only for target system own/0 and component 1/0; NaN parameters mean "default"; the
ACK goes to the sender with progress 0 and result_param2 0; unknown commands are UNSUPPORTED.

Deviations, all because PX4 would send no ACK at all (the client just times out): an invalid
ARM_DISARM param1 and an INJECT_FAILURE unit/type no module handles are answered UNSUPPORTED.
INJECT_FAILURE of unit 105 (MAVLink signal) is not in PX4 v1.16; here OFF silences the link
(after the ACK) and OK restores it. Any motor OFF stops all rotors (a quadrotor without a
failure-tolerant allocator falls either way).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot.modes import NavState, UnsupportedAutoModeError, decode_set_mode
from sim_bridge.autopilot.params import UnknownParamError
from sim_bridge.autopilot.setpoints import (
    SetpointRejectedError,
    decode_attitude,
    decode_global_int,
    decode_local_ned,
)
from sim_bridge.autopilot.status import Home

if TYPE_CHECKING:
    from sim_bridge.autopilot.core import Autopilot

M = mavlink
Msgs = list[mavlink.MAVLink_message]

_FORCE_MAGIC = 21196
_INT32_UNSET = (0x7FFFFFFF, 0x7FF80000)
_GCS_TYPES = (M.MAV_TYPE_GCS, M.MAV_TYPE_ONBOARD_CONTROLLER)
_RELATIVE_ALT_FRAMES = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)

_UNIT_BATTERY = 100
_UNIT_MOTOR = 101
_UNIT_MAVLINK_SIGNAL = 105
_TYPE_OK = 0
_TYPE_OFF = 1
_TYPE_WRONG = 4


def _finite(value: float) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


def _round(value: float, default: int = -1) -> int:
    return round(value) if _finite(value) else default


class CommandHandler:
    """Dispatches received messages for one :class:`Autopilot` and builds the replies."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self._by_msg: dict[int, Callable[[mavlink.MAVLink_message, float], Msgs]] = {
            M.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._command_long,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._command_int,
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: self._set_position_target_local,
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: self._set_position_target_global,
            M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._set_attitude_target,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._param_request_list,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._param_request_read,
            M.MAVLINK_MSG_ID_PARAM_SET: self._param_set,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._mission_request_list,
            M.MAVLINK_MSG_ID_PING: self._ping,
            M.MAVLINK_MSG_ID_TIMESYNC: self._timesync,
        }
        self._by_cmd: dict[int, Callable[[list[float], int, float], tuple[int, Msgs]]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            M.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            M.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            M.MAV_CMD_NAV_LAND: self._cmd_land,
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._cmd_rtl,
            M.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
            M.MAV_CMD_DO_SET_HOME: self._cmd_set_home,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            M.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_request_capabilities,
            M.MAV_CMD_DO_FLIGHTTERMINATION: self._cmd_flight_termination,
            M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._cmd_reboot_shutdown,
            M.MAV_CMD_INJECT_FAILURE: self._cmd_inject_failure,
        }

    def handle(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        handler = self._by_msg.get(msg.id)
        if handler is None:
            return []
        replies = handler(msg, now_s)
        # STATUSTEXTs queued while handling go out with the reply, before it.
        pending = self.ap.take_pending()
        return pending + replies if pending else replies

    def _for_me(self, target_system: int, target_component: int) -> bool:
        return target_system in (0, self.ap.system_id) and target_component in (0, 1)

    # -- link ----------------------------------------------------------------------------------
    def _heartbeat(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if msg.type in _GCS_TYPES:
            self.ap.note_gcs_heartbeat(now_s)
        return []

    def _ping(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if msg.target_system == 0 and msg.target_component == 0:
            return [M.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(),
                                           msg.get_srcComponent())]
        return []

    def _timesync(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if msg.tc1 != 0:
            return []
        now_ns = max(0, int((now_s - self.ap.boot_s) * 1e9))
        return [M.MAVLink_timesync_message(tc1=now_ns, ts1=msg.ts1)]

    def _mission_request_list(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        return [M.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(), 0,
                                                msg.mission_type)]

    # -- setpoints -----------------------------------------------------------------------------
    def _accept_setpoint(self, decode: Callable[[], object], now_s: float) -> Msgs:
        try:
            sp = decode()
        except SetpointRejectedError as exc:
            if exc.statustext is not None:
                return self.ap.text(M.MAV_SEVERITY_CRITICAL, exc.statustext)
            return []
        self.ap.setpoint = sp  # type: ignore[assignment]
        self.ap.setpoint_s = now_s
        return []

    def _set_position_target_local(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        q = self.ap.status.q_ned_frd
        return self._accept_setpoint(lambda: decode_local_ned(msg, q), now_s)

    def _set_position_target_global(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component) or not self.ap.ekf_valid:
            return []
        home = self.ap.home
        home_alt = home.alt_amsl_m if home is not None else None
        return self._accept_setpoint(
            lambda: decode_global_int(msg, self.ap.geo.ned_from_geodetic, home_alt), now_s
        )

    def _set_attitude_target(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        return self._accept_setpoint(lambda: decode_attitude(msg), now_s)

    # -- parameters ----------------------------------------------------------------------------
    def _param_request_list(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        return list(self.ap.params.all_param_values())

    def _param_request_read(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        params = self.ap.params
        try:
            name = msg.param_id if msg.param_index == -1 else params.name_at(msg.param_index)
            return [params.param_value(name)]
        except UnknownParamError:
            return []  # PX4 stays silent; the client times out

    def _param_set(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        params = self.ap.params
        name = msg.param_id
        try:
            value = params.decode_set(name, msg.param_value, msg.param_type)
        except UnknownParamError:
            return []
        with contextlib.suppress(ValueError):  # non-finite: keep the old value, echo it
            params.set(name, value)
        self._param_side_effects(name)
        return [params.param_value(name)]

    def _param_side_effects(self, name: str) -> None:
        bat = self.ap.battery
        p = self.ap.params
        if name == "BAT1_CAPACITY":
            remaining = bat.remaining
            bat.capacity_mah = p["BAT1_CAPACITY"]
            bat.set_remaining(remaining)
        elif name == "BAT1_N_CELLS":
            bat.n_cells = int(p["BAT1_N_CELLS"])
        elif name in ("BAT1_V_CHARGED", "BAT1_V_EMPTY"):
            bat.v_charged, bat.v_empty = p["BAT1_V_CHARGED"], p["BAT1_V_EMPTY"]

    # -- commands ------------------------------------------------------------------------------
    def _command_long(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                  msg.param7]
        return self._run(msg, msg.command, params, M.MAV_FRAME_GLOBAL, now_s)

    def _command_int(self, msg: mavlink.MAVLink_message, now_s: float) -> Msgs:
        if not self._for_me(msg.target_system, msg.target_component):
            return []
        # PX4: x, y are degE7 (INT32_MAX / 0x7ff80000 = unset), z is a float.
        if msg.x in _INT32_UNSET and msg.y in _INT32_UNSET:
            lat, lon = math.nan, math.nan
        else:
            lat, lon = msg.x * 1e-7, msg.y * 1e-7
        params = [msg.param1, msg.param2, msg.param3, msg.param4, lat, lon, msg.z]
        return self._run(msg, msg.command, params, msg.frame, now_s)

    def _run(self, msg: mavlink.MAVLink_message, command: int, params: list[float], frame: int,
             now_s: float) -> Msgs:
        handler = self._by_cmd.get(command)
        before: Msgs = []
        if handler is None:
            result = M.MAV_RESULT_UNSUPPORTED
        else:
            result, before = handler(params, frame, now_s)
        ack = M.MAVLink_command_ack_message(
            command=command,
            result=result,
            progress=0,
            result_param2=0,
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
        )
        after = self._after_ack
        self._after_ack = None
        if after is not None:
            after()
        return [*before, ack]

    _after_ack: Callable[[], None] | None = None

    def _cmd_arm_disarm(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        action = _round(p[0])
        if action not in (0, 1):
            self.ap.queue_text(M.MAV_SEVERITY_CRITICAL, f"Unsupported ARM_DISARM param: {p[0]:.3f}")
            return M.MAV_RESULT_UNSUPPORTED, []
        forced = _round(p[1]) == _FORCE_MAGIC
        if action == 1:
            return self.ap.arm(now_s, forced), []
        return self.ap.disarm(now_s, forced), []

    def _cmd_set_mode(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        try:
            state = decode_set_mode(p[0], p[1], p[2])
        except UnsupportedAutoModeError:
            self.ap.queue_text(M.MAV_SEVERITY_CRITICAL, "Unsupported auto mode")
            return M.MAV_RESULT_TEMPORARILY_REJECTED, []
        if state is None:
            return M.MAV_RESULT_ACCEPTED, []
        return self.ap.request_mode(state, now_s), []

    def _cmd_takeoff(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        alt = p[6]
        if _finite(alt):
            if frame in _RELATIVE_ALT_FRAMES and self.ap.home is not None:
                alt += self.ap.home.alt_amsl_m
            self.ap.takeoff_down_m = self.ap.geo.origin_alt_m - alt
        else:
            self.ap.takeoff_down_m = None
        return self.ap.request_mode(NavState.AUTO_TAKEOFF, now_s, restart=True), []

    def _cmd_land(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        result = self.ap.request_mode(NavState.AUTO_LAND, now_s, restart=True)
        if result == M.MAV_RESULT_ACCEPTED:
            self.ap.queue_text(M.MAV_SEVERITY_INFO, "Landing at current position")
        return result, []

    def _cmd_rtl(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        return self.ap.request_mode(NavState.AUTO_RTL, now_s, restart=True), []

    def _global_to_ned(self, lat: float, lon: float, alt: float, frame: int) -> tuple[float, ...]:
        ap = self.ap
        n, e, d = ap.status.pos_ned_m
        if _finite(alt) and frame in _RELATIVE_ALT_FRAMES and ap.home is not None:
            alt += ap.home.alt_amsl_m
        if _finite(lat) and _finite(lon):
            n2, e2, d2 = ap.geo.ned_from_geodetic(lat, lon, alt if _finite(alt) else 0.0)
            n, e = n2, e2
            if _finite(alt):
                d = d2
        elif _finite(alt):
            d = ap.geo.origin_alt_m - alt
        return n, e, d

    def _cmd_reposition(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        if p[1] != 1.0:  # exactly MAV_DO_REPOSITION_FLAGS_CHANGE_MODE (NaN fails too)
            return M.MAV_RESULT_UNSUPPORTED, []
        result = self.ap.request_mode(NavState.AUTO_LOITER, now_s)
        if result == M.MAV_RESULT_ACCEPTED and self.ap.armed and not self.ap.landed:
            goal = self._global_to_ned(p[4], p[5], p[6], frame)
            self.ap.navigator.set_goal((goal[0], goal[1], goal[2]), p[3] if _finite(p[3]) else None)
        return result, []

    def _cmd_set_home(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        ap = self.ap
        if ap.params["COM_HOME_EN"] < 1 or not ap.ekf_valid:
            return M.MAV_RESULT_DENIED, []
        if _finite(p[0]) and p[0] > 0.5:
            ap.set_home_here()
            return M.MAV_RESULT_ACCEPTED, []
        lat, lon, alt = p[4], p[5], p[6]
        if not (_finite(lat) and _finite(lon) and _finite(alt)):
            return M.MAV_RESULT_DENIED, []
        if frame in _RELATIVE_ALT_FRAMES and ap.home is not None:
            alt += ap.home.alt_amsl_m
        ned = ap.geo.ned_from_geodetic(lat, lon, alt)
        yaw = p[3] if _finite(p[3]) else ap.status.euler_rad[2]
        ap.set_home(Home(ned, lat, lon, alt, yaw))
        return M.MAV_RESULT_ACCEPTED, []

    def _cmd_set_message_interval(self, p: list[float], frame: int,
                                  now_s: float) -> tuple[int, Msgs]:
        msg_id = _round(p[0])
        ok = self.ap.streams.set_interval(msg_id, p[1], now_s)
        return (M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED), []

    def _cmd_request_message(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        msg = self.ap.telemetry.build(_round(p[0]), now_s)
        if msg is None:
            return M.MAV_RESULT_DENIED, []
        return M.MAV_RESULT_ACCEPTED, [msg]

    def _cmd_request_capabilities(self, p: list[float], frame: int,
                                  now_s: float) -> tuple[int, Msgs]:
        if _finite(p[0]) and p[0] > 0.5:
            return M.MAV_RESULT_ACCEPTED, [self.ap.telemetry.autopilot_version(now_s)]
        return M.MAV_RESULT_ACCEPTED, []

    def _cmd_flight_termination(self, p: list[float], frame: int,
                                now_s: float) -> tuple[int, Msgs]:
        if not (_finite(p[0]) and p[0] > 0.5):
            return M.MAV_RESULT_ACCEPTED, []
        if not self.ap.armed:
            return M.MAV_RESULT_DENIED, []
        self.ap.terminate(now_s)
        return M.MAV_RESULT_ACCEPTED, []

    def _cmd_reboot_shutdown(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        if self.ap.armed:
            return M.MAV_RESULT_DENIED, []
        action = _round(p[0], 0)
        if action in (1, 3):
            self._after_ack = lambda: self.ap.reboot(now_s)
        elif action == 2:
            self.ap.request_shutdown()
        return M.MAV_RESULT_ACCEPTED, []

    def _cmd_inject_failure(self, p: list[float], frame: int, now_s: float) -> tuple[int, Msgs]:
        ap = self.ap
        if int(ap.params["SYS_FAILURE_EN"]) != 1:
            return M.MAV_RESULT_DENIED, []
        unit, ftype, instance = _round(p[0]), _round(p[1]), _round(p[2], 0)
        if unit == _UNIT_MOTOR and 0 <= instance <= 8:
            if ftype == _TYPE_OK:
                ap.motor_failed = False
            elif ftype == _TYPE_OFF:
                ap.motor_failed = True
            elif ftype != _TYPE_WRONG:  # WRONG only skews ESC telemetry, which is not sent
                return M.MAV_RESULT_UNSUPPORTED, []
            return M.MAV_RESULT_ACCEPTED, []
        if unit == _UNIT_BATTERY and instance == 0 and ftype in (_TYPE_OK, _TYPE_OFF):
            ap.battery.force_empty = ftype == _TYPE_OFF
            return M.MAV_RESULT_ACCEPTED, []
        if unit == _UNIT_MAVLINK_SIGNAL and ftype in (_TYPE_OK, _TYPE_OFF):
            ap.request_link_silent(ftype == _TYPE_OFF)
            return M.MAV_RESULT_ACCEPTED, []
        return M.MAV_RESULT_UNSUPPORTED, []
