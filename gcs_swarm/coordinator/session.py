"""One coordinator run, sans-IO: fleet + mission policy (with a lifecycle per vehicle) +
control tick + setpoint encoding.

``handle(msg, now_s)`` for every decoded packet in; ``tick(now_s)`` at the control
rate returns every (target system id, message) to send: command (re)tries, parameter reads,
and one setpoint per streamed vehicle. The asyncio app (`gcs_swarm.fly`) only moves bytes
and owns the clock.

Faults are contained here: a setpoint that is not finite is never sent (the vehicle gets a
hold in place and is landed, the others fly on), and an exception in a tick (a bug) is logged
once with its traceback on the ``gcs_swarm`` logger (`fly` writes it to ``fly.log``), shown
once as an error event, and stops the mission with its end action.
"""

from __future__ import annotations

import functools
import logging
import operator
import traceback
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import overload

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gcs_swarm.mavlink.dialect import MAVLinkMessage
from gcs_swarm.mission.domain import Mission
from gcs_swarm.vehicles.autopilots.base import ModeCommand
from gcs_swarm.vehicles.commands import Command
from gcs_swarm.vehicles.fleet import Fleet, Outgoing
from gcs_swarm.vehicles.frames import VehicleFrame
from gcs_swarm.vehicles.setpoints import (
    attitude_setpoints,
    encode_ned_batch,
    encode_setpoint,
)

from .attitude import ATTITUDE_RATE_HZ, X500_THRUST, AttitudeTracker, ThrustModel
from .loop import ControlLoop, TickCommand
from .operator import CommandReply, OperatorCommand, apply_command
from .phases import Phase, PhaseConfig
from .policy import MissionPolicy

FloatArray = NDArray[np.float64]
_ZERO3 = np.zeros(3)
GCS_SYSTEM_ID = 245  # MAVSDK's own GCS id: PX4 and MAVSDK-based tools accept it
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
MAV_CMD_INJECT_FAILURE = 420
FAILURE_UNIT_MOTOR, FAILURE_UNIT_MAVLINK_SIGNAL, FAILURE_TYPE_OFF = 101, 105, 1
MAV_PARAM_TYPE_INT32 = 6
#: SYS_FAILURE_EN is set this long (task s) before a scheduled failure
FAILURE_ARM_LEAD_S = 2.0
#: a member whose last LOCAL_POSITION_NED is older than this is left out of the partition
#: and held where it was last seen until a fresh one arrives: nine periods of the 30 Hz stream
#: fly requests (the path table's staleness bound); at u_max 3.5 m/s about 1 m of travel
TELEMETRY_MAX_AGE_S = 0.3
log = logging.getLogger(__name__)


@dataclass
class LogRow:
    """One trajectory row (mission frame): task time, system id, position m, velocity m/s."""

    t_s: float
    sys_id: int
    pos_m: FloatArray
    vel_m_s: FloatArray


_Block = tuple[float, tuple[int, ...], FloatArray, FloatArray]


