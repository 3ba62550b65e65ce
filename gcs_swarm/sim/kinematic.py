"""In-process kinematic simulation of eq. 10 (p-dot = u), no MAVLink.

Fixed step dt = 1 / control.rate_hz; the control input is held over each step (what a
digital controller does), so p(t + dt) = p(t) + u dt exactly. Deterministic: the only
randomness is the mission's seeded start positions.

Every input passes through the safety layer `fly` uses (`gcs_swarm.safety.mission_safety`,
built from the mission as the coordinator's control tick builds it): separation guard,
geofence, then the clamp to u_max = vehicles.max_speed, so the two fly one model. The paper's
own model (section 6.1: eq. 10 with eq. 11's u_max and nothing else) is `paper_model`.

Survey tasks start with a join phase, as `fly` does: F(t) is held at F(0) until the team has
joined it (mean |C_Vi - p_i| <= JOIN_TOLERANCE_M, or JOIN_TIMEOUT_S has passed), and only then
does the task clock start; the mission's duration and failure times count on that clock. The
paper's cases (barrier, sweep, path) start their task clock at t = 0 as in the paper.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.coverage.control import control_input
from gcs_swarm.coverage.cost import locational_cost
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import Partition, partition_swarm
from gcs_swarm.mission.domain import Mission, SurveyTask
from gcs_swarm.safety import SafetyLayer, mission_safety
from gcs_swarm.survey.schedule import survey_schedule
from gcs_swarm.task_motion import motion_for

FloatArray = NDArray[np.float64]

JOIN_TOLERANCE_M = 0.5  # the coordinator's join_tolerance_m: mean |C_Vi - p_i| to start
JOIN_TIMEOUT_S = 60.0  # the coordinator's join_timeout_s


@dataclass(frozen=True)
class HeldStart:
    """A motion on the simulation clock whose task clock starts at ``task_start_s``.

    F(t) = base F(0) before the start, base F(t - task_start_s) after it.
    """

    base: RegionMotion
    task_start_s: float

    @property
    def max_speed_m_s(self) -> float:
        return self.base.max_speed_m_s

    @property
    def end_s(self) -> float | None:
        end = self.base.end_s
        return None if end is None else end + self.task_start_s

    def region_at(self, t_s: float) -> PlanarRegion:
        return self.base.region_at(max(t_s - self.task_start_s, 0.0))

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        if t_s < self.task_start_s:
            return np.zeros((len(np.atleast_2d(np.asarray(pts_m, dtype=float))), 3))
        return self.base.velocity_of(t_s - self.task_start_s, pts_m)


@dataclass(frozen=True)
class Snapshot:
    """The partition at one instant, for figure-10-style plots."""

    t_s: float
    region: PlanarRegion
    alive_index: NDArray[np.int64]
    partition: Partition


@dataclass
class SimulationResult:
    """Everything a run produced, one row per control tick.

    t_s (T,), pos_m (T, N, 3), vel_m_s (T, N, 3) (the input u applied from t on),
    centroid_m (T, N, 3) (NaN for lost vehicles), alive (T, N), cost (T,) eq. 8 over live
    vehicles, regions (T,) F(t) per tick. ``task_start_s`` is when the task clock started
    (after the join phase of a survey, else 0); ``motion`` is on the simulation clock.
    ``safety``: the layer every input went through; ``separation_limited`` (T, N): which
    vehicles' inputs its separation guard cut at each tick.
    """

    mission: Mission
    motion: RegionMotion
    t_s: FloatArray
    pos_m: FloatArray
    vel_m_s: FloatArray
    centroid_m: FloatArray
    alive: NDArray[np.bool_]
    cost: FloatArray
    regions: list[PlanarRegion]
    snapshots: list[Snapshot] = field(default_factory=list)
    completed: bool = True
    task_start_s: float = 0.0
    safety: SafetyLayer | None = None
    separation_limited: NDArray[np.bool_] | None = None


def paper_model(mission: Mission) -> SafetyLayer:
    """The paper's simulation model (section 6.1): only u_max (eq. 11, vehicles.max_speed)
    on the law's input; no separation guard, no geofence."""
    return SafetyLayer(max_speed_m_s=mission.vehicles.max_speed_m_s, stop_distance_m=None)


