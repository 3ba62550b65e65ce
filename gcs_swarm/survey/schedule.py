"""When a survey's task is over, shared by `fly`'s phases and the kinematic `simulate`.

A survey is done once F(t) has flown its (re-)planned path and the vehicles, which lag F a
little, have caught up (SURVEY_SETTLE_S); the mission's ``duration`` is the deadline, moved later
by as much as re-plans moved the path's end.
"""

from __future__ import annotations

SURVEY_SETTLE_S = 5.0


def survey_schedule(duration_s: float, planned_end_s: float, end_s: float,
                    settle_s: float = SURVEY_SETTLE_S) -> tuple[float, float]:
    """(done_at_s, deadline_s), task seconds: the survey is complete at ``done_at_s`` (F's
    current end ``end_s`` plus the settle) and is given up at ``deadline_s`` (``duration_s``
    plus how much later ``end_s`` is than the first plan's ``planned_end_s``)."""
    return end_s + settle_s, duration_s + max(0.0, end_s - planned_end_s)
