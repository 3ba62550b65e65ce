"""The one survey plan of a mission, the same for every command: `plan` draws it, `simulate`
and `fly` fly it."""

from __future__ import annotations

import numpy as np

from gcs_swarm.mission.domain import Mission, SurveyTask

from .planner import SurveyPlan, plan_survey


def plan_for_mission(mission: Mission) -> SurveyPlan:
    """The survey for the mission's whole team, starting at the lane end nearest the team's
    start positions (their centroid), so that the join to F(0) is short."""
    task = mission.task
    if not isinstance(task, SurveyTask):
        raise TypeError(f"a survey plan needs a survey task, not a {type(task).__name__}")
    starts = np.asarray(mission.vehicles.initial_positions_m, dtype=float)
    return plan_survey(task, mission.vehicles.count, start_near_m=starts[:, :2].mean(axis=0))
