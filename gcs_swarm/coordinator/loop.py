"""The control tick: live vehicles' positions -> cells and centroids over F(t) -> control law
-> safety layer -> one mission-frame command per vehicle (pure; no I/O, no clock).

Vehicles come in as a mapping system id -> mission-frame ENU position. Only the vehicles the
caller passes take part in the partition, so a vehicle dropped by the phase machine (lost,
failsafe, landed, out of offboard, critical battery) is gone from the very next tick and its
neighbours' cells grow at once (the paper's case 5); passing it again re-integrates it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.coverage.control import control_input
from gcs_swarm.coverage.motion import RegionMotion, acceleration_of
from gcs_swarm.geometry.jit import warm_up
from gcs_swarm.geometry.pairs import DelaunayCache
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import Partition, partition_swarm
from gcs_swarm.mission.domain import Mission, SetpointForm, SurveyTask
from gcs_swarm.safety import SafetyLayer, SafetyReport, mission_safety
from gcs_swarm.task_motion import motion_for

if TYPE_CHECKING:
    from gcs_swarm.survey.replanner import SurveyReplanner

FloatArray = NDArray[np.float64]
Level = Literal["info", "warning", "error"]
PartitionFn = Callable[[PlanarRegion, FloatArray], Partition]

#: PX4's position loop gains, 1/s, mission ENU axes (its defaults MPC_XY_P 0.95, MPC_Z_P 1.0):
#: in OFFBOARD PX4 flies vel = gain * (target - position) + velocity feed-forward.
PX4_POSITION_GAIN_PER_S = np.array([0.95, 0.95, 1.0])
#: the position form's target is at most this far from the vehicle, m per m/s of u_max: if
#: the stream stalls, PX4's own loop then pulls at no more than about u_max
POSITION_REACH_S = 1.0


def _still_velocity(t_s: float, pts_m: FloatArray) -> FloatArray:
    """The velocity field of an F(t) that stands still (an operator pause): zero."""
    return np.zeros_like(pts_m)


def fast_partition() -> PartitionFn:
    """The coordinator's partition: masses and centroids only, each tick starting from the
    last tick's Delaunay triangulation (its own `DelaunayCache`)."""
    cache = DelaunayCache()

    def partition(region: PlanarRegion, pos_m: FloatArray) -> Partition:
        return partition_swarm(region, pos_m, want_cells=False, delaunay=cache)

    return partition


@dataclass(frozen=True)
class TickCommand:
    """The commands of one tick, rows in ``sys_ids`` order (mission frame, ENU).

    ``vel_m_s``: the safe velocity command (velocity form); the velocity feed-forward of the
    position form (with which PX4's position loop flies the law's safe command plus F(t)'s
    motion at the tick) and of the attitude form (F(t)'s velocity at the centroid);
    ``target_m``: the position target (position form: the centroid, within reach; the
    attitude form's tracked centroid), else None;
    ``centroid_m``: C_Vi over F(t).
    """

    t_s: float
    sys_ids: tuple[int, ...]
    pos_m: FloatArray
    centroid_m: FloatArray
    vel_m_s: FloatArray
    target_m: FloatArray | None
    safety: SafetyReport
    #: the acceleration feed-forward of the velocity and position forms (F(t)'s at the
    #: centroid), else None
    acc_m_s2: FloatArray | None = None

    def cvt_error_m(self) -> float:
        """Mean |C_Vi - p_i| over the vehicles of this tick, m."""
        if not self.sys_ids:
            return 0.0
        return float(np.linalg.norm(self.centroid_m - self.pos_m, axis=1).mean())


