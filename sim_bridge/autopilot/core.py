"""Sans-IO PX4 v1.16 stand-in for one vehicle: MAVLink messages and ``now`` in, replies,
telemetry and a flight-controller target out.

The world loop calls :meth:`Autopilot.update` at ~100 Hz of simulation time with the fleet's
rigid-body state, forwards received (decoded, signature-checked) messages to
:meth:`Autopilot.handle_message`, sends whatever both return, and copies the target into the
fleet ``ControlTarget`` with :meth:`Autopilot.write_target`. No sockets, no clocks, no global
randomness: time is ``now_s`` (simulation seconds) and noise comes from the injected generator.

GCS link rule (for ``NAV_DLL_ACT``): the link counts as alive while a HEARTBEAT of type
MAV_TYPE_GCS (6) or MAV_TYPE_ONBOARD_CONTROLLER (18) arrived within ``COM_DL_LOSS_T``, as PX4's
telemetry_status does; it can only be lost after one was seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from gcs_swarm.map_projection import LocalGeodetic
from sim_bridge.autopilot.battery import Battery, BatteryWarning
from sim_bridge.autopilot.commands import CommandHandler
from sim_bridge.autopilot.estimator import EstimateError, NoiseSpec
from sim_bridge.autopilot.failsafe import Action, Conditions, Failsafe
from sim_bridge.autopilot.failures import Failure, FailureKind
from sim_bridge.autopilot.frames import (
    Vec3,
    enu_from_ned,
    euler_from_quat,
    frd_from_flu,
    ned_from_enu,
    quat_enu_flu_from_ned_frd,
    quat_from_yaw,
    quat_ned_frd_from_enu_flu,
    swap_ned_enu,
    yaw_enu_from_ned,
)
from sim_bridge.autopilot.modes import (
    MODE_LABELS,
    MODE_NAMES,
    NEEDS_MANUAL_CONTROL,
    PREVENTS_ARMING,
    NavState,
)
from sim_bridge.autopilot.navigator import NavEvent, Navigator
from sim_bridge.autopilot.params import ParamStore
from sim_bridge.autopilot.setpoints import OffboardSetpoint
from sim_bridge.autopilot.status import AttitudeEcho, Home, TrajectoryEcho, VehicleStatus
from sim_bridge.autopilot.telemetry import StreamScheduler, TelemetryBuilder
from sim_bridge.flight.types import ControlTarget, FleetState

M = mavlink
COMPONENT_ID = 1
NAN = math.nan
_NAN3 = (NAN, NAN, NAN)
_NAN4 = (NAN, NAN, NAN, NAN)

#: Seconds off the ground before PX4's land detector reports a takeoff.
TAKEOFF_DETECT_S = 0.1
#: Seconds resting on the ground before the land detector reports landed (PX4: ground
#: contact -> maybe landed -> landed; kept short so auto-disarm is COM_DISARM_LAND after
#: touchdown, as observed on SITL).
LAND_DETECT_S = 0.15
_MAX_DT_S = 0.1
#: PX4 v1.16 SIH's log shows the offboard-loss failsafe 1.1 s after the last setpoint with
#: COM_OF_LOSS_T = 1 s (commander's update period on top of the timeout; reference section 5)
OFFBOARD_LOSS_LATENCY_S = 0.1

_AUTO_STATES = frozenset(
    {NavState.AUTO_LOITER, NavState.AUTO_TAKEOFF, NavState.AUTO_LAND, NavState.AUTO_RTL,
     NavState.DESCEND}
)
#: nav states whose targets come from the navigator (POSCTL only as the offboard-loss fallback)
_NAVIGATOR_STATES = _AUTO_STATES | {NavState.POSCTL}
_UNAVAILABLE = frozenset(
    {NavState.AUTO_MISSION, NavState.AUTO_FOLLOW_TARGET, NavState.AUTO_PRECLAND, NavState.ORBIT,
     NavState.DESCEND, NavState.TERMINATION}
)


@dataclass(frozen=True)
class VehicleIdentity:
    """Who a simulated vehicle is and where its local NED origin (= spawn point) lies.

    ``spawn_enu_m``: world ENU position (m) of the spawn point; ``origin_*``: its geodetic
    position (deg, deg, m AMSL), the vehicle's EKF origin / GPS_GLOBAL_ORIGIN.
    """

    instance: int
    system_id: int
    spawn_enu_m: NDArray[np.float64] | tuple[float, float, float]
    origin_lat_deg: float
    origin_lon_deg: float
    origin_alt_m: float

    def __post_init__(self) -> None:
        if not 1 <= self.system_id <= 255:
            raise ValueError(f"system_id must be 1..255, got {self.system_id}")
        if len(self.spawn_enu_m) != 3:
            raise ValueError("spawn_enu_m must have 3 components")


def statustext(severity: int, text: str, chunk_id: int = 0) -> list[mavlink.MAVLink_message]:
    """STATUSTEXT message(s); texts over 50 bytes are chunked (MAVLink 2 id/chunk_seq)."""
    raw = text.encode("utf-8", "replace")
    if len(raw) <= 50:
        return [M.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks = [raw[k : k + 50] for k in range(0, len(raw), 50)]
    if len(chunks[-1]) == 50:
        chunks.append(b"")
    return [M.MAVLink_statustext_message(severity, c, chunk_id, n) for n, c in enumerate(chunks)]


class Autopilot:
    """PX4-like commander + navigator + mavlink module of one vehicle (see module docstring)."""

    def __init__(
        self,
        identity: VehicleIdentity,
        *,
        params: dict[str, float] | None = None,
        rng: np.random.Generator,
        boot_s: float = 0.0,
        ekf_warmup_s: float = 3.0,
        use_sliding_mode: bool = False,
        noise: NoiseSpec | None = None,
    ) -> None:
        self.identity = identity
        self.system_id = identity.system_id
        self.spawn_enu_m: Vec3 = (
            float(identity.spawn_enu_m[0]),
            float(identity.spawn_enu_m[1]),
            float(identity.spawn_enu_m[2]),
        )
        self.params = ParamStore(identity.system_id, params)
        self.rng = rng
        self.ekf_warmup_s = ekf_warmup_s
        self.use_sliding_mode = use_sliding_mode
        self.geo = LocalGeodetic(identity.origin_lat_deg, identity.origin_lon_deg,
                                 identity.origin_alt_m)
        p = self.params
        self.battery = Battery(p["BAT1_CAPACITY"], int(p["BAT1_N_CELLS"]), p["BAT1_V_CHARGED"],
                               p["BAT1_V_EMPTY"])
        self.status = VehicleStatus(system_id=self.system_id, boot_s=boot_s, battery=self.battery)
        self.telemetry = TelemetryBuilder(self.status, self.geo, rng)
        self.streams = StreamScheduler(boot_s)
        self.navigator = Navigator(self.params)
        self.failsafe = Failsafe(self.params)
        self.commands = CommandHandler(self)
        #: EKF-like estimate error (seeded from ``rng``); reported = truth + error
        self.estimate_error = EstimateError(rng, NoiseSpec() if noise is None else noise)
        self._truth_ned_m: Vec3 = (0.0, 0.0, 0.0)
        # Link settings read by the endpoint.
        self.link_silent = False
        self.link_loss_fraction = 0.0
        self.link_delay_s = 0.0
        self.killed = False
        self.terminated = False
        self.shut_down = False
        self.motor_failed = False
        self._pending: list[mavlink.MAVLink_message] = []
        self._statustext_id = 0
        self._shutdown_requested = False
        self._link_silent_request: bool | None = None
        self._reset_runtime(boot_s)

    def _reset_runtime(self, boot_s: float) -> None:
        """State that a (re)boot starts from."""
        self.status.boot_s = boot_s
        self.streams.reset(boot_s)
        self.user_mode = NavState.AUTO_LOITER
        self.nav_state = NavState.AUTO_LOITER
        self._mode_after_disarm = NavState.AUTO_LOITER
        self._armed = False
        self._arm_time_s = boot_s
        self.landed = True
        self._air_since_s: float | None = None
        self._ground_since_s: float | None = None
        self._landed_since_s = boot_s
        self._taken_off_since_arming = False
        #: take-off from the ground after arming (PX4 TakeoffHandling): spool-up, then ramp
        self._takeoff_ramp = False
        self._takeoff_up_m = NAN  # world ENU z of the ramped take-off carrot
        self._rampup_start_s = NAN  # when a climb was first asked for after spool-up
        self.setpoint: OffboardSetpoint | None = None
        self.setpoint_s = -math.inf
        self._gcs_last_s: float | None = None
        self._gcs_lost = False
        self._geofence_breached = False
        self._last_update_s: float | None = None
        self.takeoff_down_m: float | None = None
        self.hold_yaw_ned_rad = 0.0
        self.ekf_valid = False
        self.home: Home | None = None
        self.failsafe = Failsafe(self.params)
        self.status.home = None
        self.status.ekf_valid = False
        self._on_ground = True
        # Output target (written by write_target).
        self._motors_on = False
        self._out_kind = "off"  # off | idle | trajectory | attitude
        self._out_pos_enu: Vec3 = (NAN, NAN, NAN)
        self._out_vel_enu: Vec3 = (NAN, NAN, NAN)
        self._out_acc_enu: Vec3 = (NAN, NAN, NAN)
        self._out_yaw_enu = NAN
        self._out_yaw_rate = NAN
        self._out_quat: tuple[float, float, float, float] = (NAN, NAN, NAN, NAN)
        self._out_rates: Vec3 = (NAN, NAN, NAN)
        self._out_thrust = NAN

    # -- public read-only view -----------------------------------------------------------------
    @property
    def armed(self) -> bool:
        return self._armed

    @property
    def mode_name(self) -> str:
        """Current mode as pymavlink/MAVProxy name it (LOITER, OFFBOARD, RTL, ...)."""
        return MODE_NAMES[self.nav_state]

    @property
    def boot_s(self) -> float:
        return self.status.boot_s

    @property
    def home_ned_m(self) -> Vec3:
        return self.home.pos_ned_m if self.home is not None else (0.0, 0.0, 0.0)

    # -- messages in ---------------------------------------------------------------------------
    def handle_message(
        self, msg: mavlink.MAVLink_message, now_s: float
    ) -> list[mavlink.MAVLink_message]:
        """One received message; returns the replies to send now (see CommandHandler)."""
        if self.killed or self.shut_down:
            return []
        replies = self.commands.handle(msg, now_s)
        self._refresh_status(now_s)  # a mode / arming change shows in the very next message
        return replies

    def note_gcs_heartbeat(self, now_s: float) -> None:
        self._gcs_last_s = now_s

    def offboard_signal_ok(self, now_s: float) -> bool:
        """A valid setpoint younger than COM_OF_LOSS_T exists."""
        return self.setpoint is not None and now_s - self.setpoint_s <= self.params["COM_OF_LOSS_T"]

    # -- statustext ------------------------------------------------------------------------------
    def text(self, severity: int, message: str) -> list[mavlink.MAVLink_message]:
        """STATUSTEXT message(s) for ``message`` (a fresh chunk id when it needs chunks)."""
        if len(message.encode()) > 50:
            self._statustext_id = self._statustext_id % 65535 + 1
        return statustext(severity, message, self._statustext_id)

    def queue_text(self, severity: int, message: str) -> None:
        """A STATUSTEXT to go out with the next update()."""
        self._pending.extend(self.text(severity, message))

    # -- modes ---------------------------------------------------------------------------------
    def mode_can_run(self, state: NavState, now_s: float) -> bool:
        """PX4 mode requirements (mode_requirements.cpp) in this SITL (no manual control)."""
        if state in NEEDS_MANUAL_CONTROL or state in _UNAVAILABLE:
            return False
        if state == NavState.OFFBOARD:
            if not self._armed and self.landed:
                # PX4 v1.16 SIH (measured): accepted on the ground while disarmed with no
                # setpoint stream at all; arming then needs the signal (_arming_denied_reason)
                return True
            if not self.offboard_signal_ok(now_s):
                return False
            sp = self.setpoint
            return self.ekf_valid or (sp is not None and sp.is_attitude)
        if state in _AUTO_STATES:
            if not self.ekf_valid:
                return False
            return state != NavState.AUTO_RTL or self.home is not None
        return False

    def request_mode(self, state: NavState, now_s: float, restart: bool = False) -> int:
        """A user mode change (DO_SET_MODE, NAV_* commands): MAV_RESULT."""
        if not self.mode_can_run(state, now_s):
            self.queue_text(M.MAV_SEVERITY_CRITICAL,
                            f"Switching to {MODE_LABELS[state]} is currently not available")
            return M.MAV_RESULT_TEMPORARILY_REJECTED
        changed = state != self.user_mode
        self._set_user_mode(state)
        self.failsafe.on_user_mode_change()
        self._apply_nav_state(now_s, force_restart=restart or changed)
        return M.MAV_RESULT_ACCEPTED

    def _set_user_mode(self, state: NavState) -> None:
        self.user_mode = state
        # PX4 _nav_state_after_disarming: the last user mode that does not prevent arming,
        # Offboard included (measured: Offboard -> Land -> disarmed shows Offboard again)
        if state not in PREVENTS_ARMING:
            self._mode_after_disarm = state

    def _apply_nav_state(self, now_s: float, force_restart: bool = False) -> None:
        """Nav state from user intention, failsafe and termination; (re)start the navigator."""
        if self.terminated:
            new = NavState.TERMINATION
        elif self._armed:
            new = self.failsafe.nav_state(self.user_mode)
        else:
            new = self.user_mode
        if new != self.nav_state or force_restart:
            if new != self.nav_state:
                self.queue_text(M.MAV_SEVERITY_INFO, f"Mode: {MODE_LABELS[new]}")
            self.nav_state = new
            self._start_navigator()

    def _start_navigator(self) -> None:
        st = self.status
        yaw = st.euler_rad[2]
        self.hold_yaw_ned_rad = yaw
        self.navigator.start(self.nav_state, st.pos_ned_m, st.vel_ned_m_s, yaw, self.landed,
                             self.home_ned_m, self.takeoff_down_m)

    # -- arming --------------------------------------------------------------------------------
    def arm(self, now_s: float, forced: bool) -> int:
        """Arm (running PX4's checks unless forced): MAV_RESULT."""
        if self._armed:
            return M.MAV_RESULT_ACCEPTED
        if not forced:
            reason = self._arming_denied_reason(now_s)
            if reason is not None:
                self.queue_text(M.MAV_SEVERITY_CRITICAL, f"Arming denied: {reason}")
                return M.MAV_RESULT_TEMPORARILY_REJECTED
        self._armed = True
        self._arm_time_s = now_s
        self._landed_since_s = now_s
        self._taken_off_since_arming = False
        self._takeoff_ramp = self.landed
        self._takeoff_up_m = NAN
        self._rampup_start_s = NAN
        if self.ekf_valid:
            self._set_home_here()
        self.queue_text(M.MAV_SEVERITY_INFO, "Armed by external command")
        self._apply_nav_state(now_s, force_restart=True)
        return M.MAV_RESULT_ACCEPTED

    def _arming_denied_reason(self, now_s: float) -> str | None:
        if not self.ekf_valid:
            return "no valid position estimate"
        if self.user_mode in PREVENTS_ARMING:
            return f"{MODE_LABELS[self.user_mode]} mode prevents arming"
        if self.user_mode == NavState.OFFBOARD and not self.offboard_signal_ok(now_s):
            return "no offboard signal"
        if not self.mode_can_run(self.user_mode, now_s):
            if self.user_mode == NavState.OFFBOARD:
                return "no offboard signal"
            return f"{MODE_LABELS[self.user_mode]} mode not available"
        if self.battery.warning >= BatteryWarning.EMERGENCY:
            return "battery level too low"
        return None

    def disarm(self, now_s: float, forced: bool, reason: str = "external command") -> int:
        """Disarm (refused in the air unless forced): MAV_RESULT."""
        if not self._armed:
            return M.MAV_RESULT_ACCEPTED
        if not forced and not self.landed:
            self.queue_text(M.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return M.MAV_RESULT_TEMPORARILY_REJECTED
        self._armed = False
        self.failsafe.on_disarm()
        self.queue_text(M.MAV_SEVERITY_INFO, f"Disarmed by {reason}")
        self._set_user_mode(self._mode_after_disarm)
        self._apply_nav_state(now_s, force_restart=True)
        return M.MAV_RESULT_ACCEPTED

    def terminate(self, now_s: float) -> None:
        """Flight termination: motors off for good, nav state TERMINATION."""
        self.terminated = True
        self.queue_text(M.MAV_SEVERITY_EMERGENCY, "Flight termination active")
        self._apply_nav_state(now_s)

    # -- home ----------------------------------------------------------------------------------
    def _set_home_here(self) -> None:
        st = self.status
        lat, lon, alt = self.geo.geodetic_from_ned(*st.pos_ned_m)
        self.set_home(Home(st.pos_ned_m, lat, lon, alt, st.euler_rad[2]))

    def set_home(self, home: Home) -> None:
        self.home = home
        self.status.home = home

    def set_home_here(self) -> None:
        self._set_home_here()

    # -- failure injection ---------------------------------------------------------------------
    def inject(self, failure: Failure, now_s: float) -> None:
        """Apply a scheduled failure (see ``failures.py``)."""
        kind = failure.kind
        if kind == FailureKind.KILL:
            self.killed = True
            self.link_silent = True
            self._armed = False
        elif kind == FailureKind.LINK_CUT:
            self.link_silent = True
        elif kind == FailureKind.LINK_OK:
            self.link_silent = self.killed or self.shut_down
            self.link_loss_fraction = 0.0
            self.link_delay_s = 0.0
        elif kind == FailureKind.LINK_LOSS:
            self.link_loss_fraction = failure.value
        elif kind == FailureKind.LINK_DELAY:
            self.link_delay_s = failure.value
        elif kind == FailureKind.BATTERY:
            self.battery.set_remaining(failure.value)

    def reboot(self, now_s: float) -> None:
        """PREFLIGHT_REBOOT_SHUTDOWN reboot: boot again at now_s (params and battery persist)."""
        self._pending.clear()
        self._reset_runtime(now_s)
        self.terminated = False
        self.motor_failed = False

    def request_shutdown(self) -> None:
        """Power off at the next update (so the ACK still goes out)."""
        self._shutdown_requested = True

    def request_link_silent(self, silent: bool) -> None:
        """Silence / restore the link at the next update (so the ACK still goes out)."""
        self._link_silent_request = silent

    def take_pending(self) -> list[mavlink.MAVLink_message]:
        """STATUSTEXTs queued so far (and forget them)."""
        pending = self._pending
        self._pending = []
        return pending

    # -- the tick ------------------------------------------------------------------------------
    def update(self, now_s: float, state: FleetState, i: int) -> list[mavlink.MAVLink_message]:
        """Advance to now_s with row i of ``state``; returns telemetry due now + STATUSTEXTs."""
        last = self._last_update_s
        dt = 0.0 if last is None else min(max(now_s - last, 0.0), _MAX_DT_S)
        self._last_update_s = now_s
        if self._shutdown_requested:
            self._shutdown_requested = False
            self.shut_down = True
            self.link_silent = True
        if self._link_silent_request is not None:
            self.link_silent = self._link_silent_request or self.killed or self.shut_down
            self._link_silent_request = None
        self.estimate_error.step(dt)
        self._read_state(state, i)
        if self.killed or self.shut_down:
            self._motors_on = False
            self._out_kind = "off"
            self._pending.clear()
            return []
        self._step_estimator(now_s)
        self._step_battery(state, i, dt)
        self._step_gcs_link(now_s)
        self._step_land_detector(now_s)
        self._step_geofence()
        self._step_failsafe(now_s)
        self._step_navigation(now_s, dt)
        self._step_auto_disarm(now_s)
        self._refresh_status(now_s)
        out = self._pending
        self._pending = []
        if self.link_silent:
            return out
        build = self.telemetry.build
        for msg_id in self.streams.due(now_s):
            msg = build(msg_id, now_s)
            if msg is not None:
                out.append(msg)
        return out

    def _read_state(self, state: FleetState, i: int) -> None:
        st = self.status
        pos = state.pos_enu_m[i].tolist()
        vel = state.vel_enu_m_s[i].tolist()
        q = state.quat_wxyz[i].tolist()
        omega = state.omega_body_rad_s[i].tolist()
        truth = ned_from_enu(self.spawn_enu_m, (pos[0], pos[1], pos[2]))
        self._truth_ned_m = truth
        err = self.estimate_error.ned_m
        st.pos_ned_m = (truth[0] + err[0], truth[1] + err[1], truth[2] + err[2])
        st.vel_ned_m_s = swap_ned_enu((vel[0], vel[1], vel[2]))
        try:
            st.q_ned_frd = quat_ned_frd_from_enu_flu((q[0], q[1], q[2], q[3]))
        except ValueError:
            st.q_ned_frd = (1.0, 0.0, 0.0, 0.0)
        st.rates_frd_rad_s = frd_from_flu((omega[0], omega[1], omega[2]))
        st.euler_rad = euler_from_quat(st.q_ned_frd)
        self._on_ground = bool(state.on_ground[i])

    def _step_estimator(self, now_s: float) -> None:
        if not self.ekf_valid and now_s - self.status.boot_s >= self.ekf_warmup_s:
            self.ekf_valid = True
            self.status.ekf_valid = True
            if self.params["COM_HOME_EN"] >= 1:
                self._set_home_here()
            self.queue_text(M.MAV_SEVERITY_INFO, "Ready for takeoff!")

    def _step_battery(self, state: FleetState, i: int, dt: float) -> None:
        bat = self.battery
        bat.drain(state.rotor_thrust_n[i].tolist(), self._motors_on, dt)
        p = self.params
        level = bat.update_warning(p["BAT_LOW_THR"], p["BAT_CRIT_THR"], p["BAT_EMERGEN_THR"])
        if level == BatteryWarning.LOW:
            self.queue_text(M.MAV_SEVERITY_WARNING, "Low battery level! Return advised")
        elif level == BatteryWarning.CRITICAL:
            self.queue_text(M.MAV_SEVERITY_CRITICAL, "Critical battery level!")
        elif level == BatteryWarning.EMERGENCY:
            self.queue_text(M.MAV_SEVERITY_EMERGENCY, "Dangerously low battery level!")

    def _step_gcs_link(self, now_s: float) -> None:
        if self._gcs_last_s is None:
            return
        lost = now_s - self._gcs_last_s > self.params["COM_DL_LOSS_T"]
        if lost and not self._gcs_lost:
            self.queue_text(M.MAV_SEVERITY_CRITICAL, "Connection to ground station lost")
        elif not lost and self._gcs_lost:
            self.queue_text(M.MAV_SEVERITY_INFO, "Data link regained")
        self._gcs_lost = lost

    def _step_land_detector(self, now_s: float) -> None:
        if self.landed:
            if self._armed and self._motors_on and (not self._on_ground or self.taking_off()):
                if self._air_since_s is None:
                    self._air_since_s = now_s
                elif now_s - self._air_since_s >= TAKEOFF_DETECT_S:
                    self.landed = False
                    self._taken_off_since_arming = True
                    self._ground_since_s = None
                    self.queue_text(M.MAV_SEVERITY_INFO, "Takeoff detected")
            else:
                self._air_since_s = None
        elif self._on_ground and not self.taking_off():
            if self._ground_since_s is None:
                self._ground_since_s = now_s
            elif now_s - self._ground_since_s >= LAND_DETECT_S:
                self.landed = True
                self._landed_since_s = now_s
                self._air_since_s = None
                self.queue_text(M.MAV_SEVERITY_INFO, "Landing detected")
                if self._armed:
                    self._start_navigator()
        else:
            self._ground_since_s = None

    def _step_geofence(self) -> None:
        p = self.params
        breached = False
        if self._armed and self.home is not None:
            n, e, d = self.status.pos_ned_m
            hn, he, hd = self.home.pos_ned_m
            max_h, max_v = p["GF_MAX_HOR_DIST"], p["GF_MAX_VER_DIST"]
            breached = (max_h > 0.0 and math.hypot(n - hn, e - he) > max_h) or (
                max_v > 0.0 and hd - d > max_v
            )
        if breached and not self._geofence_breached and int(p["GF_ACTION"]) != 0:
            self.queue_text(M.MAV_SEVERITY_CRITICAL, "Geofence violated")
        self._geofence_breached = breached

    def _step_failsafe(self, now_s: float) -> None:
        c = Conditions(
            armed=self._armed,
            in_air=not self.landed,
            user_mode=self.user_mode,
            offboard_signal_lost=not self.offboard_signal_ok(now_s - OFFBOARD_LOSS_LATENCY_S),
            gcs_lost=self._gcs_lost,
            battery_warning=self.battery.warning,
            geofence_breached=self._geofence_breached,
            home_valid=self.home is not None,
        )
        action = self.failsafe.update(c, now_s)
        for severity, message in self.failsafe.notices:
            self.queue_text(severity, message)
        self.failsafe.notices.clear()
        if action == Action.DISARM and self._armed:
            self.disarm(now_s, forced=True, reason="failsafe")
        elif action == Action.TERMINATE and not self.terminated:
            self.terminate(now_s)
        self._apply_nav_state(now_s)

    def _step_navigation(self, now_s: float, dt: float) -> None:
        st = self.status
        st.trajectory = None
        st.attitude_target = None
        if not self._armed or self.terminated or self.motor_failed:
            self._motors_on = False
            self._out_kind = "off"
            return
        self._motors_on = True
        if self.nav_state == NavState.OFFBOARD and self.setpoint is not None:
            self._output_setpoint(self.setpoint)
            self._limit_takeoff(now_s, dt)
            return
        if self.nav_state in _NAVIGATOR_STATES:
            event = self.navigator.step(st.pos_ned_m, self.home_ned_m, self.landed, dt)
            if event == NavEvent.TAKEOFF_DONE:
                goal = self.navigator.goal
                self._set_user_mode(NavState.AUTO_LOITER)
                self._apply_nav_state(now_s)
                self.navigator.set_goal(goal)
            nav = self.navigator
            if nav.idle:
                self._output_idle()
            else:
                self._output_trajectory(nav.pos_ned_m, nav.vel_ned_m_s, (NAN, NAN, NAN),
                                        nav.yaw_ned_rad, NAN)
                self._limit_takeoff(now_s, dt)
            return
        self._output_idle()

    def _limit_takeoff(self, now_s: float, dt: float) -> None:
        """PX4's take-off from the ground (mc_pos_control TakeoffHandling): after arming the
        motors spool up for COM_SPOOLUP_TIME (no lift); once a climb is asked for, the upward
        speed limit ramps over MPC_TKO_RAMP_T from -g / MPC_Z_VEL_P_ACC (so the vehicle lifts
        off part-way through) to MPC_TKO_SPEED (measured on PX4 SIH in Takeoff and in Offboard
        alike: peak climb 1.5-1.8 m/s); afterwards the target is followed unlimited.
        Position/velocity targets only (attitude setpoints fly as sent)."""
        if not self._takeoff_ramp or self._out_kind != "trajectory":
            return
        p = self.params
        if now_s - self._arm_time_s < p["COM_SPOOLUP_TIME"]:
            self._output_idle()
            return
        x, y, want_up = self._out_pos_enu
        vx, vy, vz = self._out_vel_enu
        up_now = self.spawn_enu_m[2] - self._truth_ned_m[2]
        if math.isnan(self._takeoff_up_m):
            self._takeoff_up_m = up_now
        if math.isnan(self._rampup_start_s):
            climb = (want_up > self._takeoff_up_m + 0.1 if not math.isnan(want_up)
                     else not math.isnan(vz) and vz > 0.0)
            if not climb:
                return
            self._rampup_start_s = now_s
        ramp_s = p["MPC_TKO_RAMP_T"]
        tau = (now_s - self._rampup_start_s) / ramp_s if ramp_s > 0.0 else 1.0
        if tau >= 1.0:
            self._takeoff_ramp = False
            return
        v_end = p["MPC_TKO_SPEED"]
        v_init = -9.80665 / max(p["MPC_Z_VEL_P_ACC"], 0.01)
        limit = max(0.0, v_init + (v_end - v_init) * tau)
        if math.isnan(want_up):  # velocity (or acceleration) along z: cap the climb rate
            if not math.isnan(vz):
                self._out_vel_enu = (vx, vy, min(vz, limit))
            return
        carrot = self._takeoff_up_m
        if want_up > carrot:
            carrot = min(want_up, carrot + limit * dt)
            self._out_vel_enu = (vx, vy, limit if carrot < want_up else 0.0)
        else:
            carrot = want_up
        self._takeoff_up_m = carrot
        self._out_pos_enu = (x, y, carrot)
        if self.nav_state in _NAVIGATOR_STATES:
            # the navigator's own carrot waits for the ramp (no jump when the ramp ends)
            nav = self.navigator.carrot
            nav.pos[2] = self.spawn_enu_m[2] - carrot + self.estimate_error.slow_ned_m[2]
            nav.vel[2] = -self._out_vel_enu[2]

    def taking_off(self) -> bool:
        """PX4's land detector: not landed once the take-off ramp has begun."""
        return self._takeoff_ramp and not math.isnan(self._rampup_start_s)

    def _output_idle(self) -> None:
        self._out_kind = "idle"
        self._out_quat = quat_from_yaw(yaw_enu_from_ned(self.status.euler_rad[2]))
        self._out_thrust = 0.0

    def _output_trajectory(self, pos: Vec3, vel: Vec3, acc: Vec3, yaw: float,
                           yaw_rate: float) -> None:
        self._out_kind = "trajectory"
        # PX4 controls its estimate to the target: the body goes to target - estimate error
        # (its slow part; the fast part is beyond the position loop's bandwidth)
        err = self.estimate_error.slow_ned_m
        self._out_pos_enu = enu_from_ned(self.spawn_enu_m,
                                         (pos[0] - err[0], pos[1] - err[1], pos[2] - err[2]))
        self._out_vel_enu = swap_ned_enu(vel)
        self._out_acc_enu = swap_ned_enu(acc)
        self._out_yaw_enu = NAN if math.isnan(yaw) else yaw_enu_from_ned(yaw)
        self._out_yaw_rate = NAN if math.isnan(yaw_rate) else -yaw_rate
        self.status.trajectory = TrajectoryEcho(pos, vel, acc, yaw, yaw_rate)

    def _output_setpoint(self, sp: OffboardSetpoint) -> None:
        if sp.is_attitude:
            self._out_kind = "attitude"
            if not math.isnan(sp.q_ned_frd[0]):
                self._out_quat = quat_enu_flu_from_ned_frd(sp.q_ned_frd)
                self._out_rates = (NAN, NAN, NAN)
                echo_q = sp.q_ned_frd
                echo_rates: Vec3 = (0.0, 0.0, 0.0)
            else:
                self._out_quat = (NAN, NAN, NAN, NAN)
                self._out_rates = frd_from_flu(sp.rates_frd_rad_s)
                echo_q = self.status.q_ned_frd
                echo_rates = sp.rates_frd_rad_s
            self._out_thrust = sp.thrust_norm
            self.status.attitude_target = AttitudeEcho(echo_q, echo_rates, sp.thrust_norm,
                                                       sp.type_mask)
            return
        yaw, yaw_rate = sp.yaw_ned_rad, sp.yaw_rate_rad_s
        if math.isnan(yaw) and math.isnan(yaw_rate):
            yaw = self.hold_yaw_ned_rad
        elif not math.isnan(yaw):
            self.hold_yaw_ned_rad = yaw
        else:
            self.hold_yaw_ned_rad = self.status.euler_rad[2]
        self._output_trajectory(sp.pos_ned_m, sp.vel_ned_m_s, sp.acc_ned_m_s2, yaw, yaw_rate)

    def _step_auto_disarm(self, now_s: float) -> None:
        if not self._armed or not self.landed:
            return
        if self._taken_off_since_arming:
            delay, start, reason = self.params["COM_DISARM_LAND"], self._landed_since_s, "landing"
        else:
            delay, start = self.params["COM_DISARM_PRFLT"], self._arm_time_s
            reason = "auto preflight disarming"
        if delay > 0.0 and now_s - start >= delay:
            self.disarm(now_s, forced=True, reason=reason)
            self._motors_on = False
            self._out_kind = "off"

    def _refresh_status(self, now_s: float) -> None:
        st = self.status
        st.armed = self._armed
        st.nav_state = self.nav_state
        if self.terminated:
            st.system_status = M.MAV_STATE_FLIGHT_TERMINATION
        elif self._armed:
            st.system_status = (M.MAV_STATE_CRITICAL if self.failsafe.in_failsafe
                                else M.MAV_STATE_ACTIVE)
        else:
            st.system_status = M.MAV_STATE_STANDBY
        if self.landed:
            st.landed_state = M.MAV_LANDED_STATE_ON_GROUND
        elif self.nav_state == NavState.AUTO_TAKEOFF:
            st.landed_state = M.MAV_LANDED_STATE_TAKEOFF
        elif self.nav_state in (NavState.AUTO_LAND, NavState.DESCEND) or (
            self.nav_state == NavState.AUTO_RTL and self.navigator.rtl_phase.value == "land"
        ):
            st.landed_state = M.MAV_LANDED_STATE_LANDING
        else:
            st.landed_state = M.MAV_LANDED_STATE_IN_AIR
        st.armable = self._arming_denied_reason(now_s) is None and not self._armed

    # -- messages out: the flight-controller target ----------------------------------------------
    def write_target(self, target: ControlTarget, i: int) -> None:
        """Write row i of the fleet ``ControlTarget`` (world ENU / FLU); every field is set."""
        target.motors_on[i] = self._motors_on
        target.use_sliding_mode[i] = self.use_sliding_mode
        kind = self._out_kind
        if kind == "trajectory":
            target.pos_enu_m[i] = self._out_pos_enu
            target.vel_enu_m_s[i] = self._out_vel_enu
            target.acc_enu_m_s2[i] = self._out_acc_enu
            target.yaw_enu_rad[i] = self._out_yaw_enu
            target.yaw_rate_rad_s[i] = self._out_yaw_rate
            target.attitude_quat_wxyz[i] = _NAN4
            target.body_rate_rad_s[i] = _NAN3
            target.thrust_norm[i] = NAN
        elif kind in ("idle", "attitude"):
            target.pos_enu_m[i] = _NAN3
            target.vel_enu_m_s[i] = _NAN3
            target.acc_enu_m_s2[i] = _NAN3
            target.yaw_enu_rad[i] = NAN
            target.yaw_rate_rad_s[i] = NAN
            target.attitude_quat_wxyz[i] = self._out_quat
            target.body_rate_rad_s[i] = self._out_rates if kind == "attitude" else _NAN3
            target.thrust_norm[i] = self._out_thrust
        else:
            target.clear(i)