class TickRows(Sequence[LogRow]):
    """The trajectory log, read as `LogRow`s in tick order; stored as one block per control
    tick (task time, system ids, (N, 3) positions and velocities, read-only), so logging a
    tick of N vehicles costs two arrays instead of N rows of objects."""

    def __init__(self) -> None:
        self._blocks: list[_Block] = []
        self._len = 0

    def add_tick(self, t_s: float, sys_ids: tuple[int, ...], pos_m: FloatArray,
                 vel_m_s: FloatArray) -> None:
        """Log one tick: row k of ``pos_m`` / ``vel_m_s`` (copied) is ``sys_ids[k]``'s."""
        pos, vel = np.array(pos_m, dtype=float), np.array(vel_m_s, dtype=float)
        if pos.shape != (len(sys_ids), 3) or vel.shape != pos.shape:
            raise ValueError(f"{len(sys_ids)} ids with positions {pos.shape}, "
                             f"velocities {vel.shape}")
        pos.setflags(write=False)
        vel.setflags(write=False)
        self._blocks.append((t_s, tuple(sys_ids), pos, vel))
        self._len += len(sys_ids)

    def append(self, row: LogRow) -> None:
        """Log a single row."""
        self.add_tick(row.t_s, (row.sys_id,), np.reshape(row.pos_m, (1, 3)),
                      np.reshape(row.vel_m_s, (1, 3)))

    def __len__(self) -> int:
        return self._len

    @property
    def tick_count(self) -> int:
        """How many ticks are logged (blocks, not rows)."""
        return len(self._blocks)

    def ticks_from(self, start: int) -> list[tuple[float, tuple[int, ...], FloatArray,
                                                  FloatArray]]:
        """The ticks logged from tick index ``start`` on, oldest first: (task s, system ids,
        (N, 3) positions m, (N, 3) velocities m/s, read-only); a live reader (the web view)
        takes only what is new since it last asked."""
        return self._blocks[max(start, 0):]

    def __iter__(self) -> Iterator[LogRow]:
        for t_s, ids, pos, vel in self._blocks:
            for k, sid in enumerate(ids):
                yield LogRow(t_s, sid, pos[k], vel[k])

    @overload
    def __getitem__(self, index: int) -> LogRow: ...
    @overload
    def __getitem__(self, index: slice) -> list[LogRow]: ...

    def __getitem__(self, index: int | slice) -> LogRow | list[LogRow]:
        if isinstance(index, slice):
            return list(self)[index]
        k = index + self._len if index < 0 else index
        if not 0 <= k < self._len:
            raise IndexError(index)
        for t_s, ids, pos, vel in self._blocks:
            if k < len(ids):
                return LogRow(t_s, ids[k], pos[k], vel[k])
            k -= len(ids)
        raise IndexError(index)  # unreachable: k < len


@dataclass
class SessionStats:
    """Counters the app reports."""

    ticks: int = 0
    setpoints: int = 0
    last_command: TickCommand | None = None
    #: smallest distance between two partition members over JOIN and RUN, m (telemetry)
    min_separation_m: float = float("inf")
    rows: TickRows = field(default_factory=TickRows)
    #: (task s, heading commanded from then on, mission ENU rad), one entry per change in RUN
    yaw_changes: list[tuple[float, float]] = field(default_factory=list)


def _inject(unit: int) -> ModeCommand:
    """MAV_CMD_INJECT_FAILURE: ``unit`` off (PX4 needs SYS_FAILURE_EN = 1)."""
    return ModeCommand(MAV_CMD_INJECT_FAILURE, (float(unit), float(FAILURE_TYPE_OFF), 0.0, 0.0,
                                                0.0, 0.0, 0.0))


