"""One coordinator run, sans-IO: fleet + phase machine + control tick + setpoint encoding.

``handle(msg, now_s, source)`` for every decoded packet in; ``tick(now_s)`` at the control
rate returns every (target system id, message) to send: command (re)tries, parameter reads,
and one setpoint per streamed vehicle. The asyncio app (`gcs_swarm.fly`) only moves bytes
and owns the clock.
"""

from __future__ import annotations

import struct
from collections.abc import Hashable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from gcs_swarm.mavlink.dialect import MAVLinkMessage, mavlink2
from gcs_swarm.mission.domain import Mission
from gcs_swarm.vehicles.fleet import Fleet, Outgoing
from gcs_swarm.vehicles.setpoints import (
    attitude_setpoints,
    encode_ned_batch,
    encode_setpoint,
)

from .attitude import ATTITUDE_RATE_HZ, X500_THRUST, AttitudeTracker, ThrustModel
from .loop import ControlLoop, TickCommand
from .phases import MissionPhases, Phase, PhaseConfig

FloatArray = NDArray[np.float64]
_ZERO3 = np.zeros(3)
GCS_SYSTEM_ID = 245  # MAVSDK's own GCS id: PX4 and MAVSDK-based tools accept it
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
MAV_CMD_INJECT_FAILURE = 420
FAILURE_UNIT_MOTOR, FAILURE_UNIT_MAVLINK_SIGNAL, FAILURE_TYPE_OFF = 101, 105, 1
MAV_PARAM_TYPE_INT32 = 6
#: SYS_FAILURE_EN is set this long (task s) before a scheduled failure
FAILURE_ARM_LEAD_S = 2.0


@dataclass
class LogRow:
    """One trajectory row (mission frame): task time, system id, position m, velocity m/s."""

    t_s: float
    sys_id: int
    pos_m: FloatArray
    vel_m_s: FloatArray


@dataclass
class SessionStats:
    """Counters the app reports."""

    ticks: int = 0
    setpoints: int = 0
    last_command: TickCommand | None = None
    #: smallest distance between two partition members over JOIN and RUN, m (telemetry)
    min_separation_m: float = float("inf")
    rows: list[LogRow] = field(default_factory=list)


