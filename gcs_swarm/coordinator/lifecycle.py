"""One vehicle's lifecycle through a mission (pure logic over a `Fleet` and explicit ``now_s``).

Each vehicle chosen at CONNECT gets a `VehicleLifecycle`: an explicit `VehicleState` and one
small method per transition; the lifecycle owns that vehicle's commands (parameter reads and
writes, arm, take-off, the mode switch, land/hold on a drop, the end action) and decides
about that vehicle alone. When the fleet moves on, when a quorum is lost and what the run's
exit code is, is the mission policy's (`gcs_swarm.coordinator.policy`): it calls these
methods phase by phase and reads their answers.

Every number that differs between autopilots (mode numbers, failsafe parameters, the hover
thrust parameter, the heading held) comes from the vehicle's `AutopilotStrategy`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable

import numpy as np

from gcs_swarm.mission.domain import EndAction, Origin
from gcs_swarm.vehicles.autopilots.base import FlightMode, ModeCommand
from gcs_swarm.vehicles.commands import Command, CommandResult
from gcs_swarm.vehicles.fleet import Fleet
from gcs_swarm.vehicles.params import ParamRead
from gcs_swarm.vehicles.proxy import LANDED_ON_GROUND, VehicleProxy

from .phases import Level, PhaseConfig

#: modes a pilot selects: leaving the setpoint mode for one of these is a take-over (the
#: coordinator stops streaming to that vehicle; it never takes it back)
PILOT_MODES = frozenset(
    {FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.ACRO,
     FlightMode.STABILIZED}
)
#: a drop reason that lets the vehicle be switched back to its setpoint mode when it is heard
#: again (the others wait for it to come back on its own)
LINK_LOST = "heartbeat lost"

#: a disarm accepted but not shown by the vehicle's 1 Hz HEARTBEAT this long after is resent, s
DISARM_CONFIRM_S = 2.5

LogFn = Callable[[float, Level, str], None]


def _unanswered(cmd: Command) -> bool:
    """The command got no ACK after all its retries: lost on the way, or its ACK was."""
    return cmd.result is CommandResult.TIMEOUT


class VehicleState(enum.Enum):
    """Where one vehicle is in the mission."""

    CONNECT = "connect"  #: chosen at connect, nothing sent yet
    PREFLIGHT = "preflight"  #: preflight parameters read (and set), checks to come
    ARM = "arm"  #: arm command sent
    TAKEOFF = "takeoff"  #: take-off planned, commanded, climbing or at altitude
    STREAM = "stream"  #: setpoints stream (hold in place) before the mode switch
    OFFBOARD = "offboard"  #: switch to the setpoint mode sent, not shown yet
    MEMBER = "member"  #: in its setpoint mode: flown by the control law
    DROPPED = "dropped"  #: out of the mission (``dropped`` says why); may come back
    RETURNED = "returned"  #: handed to the autopilot's end action (land, rtl or hold)
    LANDED = "landed"  #: disarmed at the end


class VehicleLifecycle:
    """One vehicle's state and commands (see module docstring).

    ``log(now_s, level, text)`` is the mission's event log. ``read_hover_thrust``: read the
    strategy's hover thrust parameter at preflight (the attitude form normalises its thrust
    with it).
    """

    def __init__(self, sys_id: int, fleet: Fleet, config: PhaseConfig, log: LogFn, *,
                 read_hover_thrust: bool = False) -> None:
        self.sys_id = sys_id
        self.fleet = fleet
        self.config = config
        self._log = log
        self._proxy: VehicleProxy | None = fleet.vehicles.get(sys_id)
        self._read_hover_thrust = read_hover_thrust
        self.state = VehicleState.CONNECT
        #: why the vehicle left the mission (None while it takes part); kept after the end
        self.dropped: str | None = None
        #: it was in its setpoint mode once (only such a vehicle is re-integrated)
        self.was_member = False
        #: the control could not command it (e.g. a non-finite setpoint): landed, never
        #: re-integrated
        self.faulted = False
        self.released = False  # the operator took it out of the task (landed or returned)
        self.params: dict[str, ParamRead] = {}
        self.hover_read: ParamRead | None = None
        self._hover_thrust_norm: float | None = None
        self.arm_cmd: Command | None = None
        self.takeoff_cmd: Command | None = None
        self.takeoff_z_m = math.nan
        self.takeoff_at_s = 0.0
        self.at_altitude = False
        self.mode_cmd: Command | None = None
        self.mode_tries = 0
        self.end_cmd: Command | None = None
        #: the last health verdict (`_unfit`) and the vehicle's status_seq it read
        self._health: str | None = None
        self._health_seq = -1

    # ---- queries -----------------------------------------------------------------------

    @property
    def vehicle(self) -> VehicleProxy:
        """The vehicle's telemetry proxy (the fleet makes one per system id, once)."""
        proxy = self._proxy
        if proxy is None:
            proxy = self._proxy = self.fleet.vehicles[self.sys_id]
        return proxy

    @property
    def active(self) -> bool:
        """The vehicle takes part in the mission (not dropped)."""
        return self.dropped is None

    @property
    def params_done(self) -> bool:
        """Every preflight parameter answered or given up."""
        return all(r.done for r in self.params.values())

    @property
    def position_known(self) -> bool:
        """Home and a mission-frame position are known (preflight waits for them)."""
        v = self.vehicle
        return v.home_lat_lon_alt is not None and v.pos_enu_m is not None

    @property
    def streams(self) -> bool:
        """From OFFBOARD to RUN: the vehicle gets setpoints (the control output as a member, a
        hold-in-place otherwise). A dropped vehicle still airborne and heard keeps them, so
        that it can return to its setpoint mode (re-integration), unless a pilot took it or
        the control faulted on it."""
        if self.dropped is None:
            return True
        if self.faulted or self.released or self.dropped.startswith("pilot"):
            return False
        v = self.vehicle
        return v.armed and v.connected and v.landed_state != LANDED_ON_GROUND

    @property
    def streams_at_end(self) -> bool:
        """During END: setpoints continue until the end action is acknowledged."""
        return self.end_cmd is None or not self.end_cmd.done

    @property
    def hover_thrust_norm(self) -> float | None:
        """The vehicle's own hover thrust fraction (0..1), fixed when streaming starts; None
        until then, or when unknown (the thrust model's default applies)."""
        return self._hover_thrust_norm

    # ---- PREFLIGHT ---------------------------------------------------------------------

    def start_preflight(self, now_s: float) -> None:
        """Read (and set) the strategy's preflight parameters; the hover thrust too if
        asked (not waited for: it matters only once setpoints stream)."""
        self.state = VehicleState.PREFLIGHT
        strategy = self.vehicle.strategy
        for p in strategy.preflight_params(hold_on_link_loss=self.config.hold_on_link_loss):
            if p.value is not None:
                req = self.fleet.write_param(self.sys_id, p.name, p.value, p.param_type, now_s)
            else:
                req = self.fleet.read_param(self.sys_id, p.name, now_s)
            self.params[p.name] = req
        name = strategy.hover_thrust_param
        if self._read_hover_thrust and name is not None:
            self.hover_read = self.fleet.read_param(self.sys_id, name, now_s)

    def finish_preflight(self, now_s: float) -> bool:
        """Report the parameters and check the vehicle can fly; drop it if not. True if it
        is still in the mission."""
        v = self.vehicle
        shown = ", ".join(
            f"{name}={r.value:g}" if r.value is not None else f"{name}=unknown (no answer)"
            for name, r in self.params.items()
        )
        self._log(now_s, "info", f"vehicle {self.sys_id} ({v.strategy.name}): {shown}")
        problems = self.preflight_problems(now_s)
        if problems:
            self.drop(now_s, "preflight: " + ", ".join(problems))
        return self.active

    def preflight_problems(self, now_s: float) -> list[str]:
        """Why the vehicle cannot start the mission (empty: it can)."""
        cfg, v = self.config, self.vehicle
        problems = []
        if not v.strategy.supported:
            problems.append(f"autopilot {v.strategy.name}")
        if v.pos_enu_m is None:
            problems.append("no position")
        if v.home_lat_lon_alt is None:
            problems.append("home not set")
        if v.sys_status_seen and not v.gps_ok:
            problems.append("GPS not healthy")
        if v.sys_status_seen and not v.armable:
            problems.append("pre-arm checks failing")
        pct = v.battery.remaining_pct
        if pct is not None and pct < cfg.min_battery_pct:
            problems.append(f"battery {pct:.0f} % < {cfg.min_battery_pct:.0f} %")
        if v.is_lost(now_s, cfg.link_timeout_s):
            problems.append("link lost")
        return problems

    # ---- ARM ---------------------------------------------------------------------------

    def arm(self, now_s: float) -> None:
        """Send the arm command."""
        self.state = VehicleState.ARM
        self.arm_cmd = self._command(self.vehicle.strategy.arm(True), "arm", now_s)

    def step_arm(self, now_s: float) -> bool:
        """True while the vehicle is still to arm; a refused arm drops it."""
        cmd = self.arm_cmd
        if not self.active or cmd is None:
            return False
        if _unanswered(cmd) and not self.vehicle.armed:
            # no ACK after every retry (a lossy link): send it again until the fleet's arm
            # time is up (`arm_timed_out`); only the vehicle's own refusal drops it
            self.arm_cmd = self._command(self.vehicle.strategy.arm(True), "arm", now_s)
            return True
        if cmd.failed and not _unanswered(cmd):
            self.drop(now_s, f"refused to arm ({cmd.result_name})")
            return False
        return not self.vehicle.armed

    def arm_timed_out(self, now_s: float) -> None:
        """The fleet's arm time is up: drop the vehicle if it is not armed."""
        if self.active and not self.vehicle.armed:
            self.drop(now_s, "not armed in time")

    # ---- TAKEOFF -----------------------------------------------------------------------

    def plan_takeoff(self, now_s: float, z_m: float, at_s: float) -> None:
        """Take off to mission-frame height ``z_m`` at mission time ``at_s`` (the policy's
        staggering)."""
        self.state = VehicleState.TAKEOFF
        self.takeoff_z_m, self.takeoff_at_s = z_m, at_s
        self._log(now_s, "info", f"vehicle {self.sys_id}: take off to z = {z_m:.1f} m"
                  + (f" at +{at_s - now_s:.0f} s" if at_s > now_s else ""))

    def step_takeoff(self, now_s: float, origin: Origin | None) -> bool:
        """Command the take-off when its time has come, watch the climb. True while the
        vehicle is on its way up; a refused take-off, a disarm or a failsafe drops it."""
        v = self.vehicle
        if self.takeoff_cmd is None:
            if now_s >= self.takeoff_at_s and origin is not None:
                start = v.pos_enu_m if v.pos_enu_m is not None else np.zeros(3)
                above_home = self.takeoff_z_m - float(start[2])
                spec = v.strategy.takeoff(origin.alt_m + self.takeoff_z_m, above_home)
                self.takeoff_cmd = self._command(spec, "takeoff", now_s)
            return True
        cmd = self.takeoff_cmd
        if _unanswered(cmd):  # as for arm: again, until the fleet's take-off time is up
            self.takeoff_cmd = None
            return self.step_takeoff(now_s, origin)
        if cmd.failed:
            self.drop(now_s, f"take-off refused ({cmd.result_name})", land=True)
            return False
        pos = v.pos_enu_m
        if pos is not None and pos[2] >= self.takeoff_z_m - self.config.takeoff_tolerance_m:
            if not self.at_altitude:
                self.at_altitude = True
                self._log(now_s, "info", f"vehicle {self.sys_id} at take-off altitude")
            return False
        if not v.armed or v.failsafe:
            self.drop(now_s, "disarmed or failsafe during take-off")
            return False
        return True

    def takeoff_timed_out(self, now_s: float) -> None:
        """The fleet's take-off time is up: land the vehicle if it never got there."""
        if self.active and not self.at_altitude:
            self.drop(now_s, "did not reach take-off altitude in time", land=True)

    # ---- STREAM, OFFBOARD --------------------------------------------------------------

    def start_stream(self, now_s: float) -> None:
        """Setpoints start streaming to the vehicle (before its mode switch: PX4's order);
        its hover thrust is fixed now."""
        if not self.active:
            return
        self.state = VehicleState.STREAM
        read = self.hover_read
        if read is None:
            return
        strategy = self.vehicle.strategy
        value = None if read.value is None else strategy.hover_thrust_norm(read.value)
        self._hover_thrust_norm = value
        if value is not None:
            self._log(now_s, "info", f"vehicle {self.sys_id}: hover thrust {value:.3f} "
                      f"({read.name})")
        elif read.value is None:  # the built-in simulator has none: its X500 is the default
            self._log(now_s, "info", f"vehicle {self.sys_id}: {read.name} no answer: thrust "
                      "normalised with the default hover thrust")
        else:
            self._log(now_s, "warning", f"vehicle {self.sys_id}: {read.name} {read.value:g} "
                      "out of range: thrust normalised with the default hover thrust")

    def step_offboard(self, now_s: float) -> bool:
        """Switch to the setpoint mode (resent when refused, or accepted and not shown for
        ``offboard_recheck_s``). True while waiting; ``offboard_tries`` failures drop it
        (held)."""
        v = self.vehicle
        if v.in_setpoint_mode:
            self.state = VehicleState.MEMBER
            self.was_member = True
            return False
        if self._switch_due(now_s):
            if self.mode_tries >= self.config.offboard_tries:
                self.drop(now_s, f"would not switch to {v.strategy.setpoint_mode.value}",
                          hold=True)
                return False
            if self.mode_cmd is None or not _unanswered(self.mode_cmd):
                self.mode_tries += 1  # a refusal, or no mode change shown: counted; lost
                # commands are not (the fleet's mode-switch time bounds those)
            self._switch_to_setpoint_mode(now_s)
            self.state = VehicleState.OFFBOARD
        return True

    def offboard_timed_out(self, now_s: float) -> None:
        """The fleet's mode-switch time is up: hold the vehicle if it never switched."""
        if self.active and not self.was_member:
            self.drop(now_s, "not in offboard in time", hold=True)

    # ---- MEMBER, DROPPED (JOIN and RUN) ------------------------------------------------

    def watch_health(self, now_s: float) -> str | None:
        """Drop a member that cannot fly the task any more (returns why), re-integrate a
        dropped vehicle that is fit again, and switch a vehicle whose link came back to its
        setpoint mode."""
        v = self._proxy or self.vehicle
        # `_unfit`, re-evaluated only when a health message arrived (the link age is the one
        # input that changes with time alone): every tick reads every vehicle
        if v.is_lost(now_s, self.config.link_timeout_s):
            self._health_seq = -1
            reason: str | None = LINK_LOST
        else:
            if v.status_seq != self._health_seq:
                self._health_seq = v.status_seq
                self._health = self._unfit(now_s)
            reason = self._health
        if self.dropped is None:  # a member: the every-tick path
            if reason is not None:
                self.drop(now_s, reason)
            return reason
        if reason is None and self.was_member and not (self.faulted or self.released):
            self.dropped = None
            self.state = VehicleState.MEMBER
            self._log(now_s, "info", f"vehicle {self.sys_id} is back: re-integrated")
        elif (self.dropped == LINK_LOST
              and not v.is_lost(now_s, self.config.link_timeout_s) and v.armed
              and not v.failsafe and v.mode not in PILOT_MODES and v.in_air
              and self._switch_due(now_s)):
            self._switch_to_setpoint_mode(now_s)
        return None

    def _switch_due(self, now_s: float) -> bool:
        """The switch to the setpoint mode is to be (re)sent: never sent, refused, or
        accepted ``offboard_recheck_s`` ago without the mode showing. (The HEARTBEAT that
        shows an accepted switch comes up to 1 s after the ACK: resending on every tick
        until then would flood the vehicle with commands.)"""
        cmd = self.mode_cmd
        return cmd is None or cmd.failed or (
            cmd.done and now_s - (cmd.finished_s or now_s) > self.config.offboard_recheck_s)

    def _unfit(self, now_s: float) -> str | None:
        cfg, v = self.config, self.vehicle
        if v.is_lost(now_s, cfg.link_timeout_s):
            return LINK_LOST
        if v.failsafe:
            return "failsafe"
        if not v.armed or v.landed_state == LANDED_ON_GROUND:
            return "landed"
        pct = v.battery.remaining_pct
        if pct is not None and pct <= cfg.critical_battery_pct:
            return f"critical battery ({pct:.0f} %)"
        if not v.in_setpoint_mode:
            return ("pilot took over" if v.mode in PILOT_MODES
                    else f"left {v.strategy.setpoint_mode.value} ({v.mode.value})")
        return None

    # ---- END ---------------------------------------------------------------------------

    def reset_end(self) -> None:
        """Forget an end action in progress (an abort starts it afresh)."""
        self.end_cmd = None

    def step_end(self, now_s: float, action: EndAction, *, stopping: bool = False) -> bool:
        """Run the mission's end action (``land``, ``rtl`` or ``hold``; a disarm for a
        vehicle on the ground), retried when refused. True while it is in progress (a land
        or return lasts until touchdown and auto-disarm). ``stopping``: the mission was
        stopped or aborted, so a vehicle whose arming may still be under way is disarmed
        too (it may have armed since its last heartbeat)."""
        v = self.vehicle
        if v.is_lost(now_s, self.config.link_timeout_s) or not v.strategy.supported:
            return False
        cmd = self.end_cmd
        if cmd is None:
            arming = (stopping and self.arm_cmd is not None and self.takeoff_cmd is None
                      and not v.in_air)
            if not v.armed and not arming:
                self.state = VehicleState.LANDED
                return False
            strategy = v.strategy
            if not v.armed or (not v.in_air and v.landed_state == LANDED_ON_GROUND):
                spec, label = strategy.arm(False), "disarm"
            elif action == "land":
                spec, label = strategy.land(), "land"
            elif action == "rtl":
                spec, label = strategy.return_to_launch(), "rtl"
            else:
                spec, label = strategy.set_mode(FlightMode.HOLD, armed=True), "hold"
            self.end_cmd = self._command(spec, label, now_s)
            self.state = VehicleState.RETURNED
            return True
        if not cmd.done:
            return True
        if cmd.failed:
            self._log(now_s, "warning", f"vehicle {self.sys_id}: {cmd.label} "
                      f"{cmd.result_name}; retrying")
            self.end_cmd = None
            return True
        if not v.armed:
            self.state = VehicleState.LANDED
            return False
        if cmd.label == "disarm":
            # accepted, not yet shown by a HEARTBEAT: wait for it; a vehicle that got into
            # the air meanwhile (stopped in take-off) is landed instead, and a disarm the
            # HEARTBEAT never confirms is sent again
            if v.in_air or now_s - (cmd.finished_s or now_s) > DISARM_CONFIRM_S:
                self.end_cmd = None
            return True
        return cmd.label in ("land", "rtl")  # wait for touchdown and auto-disarm

    # ---- any state ---------------------------------------------------------------------

    def fault(self, now_s: float, reason: str) -> None:
        """The control cannot command this vehicle (e.g. its setpoint was not finite): out of
        the mission for good, and landed."""
        if self.faulted:
            return
        self.faulted = True
        if self.active:
            self.drop(now_s, f"control fault: {reason}", land=True)
        elif self.vehicle.armed:
            self._command(self.vehicle.strategy.land(), "land", now_s)

    def release(self, now_s: float, action: EndAction) -> None:
        """The operator takes this member out of the task: landed (``land``), sent home
        (``rtl``) or held (``hold``); never re-integrated."""
        self.released = True
        label = {"land": "landed", "rtl": "sent home", "hold": "held"}[action]
        self.drop(now_s, f"{label} by the operator")
        v = self.vehicle
        if v.armed:
            strategy = v.strategy
            spec = {"land": strategy.land, "rtl": strategy.return_to_launch,
                    "hold": lambda: strategy.set_mode(FlightMode.HOLD, armed=True)}[action]()
            self._command(spec, action, now_s)

    def drop(self, now_s: float, reason: str, *, land: bool = False,
             hold: bool = False) -> None:
        """Take the vehicle out of the mission (logged); ``land`` / ``hold``: command that
        if it is armed."""
        self.dropped = reason
        self.state = VehicleState.DROPPED
        self._log(now_s, "warning", f"vehicle {self.sys_id} dropped: {reason}")
        v = self.vehicle
        if land and v.armed:
            self._command(v.strategy.land(), "land", now_s)
        elif hold and v.armed:
            self._command(v.strategy.set_mode(FlightMode.HOLD, armed=True), "hold", now_s)

    def _switch_to_setpoint_mode(self, now_s: float) -> None:
        strategy = self.vehicle.strategy
        spec = strategy.set_mode(strategy.setpoint_mode, armed=True)
        self.mode_cmd = self._command(spec, "offboard", now_s)

    def _command(self, spec: ModeCommand, label: str, now_s: float) -> Command:
        return self.fleet.command(self.sys_id, spec, label, now_s)
