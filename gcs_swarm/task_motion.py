"""Build F(t) for a mission task.

This sits above both `gcs_swarm.coverage` (the paper's motions: static, swept, waypoint path)
and `gcs_swarm.survey` (a planned survey's F(t), built from coverage's motions), so that
neither of those two packages imports the other's way (import-linter holds the layers).
"""

from __future__ import annotations

from gcs_swarm.coverage.motion import RegionMotion, StaticRegion, WaypointPath
from gcs_swarm.coverage.sweep import SweepMotion
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.domain import BarrierTask, PathTask, SurveyTask, SweepTask, Task


def motion_for(task: Task, n_vehicles: int | None = None) -> RegionMotion:
    """The region motion of a task: static barrier, swept cross-section, waypoint path, or
    a planned survey (`gcs_swarm.survey.planner`), whose F(t) width depends on the team size
    ``n_vehicles`` (required for a survey, ignored otherwise)."""
    if isinstance(task, BarrierTask):
        return StaticRegion(PlanarRegion(task.vertices_m))
    if isinstance(task, SweepTask):
        return SweepMotion(task)
    if isinstance(task, PathTask):
        return WaypointPath(
            PlanarRegion(task.vertices_m), task.waypoints_m, task.speed_m_s, task.max_accel_m_s2
        )
    if isinstance(task, SurveyTask):
        if n_vehicles is None:
            raise ValueError("a survey's F(t) depends on the team size: pass n_vehicles")
        from gcs_swarm.survey.planner import plan_survey  # shapely planning: load on use

        return plan_survey(task, n_vehicles).motion
    raise TypeError(f"unknown task type {type(task).__name__}")
