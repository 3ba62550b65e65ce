"""The mission policy: when the fleet moves from phase to phase (pure logic over a `Fleet`
and an explicit ``now_s``; the phases are listed in `gcs_swarm.coordinator.phases`).

The policy decides for the fleet: who is chosen at CONNECT (all vehicles or a quorum, with a
timeout), when each phase is over (every vehicle done, or its timeout), take-off staggering,
when JOIN becomes RUN and RUN becomes END, aborts (quorum lost, every vehicle lost, duplicate
system ids), the exit code, and the mission's event log. What happens to one vehicle, and the
commands it gets, is its `VehicleLifecycle`'s.

Each transition and each drop/re-integration is an `Event` in ``events`` (the app shows and
logs them). Commands go out through the fleet's outbox; the app streams setpoints to
``stream_ids()`` and puts ``partition_ids()`` into the control tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from gcs_swarm.errors import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED
from gcs_swarm.mission.domain import EndAction, Mission, Origin, SurveyTask
from gcs_swarm.survey.schedule import survey_schedule
from gcs_swarm.vehicles.fleet import Fleet
from gcs_swarm.vehicles.proxy import VehicleProxy

from .lifecycle import VehicleLifecycle
from .phases import Event, Level, Phase, PhaseConfig


class MissionPolicy:
    """Drives a fleet through a mission; call ``step(now_s)`` every tick.

    ``plans``: the lifecycle of every vehicle chosen at CONNECT, by system id.
    """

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
        #: where the mission origin came from: the mission's ``origin:``, a vehicle's home,
        #: or None while it is not known
        self.origin_source: str | None = ("the mission's origin"
                                          if fleet.mission_origin is not None else None)
        self.config = config or PhaseConfig()
        self.phase = Phase.CONNECT
        self.phase_since_s = start_s
        self.events: list[Event] = []
        self.plans: dict[int, VehicleLifecycle] = {}
        self.lost_ids: list[int] = []
        self.run_start_s: float | None = None
        #: an operator pause: F(t) holds (task time stops) from this mission time; the
        #: pauses before it sum to ``_paused_total_s``
        self.paused_since_s: float | None = None
        self._paused_total_s = 0.0
        self._end_action: EndAction | None = None  # an operator's override of the mission's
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

    def vehicle(self, sys_id: int) -> VehicleLifecycle | None:
        """The lifecycle of a vehicle chosen at CONNECT (None for any other)."""
        return self.plans.get(sys_id)

    def active_ids(self) -> list[int]:
        """Vehicles still part of the mission."""
        return sorted(i for i, p in self.plans.items() if p.dropped is None)

    def partition_ids(self) -> list[int]:
        """Vehicles that take part in the partition this tick (JOIN and RUN)."""
        if self.phase not in (Phase.JOIN, Phase.RUN):
            return []
        return [i for i in self.active_ids() if self.fleet.vehicles[i].pos_enu_m is not None]

    def stream_ids(self) -> list[int]:
        """Vehicles that must receive setpoints now (partition members get the control
        output; the others get a hold-in-place setpoint that keeps the signal alive)."""
        if self.phase in (Phase.OFFBOARD, Phase.JOIN, Phase.RUN):
            return sorted(i for i, p in self.plans.items() if p.dropped is None or p.streams)
        if self.phase is Phase.END:
            return [i for i, p in self.plans.items() if p.streams_at_end]
        return []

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
        """F(t)'s time: 0 until RUN starts, then seconds since, less the operator's pauses
        (it stands still while paused)."""
        if self.run_start_s is None:
            return 0.0
        if self.paused_since_s is not None:  # (the same number on every tick of a pause)
            now_s = min(now_s, self.paused_since_s)
        return max(0.0, now_s - self.run_start_s - self._paused_total_s)

    @property
    def paused(self) -> bool:
        """The operator paused the task: F(t) holds where it is."""
        return self.paused_since_s is not None

    def note_cvt_error(self, cvt_error_m: float) -> None:
        """The control tick's mean |C_Vi - p_i| (decides when JOIN is over)."""
        self._cvt_error_m = cvt_error_m

    def note(self, text: str, level: Level = "info") -> None:
        """Log an event from outside the machine (the session, the app) at the last step's
        time."""
        self._log(self._last_s, level, text)

    def mission_task_vertices(self) -> np.ndarray:
        """F(0)'s vertices (mission frame, m), from the region motion of the task."""
        if self._region0_m is not None:
            return self._region0_m
        from gcs_swarm.task_motion import motion_for

        return np.asarray(motion_for(
            self.mission.task, n_vehicles=self.mission.vehicles.count).region_at(0.0).vertices_m)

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

    def _stop(self, now_s: float, reason: str) -> None:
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

    # ---- operator commands (each returns why it was refused, or None) --------------------

    def pause(self, now_s: float) -> str | None:
        """Hold F(t) where it is (the vehicles hold their cells); the deadline waits too."""
        if self.phase is not Phase.RUN:
            return f"nothing to pause in phase {self.phase.value} (only the task pauses)"
        if self.paused:
            return "already paused"
        self.paused_since_s = now_s
        self._log(now_s, "warning", f"operator: task paused at task {self.task_time_s(now_s):.1f} "
                  "s (F(t) holds)")
        return None

    def resume(self, now_s: float) -> str | None:
        """Move F(t) on from where it held; refused while a vehicle of the mission is out of
        control in the air (lost or in its failsafe: the team would fly towards it)."""
        if not self.paused or self.phase is not Phase.RUN:
            return "not paused"
        loose = [p.sys_id for p in self.plans.values()
                 if p.dropped is not None and not p.released and not p.faulted
                 and self.fleet.vehicles[p.sys_id].in_air]
        if loose:
            ids = ", ".join(map(str, loose))
            return f"vehicle {ids} is out of the mission but still in the air: land it first"
        assert self.paused_since_s is not None
        self._paused_total_s += now_s - self.paused_since_s
        self.paused_since_s = None
        self._log(now_s, "info", f"operator: task resumed at task {self.task_time_s(now_s):.1f} s")
        return None

    def release(self, now_s: float, sys_id: int, action: EndAction) -> str | None:
        """Take one vehicle out of the task and land it or send it home (``action``); the
        others re-partition and fly on. The last one: `stop` instead."""
        plan = self.plans.get(sys_id)
        if plan is None:
            return f"vehicle {sys_id} is not in this mission"
        if self.phase not in (Phase.JOIN, Phase.RUN):
            return f"only during the task (phase {self.phase.value}): use land all"
        if not plan.active:
            return f"vehicle {sys_id} is already out of the mission ({plan.dropped})"
        if len(self.active_ids()) == 1:
            return "it is the last vehicle of the task: use land all"
        plan.release(now_s, action)
        return None

    def stop(self, now_s: float, reason: str, action: EndAction | None = None) -> None:
        """Operator stop with ``action`` instead of the mission's end action."""
        if action is not None and not self.finished and not self._aborting:
            self._end_action = action
        self._stop(now_s, reason)

    def fault(self, now_s: float, sys_id: int, reason: str) -> None:
        """The control cannot command vehicle ``sys_id`` (e.g. its setpoint was not finite):
        drop it for good and land it (its lifecycle); it counts as lost; the others fly on."""
        plan = self.plans.get(sys_id)
        if plan is None or plan.faulted:
            return
        if sys_id not in self.lost_ids:
            self.lost_ids.append(sys_id)
        plan.fault(now_s, reason)

    def fail(self, now_s: float, reason: str) -> None:
        """A fault outside the machine's control (the caller has sent every vehicle its end
        command): log it and stop at once, ABORTED with exit status 1."""
        if not self.finished:
            self._abort(now_s, reason, EXIT_NOT_COMPLETED)

    # ---- phases ------------------------------------------------------------------------

    def _active(self) -> list[VehicleLifecycle]:
        return [p for p in self.plans.values() if p.active]

    def _elapsed_s(self, now_s: float) -> float:
        return now_s - self.phase_since_s

    def _step_connect(self, now_s: float) -> None:
        fleet, n, cfg = self.fleet, self.mission.vehicles.count, self.config
        timed_out = self._elapsed_s(now_s) >= cfg.connect_timeout_s
        if fleet.mission_origin is None:
            self._origin_from_lowest_home(now_s, settle=timed_out)
        ready = [i for i in sorted(fleet.vehicles) if self._ready(fleet.vehicles[i], now_s)]
        if len(ready) >= n or (timed_out and len(ready) >= self.quorum):
            chosen = ready[:n]
            hover = self.mission.control.setpoint == "attitude"
            for sid in chosen:
                self.plans[sid] = VehicleLifecycle(sid, fleet, cfg, self._log,
                                                   read_hover_thrust=hover)
            missing = n - len(chosen)
            self._log(now_s, "warning" if missing else "info",
                      f"connected: vehicles {chosen}" + (f" ({missing} missing)" if missing
                                                         else ""))
            self._enter(now_s, Phase.PREFLIGHT)
            for sid in chosen:
                self.plans[sid].start_preflight(now_s)
        elif timed_out:
            heard = sorted(fleet.vehicles)
            no_pos = [i for i in heard if fleet.vehicles[i].pos_enu_m is None]
            detail = f"heard {heard}" + (f", no position from {no_pos}" if no_pos else "")
            self._abort(now_s, f"only {len(ready)} of {n} vehicles ready within "
                        f"{cfg.connect_timeout_s:g} s (quorum {self.quorum}): {detail}",
                        EXIT_NOT_COMPLETED)

    def _origin_from_lowest_home(self, now_s: float, *, settle: bool) -> None:
        """A local-frame mission without ``origin:`` is placed at the home of the lowest
        system id, decided once the mission's vehicle count have reported a home (or at the
        connect timeout, among those that did): the same vehicles give the same field, in
        whatever order their homes arrive."""
        homes = {sid: v.home_lat_lon_alt for sid, v in self.fleet.vehicles.items()
                 if v.home_lat_lon_alt is not None}
        if not homes or (len(homes) < self.mission.vehicles.count and not settle):
            return
        sid = min(homes)
        origin = Origin(*homes[sid])  # type: ignore[misc]
        self.fleet.set_mission_origin(origin)
        self.origin_source = f"vehicle {sid}'s home"
        self._log(now_s, "info",
                  f"mission origin: the home of vehicle {sid}, the lowest system id of "
                  f"{sorted(homes)} ({origin.lat_deg:.7f}, {origin.lon_deg:.7f}, "
                  f"{origin.alt_m:.2f} m)")

    def _ready(self, v: VehicleProxy, now_s: float) -> bool:
        return not v.is_lost(now_s, self.config.link_timeout_s) and v.pos_enu_m is not None

    def _step_preflight(self, now_s: float) -> None:
        active = self._active()
        # home and position arrive on slow streams (or a lossy link): waited for, as the
        # parameter reads are, until the preflight timeout
        ready = all(p.params_done and p.position_known for p in active)
        if not ready and self._elapsed_s(now_s) < self.config.preflight_timeout_s:
            return
        for plan in active:
            plan.finish_preflight(now_s)
        if self._below_quorum(now_s, "preflight"):
            return
        self._enter(now_s, Phase.ARM)
        for plan in self._active():
            plan.arm(now_s)

    def _step_arm(self, now_s: float) -> None:
        waiting = False
        for plan in self.plans.values():
            waiting = plan.step_arm(now_s) or waiting
        if waiting and self._elapsed_s(now_s) >= self.config.arm_timeout_s:
            for plan in self.plans.values():
                plan.arm_timed_out(now_s)
        elif waiting:
            return
        if self._below_quorum(now_s, "arm"):
            return
        self._enter(now_s, Phase.TAKEOFF)
        self._plan_takeoff(now_s)

    def _plan_takeoff(self, now_s: float) -> None:
        """Take-off heights and times: F(0)'s mean height (at least ``min_takeoff_alt_m``),
        vehicles within ``stagger_radius_m`` of each other on different levels (``dz`` apart
        in height, or ``dt`` apart in time)."""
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
            if cfg.stagger == "vertical":
                z_m, at_s = base_z + level * cfg.stagger_dz_m, now_s
            else:
                z_m, at_s = base_z, now_s + level * cfg.stagger_dt_s
            self.plans[sid].plan_takeoff(now_s, z_m, at_s)

    def _step_takeoff(self, now_s: float) -> None:
        origin = self.fleet.mission_origin
        pending = False
        for plan in self._active():
            pending = plan.step_takeoff(now_s, origin) or pending
        if pending and self._elapsed_s(now_s) < self.config.takeoff_timeout_s:
            return
        for plan in self.plans.values():
            plan.takeoff_timed_out(now_s)
        if self._below_quorum(now_s, "take-off"):
            return
        self._enter(now_s, Phase.OFFBOARD)
        for plan in self.plans.values():
            plan.start_stream(now_s)

    def _step_offboard(self, now_s: float) -> None:
        cfg = self.config
        if self._elapsed_s(now_s) < cfg.stream_lead_s:
            return  # setpoints stream first (PX4 rejects OFFBOARD without them)
        waiting = False
        for plan in self._active():
            waiting = plan.step_offboard(now_s) or waiting
        if waiting and self._elapsed_s(now_s) < cfg.offboard_timeout_s + cfg.stream_lead_s:
            return
        for plan in self.plans.values():
            plan.offboard_timed_out(now_s)
        if self._below_quorum(now_s, "offboard"):
            return
        self._enter(now_s, Phase.JOIN)
        self._cvt_error_m = math.inf

    def _step_join(self, now_s: float) -> None:
        self._check_health(now_s)
        if self.finished:
            return
        joined = self._cvt_error_m <= self.config.join_tolerance_m
        if joined or self._elapsed_s(now_s) >= self.config.join_timeout_s:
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
        action = self._end_action or self.mission.end_action
        busy = False
        for plan in self.plans.values():
            busy = plan.step_end(now_s, action, stopping=self._aborting) or busy
        if busy and self._elapsed_s(now_s) < self.config.end_timeout_s:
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
        """Each vehicle watches its own health (drop, re-integration); a vehicle dropped in
        JOIN or RUN counts as lost; with none left the mission aborts."""
        for plan in self.plans.values():
            if plan.watch_health(now_s) is not None and plan.sys_id not in self.lost_ids:
                self.lost_ids.append(plan.sys_id)
        if all(p.dropped is not None for p in self.plans.values()):
            self._abort(now_s, "every vehicle lost", EXIT_NOT_COMPLETED, end_action=True)

    def _below_quorum(self, now_s: float, stage: str) -> bool:
        left = len(self.active_ids())
        if left >= self.quorum:
            return False
        self._abort(now_s, f"{stage}: {left} vehicles left, quorum {self.quorum}",
                    EXIT_NOT_COMPLETED, end_action=True)
        return True

    def _abort(self, now_s: float, reason: str, code: int, *, end_action: bool = False) -> None:
        self._log(now_s, "error", reason)
        self.exit_code = code
        if end_action and any(self.fleet.vehicles[p].armed for p in self.plans):
            self._aborting = True
            for plan in self.plans.values():
                plan.reset_end()
            self._enter(now_s, Phase.END)
        else:
            self._enter(now_s, Phase.ABORTED)

    def _enter(self, now_s: float, phase: Phase) -> None:
        self.phase = phase
        self.phase_since_s = now_s
        self._log(now_s, "info", f"phase {phase.value}")

    def _log(self, now_s: float, level: Level, text: str) -> None:
        self.events.append(Event(now_s, self.phase, level, text))