class CoordinatorSession:
    """Flies one mission over a fleet of MAVLink vehicles (see module docstring)."""

    def __init__(self, mission: Mission, *, config: PhaseConfig | None = None,
                 own_system: int = GCS_SYSTEM_ID, own_component: int = GCS_COMPONENT_ID,
                 expected_ids: list[int] | None = None, start_s: float = 0.0,
                 inject_failures: bool = False, thrust_model: ThrustModel = X500_THRUST,
                 replan_executor: Executor | None = None) -> None:
        """``inject_failures``: the vehicles are simulated; kill the mission's ``failures:``
        at their task times with MAV_CMD_INJECT_FAILURE (motors off, then MAVLink silent).
        Never set this for real vehicles. ``thrust_model``: mass and hover thrust of the
        vehicles (attitude form only). ``replan_executor``: where a survey is re-planned
        (default: a worker process; see `ControlLoop`)."""
        self.mission = mission
        self._failures = (sorted((f.at_s, f.vehicle_index + 1) for f in mission.failures)
                          if inject_failures else [])
        self._failures_enabled: set[int] = set()
        self.fleet = Fleet(own_system, own_component, mission.origin, expected_ids=expected_ids)
        # a survey is planned here, before any vehicle waits on the loop
        self.loop = ControlLoop(mission, replan_executor=replan_executor)
        self.phases = MissionPolicy(
            mission, self.fleet, config, start_s=start_s,
            region0_m=self.loop.motion.region_at(0.0).vertices_m,
            task_end_s=lambda: self.loop.task_end_s)
        self.stats = SessionStats()
        self._hold_m: dict[int, FloatArray] = {}
        self._stale_ids: set[int] = set()  # members out of the partition for old telemetry
        self._yaw_ned_cache: dict[tuple[int, float], tuple[VehicleFrame, float]] = {}
        self.tracker = (AttitudeTracker(mission, self.loop.motion, self.loop.safety,
                                        thrust_model, tuning=self.phases.vehicle,
                                        yaw_enu_rad=self.loop.yaw_enu_rad)
                        if self.loop.form == "attitude" else None)
        self._partition_s: float | None = None
        self._partition_ids: tuple[int, ...] = ()
        self._stack: tuple[list[int], list[VehicleFrame], FloatArray, FloatArray] | None = None
        #: contained exceptions of the tick: (type, file, line) -> times seen
        self.faults: dict[tuple[str, str, int], int] = {}

    @property
    def tick_rate_hz(self) -> float:
        """How often ``tick`` should be called (mission Hz): the partition rate, or the
        attitude loop's own (>= 50 Hz) in the attitude form (the partition then runs at
        ``control.rate_hz`` inside it)."""
        rate = self.mission.control.rate_hz
        return max(rate, ATTITUDE_RATE_HZ) if self.tracker is not None else rate

    def handle(self, msg: MAVLinkMessage, now_s: float) -> None:
        """One decoded message from any link."""
        self.fleet.handle(msg, now_s)

    def tick(self, now_s: float) -> list[Outgoing]:
        """Advance phases, compute the control, and return everything to send now. Never
        raises for a fault of its own (module docstring)."""
        phases = self.phases
        try:
            phases.step(now_s)
        except Exception as exc:  # a bug in the phase machine: land everyone, stop
            if self._note_fault(now_s, "the phase machine", exc):
                self._emergency_end(now_s)
                phases.fail(now_s, f"phase machine fault ({type(exc).__name__}); every "
                            "vehicle sent its end command")
            return self.fleet.take_outbox()
        try:
            if self._failures and phases.phase is Phase.RUN:
                self._inject_failures(now_s, phases.task_time_s(now_s))
            stream = phases.stream_ids()
            if stream:
                self._stream(now_s, stream)
            for level, text in self.loop.take_notes():  # survey re-plans
                phases.note(text, level)
        except Exception as exc:  # a bug in the control: the end action for every vehicle
            if self._note_fault(now_s, "the control tick", exc):
                self.stop(now_s, f"control fault ({type(exc).__name__})")
        self.stats.ticks += 1
        return self.fleet.take_outbox()

    def _note_fault(self, now_s: float, where: str, exc: Exception) -> bool:
        """Count an exception caught in a tick; the first of its kind (type and raising
        line) is logged with its traceback and shown as one error event. True if first."""
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        key = (type(exc).__name__, frame.filename, frame.lineno or 0)
        seen = self.faults.get(key, 0)
        self.faults[key] = seen + 1
        if seen:
            return False
        task_s = self.phases.task_time_s(now_s)
        log.error("fault in %s at mission time %.2f s (task %.2f s, phase %s): %s",
                  where, now_s, task_s, self.phases.phase.value, exc, exc_info=exc)
        self.phases.note(f"fault in {where} at task {task_s:.1f} s: {type(exc).__name__}: "
                         f"{exc} (traceback in the log)", "error")
        return True

    def _emergency_end(self, now_s: float) -> None:
        """The end command for every armed vehicle of the mission, straight through the fleet
        (the phase machine failed): land (rtl if that is the end action), or disarm on the
        ground."""
        fleet = self.fleet
        for sid in self.phases.plans:
            v = fleet.vehicles[sid]
            if not v.armed:
                continue
            if not v.in_air:
                fleet.command(sid, v.strategy.arm(False), "disarm", now_s)
            elif self.mission.end_action == "rtl":
                fleet.command(sid, v.strategy.return_to_launch(), "rtl", now_s)
            else:
                fleet.command(sid, v.strategy.land(), "land", now_s)

    def close(self) -> None:
        """Release what the control loop holds (a survey's re-planning worker); log how often
        each contained fault repeated."""
        for (name, filename, line), count in self.faults.items():
            if count > 1:
                log.error("fault %s at %s:%d happened %d times", name, filename, line, count)
        self.loop.close()

    def stop(self, now_s: float, reason: str) -> None:
        """Operator stop: the phase machine runs the end action, then ABORTED."""
        self.phases.stop(now_s, reason)

    def operator_command(self, now_s: float, cmd: OperatorCommand) -> CommandReply:
        """An operator command (`operator` module), carried out at ``now_s``; its vehicle
        commands go out with the next tick's."""
        return apply_command(self.phases, now_s, cmd)

    def abort(self, now_s: float, reason: str) -> None:
        """The vehicles cannot be flown any more (their simulator is gone): ABORTED now,
        without an end action."""
        self.phases.fail(now_s, reason)

    @property
    def finished(self) -> bool:
        """The mission is DONE or ABORTED."""
        return self.phases.finished

    def _inject_failures(self, now_s: float, t_task_s: float) -> None:
        """Scheduled simulated failures whose task time has come (see ``__init__``). Sent as
        a parameter write and commands with their ACK and retries, so a lossy link delays a
        failure but does not lose it; the link failure goes after the motor failure's ACK
        (both are MAV_CMD_INJECT_FAILURE: one pending command per id and vehicle)."""
        fleet = self.fleet
        for at_s, sid in self._failures:
            v = fleet.vehicles.get(sid)
            if v is None or sid in self._failures_enabled or t_task_s < at_s - FAILURE_ARM_LEAD_S:
                continue
            self._failures_enabled.add(sid)
            fleet.write_param(sid, "SYS_FAILURE_EN", 1, MAV_PARAM_TYPE_INT32, now_s)
        due = [(at_s, sid) for at_s, sid in self._failures if t_task_s >= at_s]
        for at_s, sid in due:
            self._failures.remove((at_s, sid))
            v = fleet.vehicles.get(sid)
            if v is None:
                continue
            self.phases.note(f"injecting the mission's failure: vehicle {sid} killed at task "
                             f"time {at_s:g} s", "warning")
            motor = fleet.command(sid, _inject(FAILURE_UNIT_MOTOR), "inject motor failure",
                                  now_s)
            motor.on_done = functools.partial(self._inject_link_failure, sid)

    def _inject_link_failure(self, sid: int, motor: Command) -> None:
        finished_s = motor.finished_s if motor.finished_s is not None else 0.0
        self.fleet.command(sid, _inject(FAILURE_UNIT_MAVLINK_SIGNAL), "inject link failure",
                           finished_s)

    def _stream(self, now_s: float, stream: list[int]) -> None:
        phases, fleet = self.phases, self.fleet
        t_task = phases.task_time_s(now_s)
        fleet.refresh_positions()  # every new position to the mission frame, in one batch
        members = phases.partition_ids()
        cmd: TickCommand | None = None
        if self.tracker is not None:
            if not members:
                self.tracker.set_targets(t_task, (), np.empty((0, 3)))
            elif not self._partition_due(now_s, members):
                members = []  # the attitude loop runs on the latest centroids in between
        if members:
            vehicles = fleet.vehicles
            pos: dict[int, FloatArray] = {}
            for sid in members:
                v = vehicles[sid]
                p = v.pos_enu_m
                if p is not None and self._fresh(now_s, sid, v.position_age_s(now_s)):
                    pos[sid] = p
            cmd = self.loop.tick(t_task, pos, team_size=len(members), held=phases.paused)
            self.stats.last_command = cmd
            if len(cmd.sys_ids) >= 2:
                self._note_separation(cmd.pos_m)
            phases.note_cvt_error(cmd.cvt_error_m())
            if self.tracker is not None:
                self.tracker.set_targets(t_task, cmd.sys_ids, cmd.centroid_m,
                                         held=phases.paused)
            if self._hold_m:
                for sid in cmd.sys_ids:
                    self._hold_m.pop(sid, None)
            if phases.phase is Phase.RUN:
                yaw = self.loop.yaw_enu_rad()
                if not self.stats.yaw_changes or self.stats.yaw_changes[-1][1] != yaw:
                    self.stats.yaw_changes.append((t_task, yaw))
                vel = [vehicles[sid].vel_enu_m_s for sid in cmd.sys_ids]
                self.stats.rows.add_tick(
                    t_task, cmd.sys_ids, cmd.pos_m,
                    np.array([_ZERO3 if u is None else u for u in vel]).reshape(-1, 3))
        boot_ms = int(now_s * 1000.0)
        if self.tracker is not None:
            stream = self._stream_attitude(now_s, t_task, stream, boot_ms)
            cmd = None  # the attitude form's partition members got attitude setpoints
        self._send_trajectory_setpoints(now_s, stream, cmd, boot_ms)

    def _fresh(self, now_s: float, sys_id: int, age_s: float) -> bool:
        """Whether a member's position is recent enough to partition (`TELEMETRY_MAX_AGE_S`);
        each change is noted once. A stale member is streamed a hold (it is not in the tick's
        command), so it brakes where it was last seen."""
        fresh = age_s <= TELEMETRY_MAX_AGE_S + 1e-6  # (1 us: the lockstep clock's resolution)
        if fresh == (sys_id in self._stale_ids):
            task_s = self.phases.task_time_s(now_s)
            if fresh:
                self._stale_ids.discard(sys_id)
                self.phases.note(f"vehicle {sys_id}: position telemetry fresh again at task "
                                 f"{task_s:.1f} s: back in the partition", "info")
            else:
                self._stale_ids.add(sys_id)
                self.phases.note(f"vehicle {sys_id}: position telemetry {age_s:.2f} s old at "
                                 f"task {task_s:.1f} s (> {TELEMETRY_MAX_AGE_S:g} s): held, out "
                                 "of the partition", "warning")
        return fresh

    def _note_separation(self, pos_m: FloatArray) -> None:
        """Fold this tick's smallest pairwise distance into ``stats.min_separation_m``: once
        a minimum is known only pairs closer than it can change it, and the k-d tree finds
        those (usually none) faster than every vehicle's nearest neighbour."""
        stats = self.stats
        tree = cKDTree(pos_m)
        if np.isfinite(stats.min_separation_m):
            pairs = tree.query_pairs(stats.min_separation_m, output_type="ndarray")
            if len(pairs):
                d = np.linalg.norm(pos_m[pairs[:, 0]] - pos_m[pairs[:, 1]], axis=1)
                stats.min_separation_m = min(stats.min_separation_m, float(d.min()))
            return
        d, _ = tree.query(pos_m, k=2)
        stats.min_separation_m = float(d[:, 1].min())

    def _send_trajectory_setpoints(self, now_s: float, stream: list[int],
                                   cmd: TickCommand | None, boot_ms: int) -> None:
        """Velocity / position(+velocity) setpoints for ``stream``: ``cmd``'s row for its
        vehicles, a hold-in-place for the others (outside the partition, or every vehicle
        when ``cmd`` is None); all frames converted in one batch."""
        vehicles = self.fleet.vehicles
        if cmd is not None and len(stream) == len(cmd.sys_ids) and tuple(stream) == cmd.sys_ids:
            # the usual RUN tick: every streamed vehicle is a partition member, in cmd's order
            frames_all = [vehicles[sid].frame for sid in stream]
            if None not in frames_all:  # (contiguous, as the general path's row copies)
                tgt_all = None if cmd.target_m is None else np.ascontiguousarray(cmd.target_m)
                acc_all = None if cmd.acc_m_s2 is None else np.ascontiguousarray(cmd.acc_m_s2)
                self._send_ned(now_s, stream, frames_all,  # type: ignore[arg-type]
                               np.ascontiguousarray(cmd.vel_m_s), tgt_all, boot_ms, acc_all)
                return
        row_of = {} if cmd is None else {sid: k for k, sid in enumerate(cmd.sys_ids)}
        ids: list[int] = []
        frames: list[VehicleFrame] = []
        rows: list[int] = []  # cmd row, or -1: hold
        holds: list[FloatArray] = []
        for sid in stream:
            v = vehicles[sid]
            frame = v.frame
            if frame is None:
                continue
            row = row_of.get(sid, -1)
            if row < 0:
                # hold where it is: keeps the offboard signal alive without moving it
                hold = self._hold_m.get(sid)
                if hold is None:
                    hold = v.pos_enu_m
                    if hold is None:
                        continue
                    self._hold_m[sid] = hold
                holds.append(hold)
            ids.append(sid)
            frames.append(frame)
            rows.append(row)
        if not ids:
            return
        acc = None
        if cmd is not None and not holds:
            vel = cmd.vel_m_s[rows]
            tgt = None if cmd.target_m is None else cmd.target_m[rows]
            acc = None if cmd.acc_m_s2 is None else cmd.acc_m_s2[rows]
        else:
            vel = np.zeros((len(ids), 3))
            tgt = np.full((len(ids), 3), np.nan)
            idx = np.array(rows)
            moved = idx >= 0
            if cmd is not None and moved.any():
                vel[moved] = cmd.vel_m_s[idx[moved]]
                if cmd.target_m is not None:
                    tgt[moved] = cmd.target_m[idx[moved]]
                if cmd.acc_m_s2 is not None:  # (a hold has none)
                    acc = np.zeros((len(ids), 3))
                    acc[moved] = cmd.acc_m_s2[idx[moved]]
            tgt[~moved] = holds
        self._send_ned(now_s, ids, frames, vel, tgt, boot_ms, acc)

    def _send_ned(self, now_s: float, ids: list[int], frames: list[VehicleFrame],
                  vel: FloatArray, tgt: FloatArray | None, boot_ms: int,
                  acc: FloatArray | None = None) -> None:
        """Mission-frame velocities (N, 3), targets (N, 3; NaN rows: none; None: none at all)
        and acceleration feed-forwards of the target rows (N, 3, or None) of vehicles ``ids``
        to their NED frames, checked and sent as one batch."""
        rot, origin = self._frame_stack(ids, frames)  # (N, 3, 3) (NED <- ENU)^T, (N, 3)
        # NED = (ENU) @ R row-wise
        vel_ned = np.einsum("nj,nji->ni", vel, rot)
        pos_ned = None
        if tgt is not None and not np.isnan(tgt[:, 0]).all():
            pos_ned = np.einsum("nj,nji->ni", tgt - origin, rot)
        bad = ~np.isfinite(vel_ned).all(axis=1)
        if pos_ned is not None:  # a row is all finite (a target) or all NaN (velocity only)
            bad |= ~(np.isfinite(pos_ned).all(axis=1) | np.isnan(pos_ned).all(axis=1))
        if bad.any():
            pos_ned = self._hold_nonfinite(now_s, ids, bad, vel_ned, pos_ned, rot, origin)
        acc_ned = None
        if acc is not None:
            acc_ned = np.einsum("nj,nji->ni", acc, rot)
            acc_ned[~np.isfinite(acc_ned).all(axis=1)] = 0.0  # (a feed-forward: none is safe)
            acc_ned[bad] = 0.0  # a row held for a fault brakes without one
        yaw_enu = self.loop.yaw_enu_rad()
        yaw_ned = [self._yaw_ned(f, yaw_enu) for f in frames]
        self.fleet.send_many(ids, encode_ned_batch(ids, 1, boot_ms, vel_ned, pos_ned, yaw_ned,
                                                   acc_ned))
        self.stats.setpoints += len(ids)

    def _yaw_ned(self, frame: VehicleFrame, yaw_enu_rad: float) -> float:
        """The mission heading in one vehicle's NED, computed once per (frame, heading)."""
        key = (id(frame), yaw_enu_rad)
        cached = self._yaw_ned_cache.get(key)
        if cached is None or cached[0] is not frame:
            cached = self._yaw_ned_cache[key] = (frame, frame.yaw_ned_from_enu(yaw_enu_rad))
        return cached[1]

    def _hold_nonfinite(self, now_s: float, ids: list[int], bad: NDArray[np.bool_],
                        vel_ned: FloatArray, pos_ned: FloatArray | None, rot: FloatArray,
                        origin: FloatArray) -> FloatArray:
        """Rows ``bad`` of a setpoint batch are not finite: each becomes a hold where its
        vehicle is (``vel_ned`` zeroed in place; returns the position rows, NaN = velocity
        only, which a non-finite hold position leaves as a zero velocity), and the vehicle
        is landed (`_fault_vehicle`)."""
        if pos_ned is None:
            pos_ned = np.full_like(vel_ned, np.nan)
        for k in np.flatnonzero(bad):
            sid = ids[k]
            what = (f"velocity {vel_ned[k].tolist()} m/s, position {pos_ned[k].tolist()} m "
                    "(NED)")
            vel_ned[k] = 0.0
            hold = self._hold_m.get(sid)
            if hold is None:
                hold = self.fleet.vehicles[sid].pos_enu_m
            pos_ned[k] = np.nan
            if hold is not None and np.isfinite(hold).all():
                pos_ned[k] = (hold - origin[k]) @ rot[k]
                self._hold_m[sid] = hold
            self._fault_vehicle(now_s, sid, f"non-finite setpoint ({what})")
        return pos_ned

    def _fault_vehicle(self, now_s: float, sys_id: int, what: str) -> None:
        """The control produced something for ``sys_id`` that must not be sent: logged once,
        and the phase machine drops and lands it (`MissionPolicy.fault`)."""
        plan = self.phases.plans.get(sys_id)
        if plan is not None and plan.faulted:
            return
        task_s = self.phases.task_time_s(now_s)
        log.error("vehicle %d: %s at task %.2f s (phase %s); not sent: holding it and landing "
                  "it", sys_id, what, task_s, self.phases.phase.value)
        self.phases.note(f"vehicle {sys_id}: control fault at task {task_s:.1f} s ("
                         f"{what.split(' (')[0]}); holding and landing it", "error")
        self.phases.fault(now_s, sys_id, what.split(" (")[0])

    def _frame_stack(self, ids: list[int], frames: list[VehicleFrame]
                     ) -> tuple[FloatArray, FloatArray]:
        """The vehicles' linear maps NED <- ENU, transposed (N, 3, 3: row-vector ENU @ it is
        NED), and NED origins (N, 3), stacked once and reused while the streamed vehicles and
        their frames stay the same."""
        cached = self._stack
        if (cached is not None and cached[0] == ids
                and all(map(operator.is_, frames, cached[1]))):
            return cached[2], cached[3]
        rot = np.array([f.ned_from_enu.T for f in frames])
        origin = np.array([f.origin_enu_m for f in frames])
        self._stack = (ids, frames, rot, origin)
        return rot, origin

    def _partition_due(self, now_s: float, members: list[int]) -> bool:
        """Attitude form: partition at control.rate_hz, or at once when the members change."""
        ids = tuple(members)
        period = 1.0 / self.mission.control.rate_hz
        if (self._partition_s is not None and ids == self._partition_ids
                and now_s - self._partition_s < period - 1e-6):
            return False
        self._partition_s, self._partition_ids = now_s, ids
        return True

    def _stream_attitude(self, now_s: float, t_task_s: float, stream: list[int],
                         boot_ms: int) -> list[int]:
        """SET_ATTITUDE_TARGET from the tracking law for every streamed vehicle whose position,
        velocity and attitude are known; returns the others (they get a position hold), and
        those whose attitude setpoint was not finite (they are landed: `_fault_vehicle`)."""
        assert self.tracker is not None
        fleet, tracker = self.fleet, self.tracker
        ids, pos, vel, rot, rest = [], [], [], [], []
        for sid in stream:
            v = fleet.vehicles[sid]
            p, u, r = v.pos_enu_m, v.vel_enu_m_s, v.rot_enu_flu
            if v.frame is None or p is None or u is None or r is None:
                rest.append(sid)
                continue
            if not tracker.has_target(sid) and sid not in self._hold_m:
                self._hold_m[sid] = p
            elif tracker.has_target(sid):
                self._hold_m.pop(sid, None)
            ids.append(sid)
            pos.append(p)
            vel.append(u)
            rot.append(r)
        if not ids:
            return rest
        out = tracker.commands(t_task_s, ids, np.array(pos), np.array(vel), np.array(rot),
                               self._hold_m)
        att = np.array([ac.rot_enu_flu for ac in out]).reshape(-1, 3, 3)
        thrust = np.array([ac.thrust_norm for ac in out], dtype=float)
        ok = np.isfinite(att).all(axis=(1, 2)) & np.isfinite(thrust)
        if not ok.all():
            for k in np.flatnonzero(~ok):
                self._fault_vehicle(now_s, ids[k], f"non-finite attitude setpoint (attitude "
                                    f"{att[k].tolist()}, thrust {thrust[k]})")
                rest.append(ids[k])
            ids = [sid for sid, good in zip(ids, ok.tolist(), strict=True) if good]
            att, thrust = att[ok], thrust[ok]
            if not ids:
                return rest
        frames = [fleet.vehicles[sid].frame for sid in ids]
        sps = attitude_setpoints(frames, att, thrust)  # type: ignore[arg-type]
        for sid, sp in zip(ids, sps, strict=True):
            fleet.send(sid, encode_setpoint(sp, sid, 1, boot_ms))
        self.stats.setpoints += len(ids)
        return rest