class ControlLoop:
    """Runs the coverage control of one mission, one tick at a time.

    A survey's F(t) is re-planned whenever the number of vehicles in the partition changes
    (`SurveyReplanner`; on ``replan_executor``, by default a worker process, F held meanwhile).
    """

    def __init__(
        self,
        mission: Mission,
        *,
        motion: RegionMotion | None = None,
        safety: SafetyLayer | None = None,
        partition: PartitionFn | None = None,
        form: SetpointForm | None = None,
        replan_executor: Executor | None = None,
    ) -> None:
        self.mission = mission
        self.replanner: SurveyReplanner | None = None
        if motion is None and isinstance(mission.task, SurveyTask):
            # shapely planning: load on use
            from gcs_swarm.survey.mission_plan import plan_for_mission
            from gcs_swarm.survey.replanner import SurveyReplanner, worker_process

            plan = plan_for_mission(mission)
            self.replanner = SurveyReplanner(
                plan, replan_executor if replan_executor is not None else worker_process())
            motion = self.replanner.motion
        self.motion = motion if motion is not None else motion_for(
            mission.task, n_vehicles=mission.vehicles.count)
        self._notes: list[tuple[Level, str]] = []
        # the same layer `simulate` flies (gcs_swarm.safety: one model in both)
        self.safety = safety if safety is not None else mission_safety(mission, self.motion)
        self.form: SetpointForm = form if form is not None else mission.control.setpoint
        self._partition = partition if partition is not None else fast_partition()
        warm_up()  # compile or load the partition kernels now, never in a control tick

    @property
    def task_end_s(self) -> float | None:
        """Task time at which F(t) stops for good (None: never, or a re-plan is pending)."""
        return self.motion.end_s

    def take_notes(self) -> list[tuple[Level, str]]:
        """(level, text) of what the loop did that the operator should see since last asked
        (survey re-plans)."""
        notes, self._notes = self._notes, []
        return notes

    def close(self) -> None:
        """Release the re-planning worker, if any."""
        if self.replanner is not None:
            self.replanner.close()

    def _follow_team(self, t_s: float, n_members: int) -> None:
        """A survey's F(t) for the team of this tick (section 6.2)."""
        assert self.replanner is not None
        was_replanning = self.replanner.replanning
        errors = len(self.replanner.errors)
        plan = self.replanner.update(t_s, n_members)
        if self.replanner.replanning and not was_replanning:
            self._notes.append(("warning", f"team of {n_members}: holding F(t) at task "
                                f"{t_s:.1f} s while the rest of the survey is re-planned"))
        if plan is not None:
            self._notes.append(("info", f"survey re-planned for {plan.n_vehicles} vehicles: "
                                f"{len(plan.lanes)} lanes, {plan.path_length_m:.0f} m, "
                                f"ends at task {self.motion.end_s or 0.0:.0f} s"))
        self._notes.extend(("error", e) for e in self.replanner.errors[errors:])

    def yaw_enu_rad(self) -> float:
        """The heading every vehicle is commanded to hold, mission ENU rad (0 east, + ccw):
        the mission's ``control.heading``, else a survey's lane heading (its current plan's),
        else north (where PX4 spawns; the coverage metric's north-up footprint)."""
        heading_deg = self.mission.control.heading_deg
        if heading_deg is None and self.replanner is not None:
            heading_deg = self.replanner.plan.heading_deg
        return math.pi / 2 - math.radians(heading_deg or 0.0)

    def tick(self, t_s: float, pos_m_by_id: Mapping[int, FloatArray], *,
             team_size: int | None = None, held: bool = False) -> TickCommand:
        """Commands for the given vehicles at task time ``t_s`` (F(t) = region_at(t_s)).
        ``team_size``: the members a survey is planned for, when some sit this tick out
        (stale telemetry); default the vehicles given. ``held``: F(t) stands still at
        ``t_s`` (an operator pause): no feed-forward of its motion."""
        ids = tuple(sorted(pos_m_by_id))
        if not ids:
            empty = np.empty((0, 3))
            none = np.empty(0, dtype=np.int64)
            return TickCommand(t_s, ids, empty, empty, empty, None,
                               SafetyReport(none, none, none))
        pos = np.array([pos_m_by_id[i] for i in ids], dtype=float).reshape(-1, 3)
        if self.replanner is not None:
            self._follow_team(t_s, len(ids) if team_size is None else team_size)
        region = self.motion.region_at(t_s)
        part = self._partition(region, pos)
        motion_vel = _still_velocity if held else self.motion.velocity_of
        centroid = np.asarray(part.centroid_world_m, dtype=float)
        ctl = self.mission.control
        if self.form == "attitude":
            # the tracking law (coordinator.attitude) follows the centroid itself: the
            # velocity is F(t)'s there (its feed-forward), the target the centroid
            ff = motion_vel(t_s, centroid)
            vel, report = self.safety.apply(pos, ff)
            target = self.safety.clamp_position(centroid)
            return TickCommand(t_s, ids, pos, centroid, vel, target, report)
        if self.form == "position":
            # PX4 flies gain * (target - p) + feed-forward: with the centroid as target, the
            # feed-forward is what makes that the law's safe command plus F(t)'s motion at
            # the centroid, so PX4's loop tracks C between ticks at the law's strength
            u = (control_input(ctl, centroid, pos, self.mission.vehicles.comm_range_m)
                 + motion_vel(t_s, centroid))
            vel, report = self.safety.apply(pos, u)
            step = centroid - pos
            reach = self.mission.vehicles.max_speed_m_s * POSITION_REACH_S
            dist = np.linalg.norm(step, axis=1, keepdims=True)
            step = step * np.minimum(1.0, reach / np.maximum(dist, 1e-12))
            target = self.safety.clamp_position(pos + step)
            ff = vel - PX4_POSITION_GAIN_PER_S * (target - pos)
            acc = (np.zeros_like(centroid) if held  # F(t)'s, for PX4's velocity loop
                   else acceleration_of(self.motion, t_s, centroid))
            return TickCommand(t_s, ids, pos, centroid, ff, target, report, acc)
        u = control_input(ctl, centroid, pos, self.mission.vehicles.comm_range_m)
        vel, report = self.safety.apply(pos, u)
        # the paper's law as the velocity; F(t)'s acceleration at the centroid as PX4's
        # acceleration feed-forward (its velocity loop adds it to its own output)
        acc = np.zeros_like(centroid) if held else acceleration_of(self.motion, t_s, centroid)
        return TickCommand(t_s, ids, pos, centroid, vel, None, report, acc)
