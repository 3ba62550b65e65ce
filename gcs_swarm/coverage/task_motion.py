"""Build F(t) for a mission task."""

from __future__ import annotations

from gcs_swarm.coverage.motion import RegionMotion, StaticRegion, WaypointPath
from gcs_swarm.coverage.sweep import SweepMotion
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.domain import BarrierTask, PathTask, SweepTask, Task


def motion_for(task: Task) -> RegionMotion:
    """The region motion of a task: static barrier, swept cross-section, or waypoint path."""
    if isinstance(task, BarrierTask):
        return StaticRegion(PlanarRegion(task.vertices_m))
    if isinstance(task, SweepTask):
        return SweepMotion(task)
    if isinstance(task, PathTask):
        return WaypointPath(
            PlanarRegion(task.vertices_m), task.waypoints_m, task.speed_m_s, task.max_accel_m_s2
        )
    raise TypeError(f"unknown task type {type(task).__name__}")