def simulate(
    mission: Mission,
    *,
    on_progress: Callable[[float], None] | None = None,
    snapshot_times_s: Sequence[float] = (),
    safety: SafetyLayer | None = None,
) -> SimulationResult:
    """Fly the mission's team with eq. 10 until the task is over on the task clock.

    The task is over after duration_s, or for a survey, as in `fly`, when `survey_schedule`
    says: once F(t) has flown its (re-)planned path, at the latest at the deadline. Failures
    in the mission (``failures``) remove a vehicle from the partition at their task time; its
    neighbours re-partition at the next tick (the paper's case 5); a survey is then re-planned
    for the smaller team (`replan_remaining`: the rest of the field with a narrower F(t) from
    where F is). A survey first joins F(0) (see the module docstring), so its log is longer
    than its task by the join. ``safety``: the layer the inputs pass through (default the
    mission's, `mission_safety`, exactly as `fly`'s control tick builds it).
    """
    dt = 1.0 / mission.control.rate_hz
    joins = isinstance(mission.task, SurveyTask)
    n = mission.vehicles.count
    replanner = None
    motion: RegionMotion
    if isinstance(mission.task, SurveyTask):
        # shapely planning: load on use
        from gcs_swarm.survey.mission_plan import plan_for_mission
        from gcs_swarm.survey.replanner import SurveyReplanner

        replanner = SurveyReplanner(plan_for_mission(mission))  # re-plans in the same tick
        motion = replanner.motion
    else:
        motion = motion_for(mission.task, n_vehicles=n)
    if safety is None:
        safety = mission_safety(mission, motion)
    planned_end_s = motion.end_s
    pos = np.array(mission.vehicles.initial_positions_m, dtype=float)
    alive = np.ones(n, dtype=bool)
    kills = sorted((f.at_s, f.vehicle_index) for f in mission.failures)
    pending_snaps = sorted(snapshot_times_s)
    start_k: int | None = None if joins else 0  # tick at which the task clock starts
    task_steps = round(mission.duration_s / dt)  # the task's length, in ticks

    t_log: list[float] = []
    pos_log: list[FloatArray] = []
    vel_log: list[FloatArray] = []
    cen_log: list[FloatArray] = []
    alive_log: list[NDArray[np.bool_]] = []
    limited_log: list[NDArray[np.bool_]] = []
    cost_log: list[float] = []
    regions: list[PlanarRegion] = []
    snapshots: list[Snapshot] = []
    join_steps = round(JOIN_TIMEOUT_S / dt) if joins else 0

    k = 0
    while True:
        t = k * dt
        task_t = 0.0 if start_k is None else (k - start_k) * dt
        while kills and start_k is not None and kills[0][0] <= task_t + 1e-9:
            alive[kills.pop(0)[1]] = False
            if replanner is not None:  # section 6.2: F(t) for the smaller team
                replanner.update(task_t, int(alive.sum()))
                task_steps = _survey_steps(mission, motion, planned_end_s, dt)
        live = np.flatnonzero(alive)
        region = motion.region_at(task_t)
        regions.append(region)
        t_log.append(t)
        alive_log.append(alive.copy())
        pos_log.append(pos)
        vel = np.zeros((n, 3))
        cen = np.full((n, 3), np.nan)
        limited = np.zeros(n, dtype=bool)
        vel_log.append(vel)
        limited_log.append(limited)
        cen_log.append(cen)
        if replanner is not None and start_k is not None and k == start_k:
            task_steps = _survey_steps(mission, motion, planned_end_s, dt)
        last = start_k is not None and k - start_k >= task_steps
        if len(live) == 0:
            cost_log.append(0.0)
            if last:
                break
            if start_k is None:
                start_k = k + 1
            k += 1
            continue
        part = partition_swarm(region, pos[live], want_cells=True)
        cen[live] = part.centroid_world_m
        offplane = region.to_b(pos[live])[:, 2]
        cost_log.append(locational_cost(part.cell_vertices_b, part.projected_b, offplane))
        while pending_snaps and start_k is not None and pending_snaps[0] <= task_t + 1e-9:
            pending_snaps.pop(0)
            snapshots.append(Snapshot(t, region, live, part))
        # fly's velocity form: the law's input through the safety layer (its last stage
        # clamps to u_max of eq. 11: the laws alone, linear and repulsive, can ask for more)
        u, report = safety.apply(pos[live], control_input(
            mission.control, part.centroid_world_m, pos[live], mission.vehicles.comm_range_m))
        vel[live] = u
        limited[live[report.separation_limited]] = True
        if start_k is None:
            err = np.linalg.norm(part.centroid_world_m - pos[live], axis=1)
            if float(err.mean()) <= JOIN_TOLERANCE_M or k >= join_steps:
                start_k = k + 1  # the task clock starts with the next tick
        if last:
            break
        pos = pos.copy()
        pos[live] += u * dt
        if on_progress is not None:
            done = 0 if start_k is None else k - start_k
            on_progress(min(max(done, 0) / max(task_steps, 1), 1.0))
        k += 1
    if on_progress is not None:
        on_progress(1.0)
    ticks = k + 1
    task_start_s = (start_k if start_k is not None else ticks) * dt
    timed = HeldStart(motion, task_start_s) if joins else motion
    end = motion.end_s
    task_s = (ticks - 1 - (start_k or 0)) * dt
    completed = bool(alive.any()) and (end is None or end <= task_s + 1e-9)
    return SimulationResult(
        mission=mission,
        motion=timed,
        t_s=np.array(t_log),
        pos_m=np.array(pos_log).reshape(ticks, n, 3),
        vel_m_s=np.array(vel_log).reshape(ticks, n, 3),
        centroid_m=np.array(cen_log).reshape(ticks, n, 3),
        alive=np.array(alive_log).reshape(ticks, n),
        cost=np.array(cost_log),
        regions=regions,
        snapshots=snapshots,
        completed=completed,
        task_start_s=task_start_s,
        safety=safety,
        separation_limited=np.array(limited_log).reshape(ticks, n),
    )


def _survey_steps(mission: Mission, motion: RegionMotion, planned_end_s: float | None,
                  dt: float) -> int:
    """Ticks of a survey's task (`survey_schedule`, as the coordinator's phases use it)."""
    end = motion.end_s
    if end is None or planned_end_s is None:
        return round(mission.duration_s / dt)
    return round(min(survey_schedule(mission.duration_s, planned_end_s, end)) / dt)