class CoordinatorSession:
    """Flies one mission over a fleet of MAVLink vehicles (see module docstring)."""

    def __init__(self, mission: Mission, *, config: PhaseConfig | None = None,
                 own_system: int = GCS_SYSTEM_ID, own_component: int = GCS_COMPONENT_ID,
                 expected_ids: list[int] | None = None, start_s: float = 0.0,
                 inject_failures: bool = False, thrust_model: ThrustModel = X500_THRUST
                 ) -> None:
        """``inject_failures``: the vehicles are simulated; kill the mission's ``failures:``
        at their task times with MAV_CMD_INJECT_FAILURE (motors off, then MAVLink silent).
        Never set this for real vehicles. ``thrust_model``: mass and hover thrust of the
        vehicles (attitude form only)."""
        self.mission = mission
        self._failures = (sorted((f.at_s, f.vehicle_index + 1) for f in mission.failures)
                          if inject_failures else [])
        self._failures_enabled: set[int] = set()
        self.fleet = Fleet(own_system, own_component, mission.origin, expected_ids=expected_ids)
        self.phases = MissionPhases(mission, self.fleet, config, start_s=start_s)
        self.loop = ControlLoop(mission)
        self.stats = SessionStats()
        self._hold_m: dict[int, FloatArray] = {}
        self.tracker = (AttitudeTracker(mission, self.loop.motion, self.loop.safety,
                                        thrust_model)
                        if self.loop.form == "attitude" else None)
        self._partition_s: float | None = None
        self._partition_ids: tuple[int, ...] = ()

    @property
    def tick_rate_hz(self) -> float:
        """How often ``tick`` should be called (mission Hz): the partition rate, or the
        attitude loop's own (>= 50 Hz) in the attitude form (the partition then runs at
        ``control.rate_hz`` inside it)."""
        rate = self.mission.control.rate_hz
        return max(rate, ATTITUDE_RATE_HZ) if self.tracker is not None else rate

    def handle(self, msg: MAVLinkMessage, now_s: float, source: Hashable = None) -> None:
        """One decoded message from any link."""
        self.fleet.handle(msg, now_s, source)

    def tick(self, now_s: float) -> list[Outgoing]:
        """Advance phases, compute the control, and return everything to send now."""
        phases = self.phases
        phases.step(now_s)
        if self._failures and phases.phase is Phase.RUN:
            self._inject_failures(phases.task_time_s(now_s))
        stream = phases.stream_ids()
        if stream:
            self._stream(now_s, stream)
        self.stats.ticks += 1
        return self.fleet.take_outbox()

    def stop(self, now_s: float, reason: str) -> None:
        """Operator stop: the phase machine runs the end action, then ABORTED."""
        self.phases.stop(now_s, reason)

    @property
    def finished(self) -> bool:
        """The mission is DONE or ABORTED."""
        return self.phases.finished

    def _inject_failures(self, t_task_s: float) -> None:
        """Scheduled simulated failures whose task time has come (see ``__init__``)."""
        fleet = self.fleet
        for at_s, sid in self._failures:
            v = fleet.vehicles.get(sid)
            if v is None or sid in self._failures_enabled or t_task_s < at_s - FAILURE_ARM_LEAD_S:
                continue
            self._failures_enabled.add(sid)
            value = struct.unpack("<f", struct.pack("<i", 1))[0]  # byte-wise INT32 (PX4)
            fleet.send(sid, mavlink2.MAVLink_param_set_message(
                sid, 1, b"SYS_FAILURE_EN", value, MAV_PARAM_TYPE_INT32))
        due = [(at_s, sid) for at_s, sid in self._failures if t_task_s >= at_s]
        for at_s, sid in due:
            self._failures.remove((at_s, sid))
            v = fleet.vehicles.get(sid)
            if v is None:
                continue
            self.phases.note(f"injecting the mission's failure: vehicle {sid} killed at task "
                             f"time {at_s:g} s", "warning")
            for unit in (FAILURE_UNIT_MOTOR, FAILURE_UNIT_MAVLINK_SIGNAL):
                fleet.send(sid, mavlink2.MAVLink_command_long_message(
                    sid, 1, MAV_CMD_INJECT_FAILURE, 0, float(unit), float(FAILURE_TYPE_OFF),
                    0.0, 0.0, 0.0, 0.0, 0.0))

    def _stream(self, now_s: float, stream: list[int]) -> None:
        phases, fleet = self.phases, self.fleet
        t_task = phases.task_time_s(now_s)
        members = phases.partition_ids()
        commands: dict[int, tuple[FloatArray, FloatArray | None]] = {}
        if self.tracker is not None:
            if not members:
                self.tracker.set_targets(t_task, (), np.empty((0, 3)))
            elif not self._partition_due(now_s, members):
                members = []  # the attitude loop runs on the latest centroids in between
        if members:
            pos = {i: fleet.vehicles[i].pos_enu_m for i in members}
            cmd = self.loop.tick(t_task, {i: p for i, p in pos.items() if p is not None})
            self.stats.last_command = cmd
            if len(cmd.sys_ids) >= 2:
                d, _ = cKDTree(cmd.pos_m).query(cmd.pos_m, k=2)
                self.stats.min_separation_m = min(self.stats.min_separation_m,
                                                  float(d[:, 1].min()))
            phases.note_cvt_error(cmd.cvt_error_m())
            if self.tracker is not None:
                self.tracker.set_targets(t_task, cmd.sys_ids, cmd.centroid_m)
            for row, sid in enumerate(cmd.sys_ids):
                target = None if cmd.target_m is None else cmd.target_m[row]
                commands[sid] = (cmd.vel_m_s[row], target)
                self._hold_m.pop(sid, None)
            if phases.phase is Phase.RUN:
                for row, sid in enumerate(cmd.sys_ids):
                    vel = fleet.vehicles[sid].vel_enu_m_s
                    self.stats.rows.append(LogRow(
                        t_task, sid, cmd.pos_m[row].copy(),
                        np.zeros(3) if vel is None else vel))
        boot_ms = int(now_s * 1000.0)
        if self.tracker is not None:
            stream = self._stream_attitude(t_task, stream, boot_ms)
        self._send_trajectory_setpoints(stream, commands, boot_ms)

    def _send_trajectory_setpoints(
        self, stream: list[int], commands: dict[int, tuple[FloatArray, FloatArray | None]],
        boot_ms: int,
    ) -> None:
        """Velocity / position(+velocity) setpoints for ``stream``: the tick's command, or a
        hold-in-place for vehicles outside the partition; all frames converted in one batch."""
        fleet = self.fleet
        ids: list[int] = []
        rots, origins, vels, targets = [], [], [], []
        nan3 = np.full(3, np.nan)
        for sid in stream:
            v = fleet.vehicles[sid]
            if v.frame is None:
                continue
            if sid in commands and self.tracker is None:
                vel, target = commands[sid]
            else:
                # hold where it is: keeps the offboard signal alive without moving it
                hold = self._hold_m.get(sid)
                if hold is None and v.pos_enu_m is not None:
                    hold = self._hold_m[sid] = v.pos_enu_m
                if hold is None:
                    continue
                vel, target = _ZERO3, hold
            ids.append(sid)
            rots.append(v.frame.rot_enu_from_ned)
            origins.append(v.frame.origin_enu_m)
            vels.append(vel)
            targets.append(nan3 if target is None else target)
        if not ids:
            return
        rot = np.array(rots)  # (N, 3, 3) ENU <- NED; NED = (ENU) @ R row-wise
        vel_ned = np.einsum("nj,nji->ni", np.array(vels), rot)
        tgt = np.array(targets)
        pos_ned = None
        if not np.isnan(tgt[:, 0]).all():
            pos_ned = np.einsum("nj,nji->ni", tgt - np.array(origins), rot)
        for sid, msg in zip(ids, encode_ned_batch(ids, 1, boot_ms, vel_ned, pos_ned),
                            strict=True):
            fleet.send(sid, msg)
        self.stats.setpoints += len(ids)

    def _partition_due(self, now_s: float, members: list[int]) -> bool:
        """Attitude form: partition at control.rate_hz, or at once when the members change."""
        ids = tuple(members)
        period = 1.0 / self.mission.control.rate_hz
        if (self._partition_s is not None and ids == self._partition_ids
                and now_s - self._partition_s < period - 1e-6):
            return False
        self._partition_s, self._partition_ids = now_s, ids
        return True

    def _stream_attitude(self, t_task_s: float, stream: list[int], boot_ms: int) -> list[int]:
        """SET_ATTITUDE_TARGET from the tracking law for every streamed vehicle whose position,
        velocity and attitude are known; returns the others (they get a position hold)."""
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
        frames = [fleet.vehicles[sid].frame for sid in ids]
        sps = attitude_setpoints(frames, np.array([ac.rot_enu_flu for ac in out]),  # type: ignore[arg-type]
                                 np.array([ac.thrust_norm for ac in out]))
        for sid, sp in zip(ids, sps, strict=True):
            fleet.send(sid, encode_setpoint(sp, sid, 1, boot_ms))
        self.stats.setpoints += len(ids)
        return rest
