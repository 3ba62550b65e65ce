"""The mission phase machine (pure logic over a `Fleet` and an explicit ``now_s``).

CONNECT (all vehicles or a quorum, with a timeout) -> PREFLIGHT (position, home, battery,
GPS/pre-arm health, the offboard-loss parameters read and reported) -> ARM -> TAKEOFF (to the
mission altitude, staggered vertically or in time between vehicles that start close together)
-> OFFBOARD (setpoints stream first, then the mode switch: PX4's order) -> JOIN (the control
law over F(0) until the vehicles are near their centroids) -> RUN (the task clock runs) ->
END (the mission's end action: land, rtl or hold) -> DONE, or ABORTED.

Each transition and each drop/re-integration is an `Event` in ``events`` (the app shows and
logs them). Commands go out through the fleet's outbox; the app streams setpoints to
``stream_ids()`` and puts ``partition_ids()`` into the control tick.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED
from gcs_swarm.mission.domain import Mission, Origin, SurveyTask
from gcs_swarm.survey.schedule import SURVEY_SETTLE_S, survey_schedule
from gcs_swarm.vehicles.autopilots.base import FlightMode
from gcs_swarm.vehicles.commands import Command
from gcs_swarm.vehicles.fleet import Fleet
from gcs_swarm.vehicles.params import ParamRead
from gcs_swarm.vehicles.proxy import LANDED_ON_GROUND, VehicleProxy

MAV_PARAM_TYPE_INT32 = 6
#: a disarm accepted but not shown by the vehicle's 1 Hz HEARTBEAT this long after is resent
DISARM_CONFIRM_S = 2.5
PILOT_MODES = frozenset(
    {FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.POSCTL, FlightMode.ACRO,
     FlightMode.STABILIZED}
)


class Phase(enum.Enum):
    """Mission phases, in order."""

    CONNECT = "connect"
    PREFLIGHT = "preflight"
    ARM = "arm"
    TAKEOFF = "takeoff"
    OFFBOARD = "offboard"
    JOIN = "join"
    RUN = "run"
    END = "end"
    DONE = "done"
    ABORTED = "aborted"


@dataclass(frozen=True)
class PhaseConfig:
    """Timeouts (s), thresholds and take-off staggering of the phase machine."""

    connect_timeout_s: float = 30.0
    quorum: int | None = None  # None: every vehicle of the mission
    preflight_timeout_s: float = 10.0
    min_battery_pct: float = 30.0
    critical_battery_pct: float = 10.0
    arm_timeout_s: float = 5.0
    takeoff_timeout_s: float = 60.0
    takeoff_tolerance_m: float = 0.3
    min_takeoff_alt_m: float = 2.0
    stagger: Literal["vertical", "temporal"] = "vertical"
    stagger_radius_m: float = 3.0
    stagger_dz_m: float = 1.0
    stagger_dt_s: float = 4.0
    stream_lead_s: float = 0.5  # > 2 Hz stream well before OFFBOARD (PX4 docs)
    offboard_timeout_s: float = 5.0
    join_tolerance_m: float = 0.5
    join_timeout_s: float = 60.0
    link_timeout_s: float = 3.0
    #: PX4 COM_OBL_RC_ACT written at preflight so that a coordinator that dies leaves every
    #: vehicle hovering where it is (5 = Hold; PX4's default falls back to RTL without RC,
    #: which climbs and flies home). None: leave the vehicle's setting alone.
    offboard_loss_action: int | None = 5
    end_timeout_s: float = 120.0
    #: a survey's RUN ends this long (task s) after F(t) has stopped at its path's end, so
    #: that the vehicles, which lag F a little, see the last lane's end
    survey_settle_s: float = SURVEY_SETTLE_S


@dataclass(frozen=True)
class Event:
    """One line of the mission log: mission-clock time, phase, level and text."""

    t_s: float
    phase: Phase
    level: Literal["info", "warning", "error"]
    text: str


@dataclass
class VehiclePlan:
    """Per-vehicle bookkeeping of the phases."""

    sys_id: int
    active: bool = True
    dropped: str | None = None
    params: dict[str, ParamRead] = field(default_factory=dict)
    arm_cmd: Command | None = None
    takeoff_cmd: Command | None = None
    takeoff_z_m: float = math.nan
    takeoff_at_s: float = 0.0
    takeoff_done: bool = False
    mode_cmd: Command | None = None
    mode_tries: int = 0
    end_cmd: Command | None = None
    entered_setpoint_mode: bool = False
    #: the control could not command it (e.g. a non-finite setpoint): landed, never
    #: re-integrated
    faulted: bool = False
    #: the last health verdict (`MissionPhases._unfit`) and the vehicle's status_seq it read
    health: str | None = None
    health_seq: int = -1


class MissionPhases:
    """Drives a fleet through a mission; call ``step(now_s)`` every tick."""

    def __init__(self, mission: Mission, fleet: Fleet, config: PhaseConfig | None = None,
                 *, start_s: float = 0.0, region0_m: ArrayLike | None = None,
                 task_end_s: Callable[[], float | None] | None = None) -> None:
        """``region0_m``: F(0)'s vertices (mission frame, m; the take-off altitude follows
        them), by default from the task (a survey is then planned once more).
        ``task_end_s``: when F(t) stops for good, task time (None: not known yet, e.g. while
        a survey is re-planned). A survey's RUN ends then (see `_step_run`)."""
        self.mission = mission
        self._region0_m = None if region0_m is None else np.asarray(region0_m, dtype=float)
        self.fleet = fleet
        self.config = config or PhaseConfig()
        self.phase = Phase.CONNECT
        self.phase_since_s = start_s
        self.events: list[Event] = []
        self.plans: dict[int, VehiclePlan] = {}
        self.lost_ids: list[int] = []
        self.run_start_s: float | None = None
        self.exit_code: int | None = None
        self.completed = False
        self._aborting = False
        self._cvt_error_m = math.inf
        self._last_s = start_s
        self._task_end_s = task_end_s
        self._planned_end_s: float | None = None  # F(t)'s end when RUN started
        #: when RUN gives up, task time: the mission's duration, moved later by as much as
        #: re-plans moved F(t)'s end
        self.deadline_s = mission.duration_s
        n = mission.vehicles.count
        self.quorum = n if self.config.quorum is None else min(self.config.quorum, n)
        self._log(start_s, "info", f"waiting for {n} vehicles (quorum {self.quorum})")

    # ---- public queries ----------------------------------------------------------------

    @property
    def finished(self) -> bool:
        """DONE or ABORTED."""
        return self.phase in (Phase.DONE, Phase.ABORTED)

    def active_ids(self) -> list[int]:
        """Vehicles still part of the mission."""
        return sorted(i for i, p in self.plans.items() if p.active)

    def partition_ids(self) -> list[int]:
        """Vehicles that take part in the partition this tick (JOIN and RUN)."""
        if self.phase not in (Phase.JOIN, Phase.RUN):
            return []
        return [i for i in self.active_ids() if self.fleet.vehicles[i].pos_enu_m is not None]

    def stream_ids(self) -> list[int]:
        """Vehicles that must receive setpoints now (partition members get the control
        output; the others get a hold-in-place setpoint that keeps the signal alive)."""
        if self.phase not in (Phase.OFFBOARD, Phase.JOIN, Phase.RUN):
            if self.phase is not Phase.END:
                return []
            return [p.sys_id for p in self.plans.values()
                    if p.end_cmd is None or not p.end_cmd.done]
        ids = self.active_ids()
        for plan in self.plans.values():
            if (plan.active or plan.faulted or plan.dropped is None
                    or plan.dropped.startswith("pilot")):
                continue
            v = self.fleet.vehicles[plan.sys_id]
            if v.armed and v.connected and v.landed_state != LANDED_ON_GROUND:
                ids.append(plan.sys_id)  # lets it return to OFFBOARD (re-integration)
        return sorted(set(ids))

    @property
    def task_length_s(self) -> float:
        """How long the task is expected to take, task s: a survey's (re-)planned path plus
        the settle, at most the deadline; else the mission's duration."""
        if isinstance(self.mission.task, SurveyTask) and self._task_end_s is not None:
            end = self._task_end_s()
            if end is not None:
                done_at, deadline = survey_schedule(
                    self.mission.duration_s, self._planned_end_s or end, end,
                    self.config.survey_settle_s)
                return min(done_at, deadline)
        return self.deadline_s

    def task_time_s(self, now_s: float) -> float:
        """F(t)'s time: 0 until RUN starts, then seconds since."""
        return 0.0 if self.run_start_s is None else max(0.0, now_s - self.run_start_s)

    def note_cvt_error(self, cvt_error_m: float) -> None:
        """The control tick's mean |C_Vi - p_i| (decides when JOIN is over)."""
        self._cvt_error_m = cvt_error_m

    def note(self, text: str, level: Literal["info", "warning", "error"] = "info") -> None:
        """Log an event from outside the machine (the session, the app) at the last step's
        time."""
        self._log(self._last_s, level, text)

    # ---- stepping ----------------------------------------------------------------------

    def step(self, now_s: float) -> None:
        """Advance the phase machine to ``now_s`` (mission clock)."""
        self._last_s = now_s
        self.fleet.poll(now_s)
        if self.finished:
            return
        if self.fleet.duplicates:
            dup = ", ".join(str(i) for i in sorted(self.fleet.duplicates))
            self._abort(now_s, f"duplicate system id {dup}: heard from two links/addresses",
                        EXIT_BAD_INPUT)
            return
        handler = getattr(self, f"_step_{self.phase.value}")
        handler(now_s)

    def stop(self, now_s: float, reason: str) -> None:
        """Operator stop (Ctrl-C, SIGTERM): run the end action now, then ABORTED. Commands
        still pending (arm, take-off, mode) are cancelled first, so none is retried after
        the end action; a vehicle whose arming may still be under way is disarmed."""
        if self.finished or self._aborting:
            return
        self._log(now_s, "warning", f"stopping: {reason}")
        self._aborting = True
        self.exit_code = EXIT_NOT_COMPLETED
        if self.phase is Phase.END:
            return  # the end action is under way already: keep waiting for it
        self.fleet.commands.cancel_all(now_s)
        self._enter(now_s, Phase.END)

    def fault(self, now_s: float, sys_id: int, reason: str) -> None:
        """The control cannot command vehicle ``sys_id`` (e.g. its setpoint was not finite):
        drop it for good and land it; the others fly on."""
        plan = self.plans.get(sys_id)
        if plan is None or plan.faulted:
            return
        plan.faulted = True
        if sys_id not in self.lost_ids:
            self.lost_ids.append(sys_id)
        if plan.active:
            self._drop(now_s, plan, f"control fault: {reason}", land=True)
        elif self.fleet.vehicles[sys_id].armed:
            v = self.fleet.vehicles[sys_id]
            self.fleet.command(sys_id, v.strategy.land(), "land", now_s)

    def fail(self, now_s: float, reason: str) -> None:
        """A fault outside the machine's control (the caller has sent every vehicle its end
        command): log it and stop at once, ABORTED with exit status 1."""
        if not self.finished:
            self._abort(now_s, reason, EXIT_NOT_COMPLETED)

    # ---- phases ------------------------------------------------------------------------

    def _step_connect(self, now_s: float) -> None:
        fleet, n = self.fleet, self.mission.vehicles.count
        if fleet.mission_origin is None:
            self._origin_from_first_home(now_s)
        ready = [i for i in sorted(fleet.vehicles) if self._ready(fleet.vehicles[i], now_s)]
        timed_out = now_s - self.phase_since_s >= self.config.connect_timeout_s
        if len(ready) >= n or (timed_out and len(ready) >= self.quorum):
            chosen = ready[:n]
            for sid in chosen:
                self.plans[sid] = VehiclePlan(sid)
            missing = n - len(chosen)
            self._log(now_s, "warning" if missing else "info",
                      f"connected: vehicles {chosen}" + (f" ({missing} missing)" if missing
                                                         else ""))
            self._enter(now_s, Phase.PREFLIGHT)
            act = self.config.offboard_loss_action
            for sid in chosen:
                for name in fleet.vehicles[sid].strategy.offboard_loss_params:
                    if name == "COM_OBL_RC_ACT" and act is not None:
                        req = fleet.write_param(sid, name, act, MAV_PARAM_TYPE_INT32, now_s)
                    else:
                        req = fleet.read_param(sid, name, now_s)
                    self.plans[sid].params[name] = req
        elif timed_out:
            heard = sorted(fleet.vehicles)
            no_pos = [i for i in heard if fleet.vehicles[i].pos_enu_m is None]
            detail = f"heard {heard}" + (f", no position from {no_pos}" if no_pos else "")
            self._abort(now_s, f"only {len(ready)} of {n} vehicles ready within "
                        f"{self.config.connect_timeout_s:g} s (quorum {self.quorum}): {detail}",
                        EXIT_NOT_COMPLETED)

    def _origin_from_first_home(self, now_s: float) -> None:
        for sid in sorted(self.fleet.vehicles):
            home = self.fleet.vehicles[sid].home_lat_lon_alt
            if home is not None:
                origin = Origin(*home)
                self.fleet.set_mission_origin(origin)
                self._log(now_s, "info",
                          f"mission origin taken from vehicle {sid}'s home position "
                          f"({origin.lat_deg:.7f}, {origin.lon_deg:.7f}, {origin.alt_m:.2f} m)")
                return

    def _ready(self, v: VehicleProxy, now_s: float) -> bool:
        return not v.is_lost(now_s, self.config.link_timeout_s) and v.pos_enu_m is not None

    def _step_preflight(self, now_s: float) -> None:
        plans = [p for p in self.plans.values() if p.active]
        params_done = all(r.done for p in plans for r in p.params.values())
        # home and position arrive on slow streams (or a lossy link): waited for, as the
        # parameter reads are, until the preflight timeout
        known = all(self.fleet.vehicles[p.sys_id].home_lat_lon_alt is not None
                    and self.fleet.vehicles[p.sys_id].pos_enu_m is not None for p in plans)
        if (not (params_done and known)
                and now_s - self.phase_since_s < self.config.preflight_timeout_s):
            return
        cfg = self.config
        for plan in plans:
            v = self.fleet.vehicles[plan.sys_id]
            shown = ", ".join(
                f"{name}={r.value:g}" if r.value is not None else f"{name}=unknown (no answer)"
                for name, r in plan.params.items()
            )
            self._log(now_s, "info", f"vehicle {plan.sys_id} ({v.strategy.name}): {shown}")
            problems = []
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
            if problems:
                self._drop(now_s, plan, "preflight: " + ", ".join(problems))
        if self._below_quorum(now_s, "preflight"):
            return
        self._enter(now_s, Phase.ARM)
        for plan in self.plans.values():
            if plan.active:
                v = self.fleet.vehicles[plan.sys_id]
                plan.arm_cmd = self.fleet.command(plan.sys_id, v.strategy.arm(True), "arm", now_s)

    def _step_arm(self, now_s: float) -> None:
        waiting = False
        for plan in self.plans.values():
            if not plan.active or plan.arm_cmd is None:
                continue
            v = self.fleet.vehicles[plan.sys_id]
            cmd = plan.arm_cmd
            if cmd.failed:
                self._drop(now_s, plan, f"refused to arm ({cmd.result_name})")
            elif not v.armed:
                waiting = True
        timed_out = now_s - self.phase_since_s >= self.config.arm_timeout_s
        if waiting and timed_out:
            for plan in self.plans.values():
                if plan.active and not self.fleet.vehicles[plan.sys_id].armed:
                    self._drop(now_s, plan, "not armed in time")
        elif waiting:
            return
        if self._below_quorum(now_s, "arm"):
            return
        self._enter(now_s, Phase.TAKEOFF)
        self._plan_takeoff(now_s)

    def _plan_takeoff(self, now_s: float) -> None:
        region0 = np.asarray(self.mission_task_vertices(), dtype=float)
        cfg = self.config
        base_z = max(cfg.min_takeoff_alt_m, float(region0[:, 2].mean()))
        placed: list[tuple[np.ndarray, int]] = []
        for sid in self.active_ids():
            v = self.fleet.vehicles[sid]
            pos = v.pos_enu_m if v.pos_enu_m is not None else np.zeros(3)
            near = {lvl for p, lvl in placed
                    if np.linalg.norm((p - pos)[:2]) < cfg.stagger_radius_m}
            level = next(k for k in range(len(placed) + 1) if k not in near)
            placed.append((pos, level))
            plan = self.plans[sid]
            if cfg.stagger == "vertical":
                plan.takeoff_z_m = base_z + level * cfg.stagger_dz_m
                plan.takeoff_at_s = now_s
            else:
                plan.takeoff_z_m = base_z
                plan.takeoff_at_s = now_s + level * cfg.stagger_dt_s
            self._log(now_s, "info", f"vehicle {sid}: take off to z = {plan.takeoff_z_m:.1f} m"
                      + (f" at +{plan.takeoff_at_s - now_s:.0f} s" if plan.takeoff_at_s > now_s
                         else ""))

    def mission_task_vertices(self) -> np.ndarray:
        """F(0)'s vertices (mission frame, m), from the region motion of the task."""
        if self._region0_m is not None:
            return self._region0_m
        from gcs_swarm.coverage.task_motion import motion_for

        return np.asarray(motion_for(
            self.mission.task, n_vehicles=self.mission.vehicles.count).region_at(0.0).vertices_m)

    def _step_takeoff(self, now_s: float) -> None:
        cfg = self.config
        origin = self.fleet.mission_origin
        pending = False
        for plan in [p for p in self.plans.values() if p.active]:
            v = self.fleet.vehicles[plan.sys_id]
            if plan.takeoff_cmd is None:
                if now_s >= plan.takeoff_at_s and origin is not None:
                    pos = v.pos_enu_m if v.pos_enu_m is not None else np.zeros(3)
                    above_home = plan.takeoff_z_m - float(pos[2])
                    spec = v.strategy.takeoff(origin.alt_m + plan.takeoff_z_m, above_home)
                    plan.takeoff_cmd = self.fleet.command(plan.sys_id, spec, "takeoff", now_s)
                pending = True
                continue
            cmd = plan.takeoff_cmd
            if cmd.failed:
                self._drop(now_s, plan, f"take-off refused ({cmd.result_name})", land=True)
                continue
            now_pos = v.pos_enu_m
            if now_pos is not None and now_pos[2] >= plan.takeoff_z_m - cfg.takeoff_tolerance_m:
                if not plan.takeoff_done:
                    plan.takeoff_done = True
                    self._log(now_s, "info", f"vehicle {plan.sys_id} at take-off altitude")
                continue
            if not v.armed or v.failsafe:
                self._drop(now_s, plan, "disarmed or failsafe during take-off")
                continue
            pending = True
        if pending and now_s - self.phase_since_s < cfg.takeoff_timeout_s:
            return
        for plan in self.plans.values():
            if plan.active and not plan.takeoff_done:
                self._drop(now_s, plan, "did not reach take-off altitude in time", land=True)
        if self._below_quorum(now_s, "take-off"):
            return
        self._enter(now_s, Phase.OFFBOARD)

    def _step_offboard(self, now_s: float) -> None:
        cfg = self.config
        if now_s - self.phase_since_s < cfg.stream_lead_s:
            return  # setpoints stream first (PX4 rejects OFFBOARD without them)
        waiting = False
        for plan in [p for p in self.plans.values() if p.active]:
            v = self.fleet.vehicles[plan.sys_id]
            if v.in_setpoint_mode:
                plan.entered_setpoint_mode = True
                continue
            cmd = plan.mode_cmd
            # (re)send when never sent, refused, or accepted >3 s ago without the mode showing
            if cmd is None or cmd.failed or (
                cmd.done and now_s - (cmd.finished_s or now_s) > 3.0
            ):
                if plan.mode_tries >= 3:
                    self._drop(now_s, plan, "would not switch to "
                               f"{v.strategy.setpoint_mode.value}", hold=True)
                    continue
                plan.mode_tries += 1
                spec = v.strategy.set_mode(v.strategy.setpoint_mode, armed=True)
                plan.mode_cmd = self.fleet.command(plan.sys_id, spec, "offboard", now_s)
            waiting = True
        if waiting and now_s - self.phase_since_s < cfg.offboard_timeout_s + cfg.stream_lead_s:
            return
        for plan in self.plans.values():
            if plan.active and not plan.entered_setpoint_mode:
                self._drop(now_s, plan, "not in offboard in time", hold=True)
        if self._below_quorum(now_s, "offboard"):
            return
        self._enter(now_s, Phase.JOIN)
        self._cvt_error_m = math.inf

    def _step_join(self, now_s: float) -> None:
        self._check_health(now_s)
        if self.finished:
            return
        joined = self._cvt_error_m <= self.config.join_tolerance_m
        if joined or now_s - self.phase_since_s >= self.config.join_timeout_s:
            if not joined:
                self._log(now_s, "warning", f"join timed out (mean |C-p| "
                          f"{self._cvt_error_m:.2f} m); starting the task anyway")
            self.run_start_s = now_s
            self._enter(now_s, Phase.RUN)

    def _step_run(self, now_s: float) -> None:
        self._check_health(now_s)
        if self.finished:
            return
        t_s = self.task_time_s(now_s)
        if isinstance(self.mission.task, SurveyTask) and self._task_end_s is not None:
            self._step_survey(now_s, t_s, self._task_end_s())
        elif t_s >= self.mission.duration_s:
            self.completed = True
            self._enter(now_s, Phase.END)

    def _step_survey(self, now_s: float, t_s: float, end_s: float | None) -> None:
        """A survey is done when F(t) has flown its (re-)planned path; a re-plan that makes
        the path longer moves the deadline (``duration``) by as much."""
        if end_s is not None:
            if self._planned_end_s is None:
                self._planned_end_s = end_s
            done_at, self.deadline_s = survey_schedule(
                self.mission.duration_s, self._planned_end_s, end_s, self.config.survey_settle_s)
            if t_s >= done_at:
                self.completed = True
                self._enter(now_s, Phase.END)
                return
        if t_s >= self.deadline_s:
            self._log(now_s, "warning", f"survey not finished by task {self.deadline_s:.0f} s "
                      "(duration, moved by re-plans)")
            self._enter(now_s, Phase.END)

    def _step_end(self, now_s: float) -> None:
        action = self.mission.end_action
        busy = False
        for plan in self.plans.values():
            v = self.fleet.vehicles[plan.sys_id]
            if v.is_lost(now_s, self.config.link_timeout_s):
                continue
            if plan.end_cmd is None:
                arming = (self._aborting and plan.arm_cmd is not None
                          and plan.takeoff_cmd is None and not v.in_air)
                if not v.armed and not arming:
                    continue
                # on the ground, or stopped while arming (it may have armed since its
                # last heartbeat): disarm
                if not v.armed or (not v.in_air and v.landed_state == LANDED_ON_GROUND):
                    spec, label = v.strategy.arm(False), "disarm"
                elif action == "land":
                    spec, label = v.strategy.land(), "land"
                elif action == "rtl":
                    spec, label = v.strategy.return_to_launch(), "rtl"
                else:
                    spec, label = v.strategy.set_mode(FlightMode.HOLD, armed=True), "hold"
                plan.end_cmd = self.fleet.command(plan.sys_id, spec, label, now_s)
                busy = True
            elif not plan.end_cmd.done:
                busy = True
            elif plan.end_cmd.failed:
                self._log(now_s, "warning", f"vehicle {plan.sys_id}: {plan.end_cmd.label} "
                          f"{plan.end_cmd.result_name}; retrying")
                plan.end_cmd = None
                busy = True
            elif plan.end_cmd.label in ("land", "rtl") and v.armed:
                busy = True  # wait for touchdown and auto-disarm
            elif plan.end_cmd.label == "disarm" and v.armed:
                # accepted, not yet shown by a HEARTBEAT: wait for it; a vehicle that got
                # into the air meanwhile (stopped in take-off) is landed instead, and a disarm
                # the HEARTBEAT never confirms is sent again
                busy = True
                done_s = plan.end_cmd.finished_s or now_s
                if v.in_air or now_s - done_s > DISARM_CONFIRM_S:
                    plan.end_cmd = None
        if busy and now_s - self.phase_since_s < self.config.end_timeout_s:
            return
        if busy:
            self._log(now_s, "warning", "end action not finished in time")
        if self._aborting:
            self.exit_code = self.exit_code or EXIT_NOT_COMPLETED
            self._enter(now_s, Phase.ABORTED)
        else:
            self.exit_code = 0 if self.completed else EXIT_NOT_COMPLETED
            self._enter(now_s, Phase.DONE)

    # ---- failures ----------------------------------------------------------------------

    def _check_health(self, now_s: float) -> None:
        """Drop vehicles that cannot fly the task any more; re-integrate those back."""
        cfg = self.config
        for plan in self.plans.values():
            v = self.fleet.vehicles[plan.sys_id]
            reason = self._health(plan, v, now_s)
            if plan.active and reason is not None:
                self._drop(now_s, plan, reason)
                if plan.sys_id not in self.lost_ids:
                    self.lost_ids.append(plan.sys_id)
            elif (not plan.active and reason is None and plan.entered_setpoint_mode
                  and not plan.faulted):
                plan.active = True
                plan.dropped = None
                self._log(now_s, "info", f"vehicle {plan.sys_id} is back: re-integrated")
            elif (not plan.active and plan.dropped == "heartbeat lost"
                  and not v.is_lost(now_s, cfg.link_timeout_s) and v.armed
                  and not v.failsafe and v.mode not in PILOT_MODES and v.in_air
                  and (plan.mode_cmd is None or plan.mode_cmd.done)):
                spec = v.strategy.set_mode(v.strategy.setpoint_mode, armed=True)
                plan.mode_cmd = self.fleet.command(plan.sys_id, spec, "offboard", now_s)
        if not self.active_ids():
            self._abort(now_s, "every vehicle lost", EXIT_NOT_COMPLETED, end_action=True)

    def _health(self, plan: VehiclePlan, v: VehicleProxy, now_s: float) -> str | None:
        """`_unfit`, re-evaluated only when a health message arrived (the link age is the one
        input that changes with time alone): every tick reads every vehicle."""
        if v.is_lost(now_s, self.config.link_timeout_s):
            plan.health_seq = -1
            return "heartbeat lost"
        if v.status_seq != plan.health_seq:
            plan.health_seq = v.status_seq
            plan.health = self._unfit(v, now_s)
        return plan.health

    def _unfit(self, v: VehicleProxy, now_s: float) -> str | None:
        cfg = self.config
        if v.is_lost(now_s, cfg.link_timeout_s):
            return "heartbeat lost"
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

    # ---- helpers -----------------------------------------------------------------------

    def _drop(self, now_s: float, plan: VehiclePlan, reason: str, *, land: bool = False,
              hold: bool = False) -> None:
        plan.active = False
        plan.dropped = reason
        self._log(now_s, "warning", f"vehicle {plan.sys_id} dropped: {reason}")
        v = self.fleet.vehicles[plan.sys_id]
        if land and v.armed:
            self.fleet.command(plan.sys_id, v.strategy.land(), "land", now_s)
        elif hold and v.armed:
            self.fleet.command(plan.sys_id, v.strategy.set_mode(FlightMode.HOLD, armed=True),
                               "hold", now_s)

    def _below_quorum(self, now_s: float, stage: str) -> bool:
        if len(self.active_ids()) >= self.quorum:
            return False
        self._abort(now_s, f"{stage}: {len(self.active_ids())} vehicles left, quorum "
                    f"{self.quorum}", EXIT_NOT_COMPLETED, end_action=True)
        return True

    def _abort(self, now_s: float, reason: str, code: int, *, end_action: bool = False) -> None:
        self._log(now_s, "error", reason)
        self.exit_code = code
        if end_action and any(self.fleet.vehicles[p].armed for p in self.plans):
            self._aborting = True
            for plan in self.plans.values():
                plan.end_cmd = None
            self._enter(now_s, Phase.END)
        else:
            self._enter(now_s, Phase.ABORTED)

    def _enter(self, now_s: float, phase: Phase) -> None:
        self.phase = phase
        self.phase_since_s = now_s
        self._log(now_s, "info", f"phase {phase.value}")

    def _log(self, now_s: float, level: Literal["info", "warning", "error"], text: str) -> None:
        self.events.append(Event(now_s, self.phase, level, text))
