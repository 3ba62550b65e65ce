"""In-process kinematic simulation of eq. 10 (p-dot = u), no MAVLink.

Fixed step dt = 1 / control.rate_hz; the control input is held over each step (what a
digital controller does), so p(t + dt) = p(t) + u dt exactly. Deterministic: the only
randomness is the mission's seeded start positions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.coverage.control import bounded_law, linear_law, repulsive_law
from gcs_swarm.coverage.cost import locational_cost
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.coverage.task_motion import motion_for
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import Partition, partition_swarm
from gcs_swarm.mission.domain import ControlConfig, Mission

FloatArray = NDArray[np.float64]


def control_input(
    control: ControlConfig, centroid_m: FloatArray, pos_m: FloatArray, comm_range_m: float
) -> FloatArray:
    """u_i of the configured law (eq. 16, 17 or 37) for every vehicle, (N, 3) m/s."""
    if control.law == "linear":
        return linear_law(centroid_m, pos_m, control.gain_diag)
    if control.law == "bounded":
        return bounded_law(centroid_m, pos_m, control.gain_diag, control.gamma)
    return repulsive_law(
        centroid_m,
        pos_m,
        control.gain_diag,
        control.gamma,
        control.repulsion_gain_diag,
        control.repulsion_distance_m,
        comm_range_m,
    )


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
    vehicles, regions (T,) F(t) per tick.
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


def simulate(
    mission: Mission,
    *,
    on_progress: Callable[[float], None] | None = None,
    snapshot_times_s: Sequence[float] = (),
) -> SimulationResult:
    """Fly the mission's team with eq. 10 from t = 0 to duration_s.

    Failures in the mission (``failures``) remove a vehicle from the partition at their time;
    its neighbours re-partition at the next tick (the paper's case 5).
    """
    dt = 1.0 / mission.control.rate_hz
    steps = round(mission.duration_s / dt)
    n = mission.vehicles.count
    motion = motion_for(mission.task, n_vehicles=n)
    pos = np.array(mission.vehicles.initial_positions_m, dtype=float)
    alive = np.ones(n, dtype=bool)
    kills = sorted((f.at_s, f.vehicle_index) for f in mission.failures)
    pending_snaps = sorted(snapshot_times_s)

    t_log = np.empty(steps + 1)
    pos_log = np.empty((steps + 1, n, 3))
    vel_log = np.zeros((steps + 1, n, 3))
    cen_log = np.full((steps + 1, n, 3), np.nan)
    alive_log = np.empty((steps + 1, n), dtype=bool)
    cost_log = np.empty(steps + 1)
    regions: list[PlanarRegion] = []
    snapshots: list[Snapshot] = []

    for k in range(steps + 1):
        t = k * dt
        while kills and kills[0][0] <= t + 1e-9:
            alive[kills.pop(0)[1]] = False
        live = np.flatnonzero(alive)
        region = motion.region_at(t)
        regions.append(region)
        t_log[k], alive_log[k], pos_log[k] = t, alive, pos
        if len(live) == 0:
            cost_log[k] = 0.0
            continue
        part = partition_swarm(region, pos[live], want_cells=True)
        cen_log[k, live] = part.centroid_world_m
        offplane = region.to_b(pos[live])[:, 2]
        cost_log[k] = locational_cost(part.cell_vertices_b, part.projected_b, offplane)
        while pending_snaps and pending_snaps[0] <= t + 1e-9:
            pending_snaps.pop(0)
            snapshots.append(Snapshot(t, region, live, part))
        u = control_input(
            mission.control, part.centroid_world_m, pos[live], mission.vehicles.comm_range_m
        )
        vel_log[k, live] = u
        if k == steps:
            break
        pos = pos.copy()
        pos[live] += u * dt
        if on_progress is not None:
            on_progress(t / mission.duration_s)
    if on_progress is not None:
        on_progress(1.0)
    end = motion.end_s
    completed = bool(alive.any()) and (end is None or end <= mission.duration_s + 1e-9)
    return SimulationResult(
        mission=mission,
        motion=motion,
        t_s=t_log,
        pos_m=pos_log,
        vel_m_s=vel_log,
        centroid_m=cen_log,
        alive=alive_log,
        cost=cost_log,
        regions=regions,
        snapshots=snapshots,
        completed=completed,
    )
