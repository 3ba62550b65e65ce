"""A survey flown by the session over fake PX4s (real MAVLink bytes, explicit clock): a vehicle
lost mid-survey is re-planned for (F held meanwhile), the run ends when the re-planned path is
flown rather than at a fixed duration, and the footprints still cover the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fake_px4 import FakePx4, run_session, spawn_origin

from gcs_swarm.coordinator.phases import Phase
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mission.domain import SurveyTask
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.metrics import survey_coverage_fraction
from gcs_swarm.survey.replanner import InlineExecutor

MISSION = Path(__file__).parents[2] / "missions/examples/rectangular-plot.yaml"
KILL_AT_TASK_S = 50.0


def _fleet(mission) -> list[FakePx4]:
    assert mission.origin is not None
    return [FakePx4(i + 1, spawn_origin(mission.origin, p))
            for i, p in enumerate(mission.vehicles.initial_positions_m)]


def _covered(session: CoordinatorSession) -> float:
    task = session.mission.task
    assert isinstance(task, SurveyTask)
    pos = np.array([r.pos_m for r in session.stats.rows])
    return survey_coverage_fraction(task, pos[np.abs(pos[:, 2] - task.altitude_m) <= 0.5])


def test_survey_ends_with_its_path_not_at_the_duration() -> None:
    mission = load_mission(MISSION)
    session = CoordinatorSession(mission, replan_executor=InlineExecutor())
    run_session(session, _fleet(mission), 400.0)
    ph = session.phases
    assert ph.phase is Phase.DONE and ph.exit_code == 0
    end_s = session.loop.task_end_s
    assert end_s is not None and end_s < mission.duration_s - 60.0  # 145 s of a 240 s budget
    ended = next(e.t_s for e in ph.events if e.text == "phase end")
    assert ph.task_time_s(ended) == pytest.approx(end_s + ph.config.survey_settle_s, abs=0.1)
    assert _covered(session) >= 0.995


def test_vehicle_lost_mid_survey_is_replanned_and_the_field_still_covered() -> None:
    mission = load_mission(MISSION)
    session = CoordinatorSession(mission, replan_executor=InlineExecutor())
    vehicles = _fleet(mission)
    planned_end_s = session.loop.task_end_s
    assert planned_end_s is not None

    def kill(t: float) -> None:
        ph = session.phases
        if ph.phase is Phase.RUN and ph.task_time_s(t) >= KILL_AT_TASK_S:
            vehicles[1].alive = False  # silent: dropped after the 3 s heartbeat timeout

    run_session(session, vehicles, 600.0, on_tick=kill)
    ph = session.phases
    assert ph.phase is Phase.DONE and ph.exit_code == 0, [e.text for e in ph.events]
    assert ph.lost_ids == [2]
    notes = [e.text for e in ph.events if "re-planned for 2 vehicles" in e.text]
    assert len(notes) == 1
    replanner = session.loop.replanner
    assert replanner is not None and len(replanner.replans) == 1
    # re-planned as the loss is detected: 3 s after its last 1 Hz heartbeat
    assert KILL_AT_TASK_S + 2.0 <= replanner.replans[0].requested_s <= KILL_AT_TASK_S + 3.1
    end_s = session.loop.task_end_s
    assert end_s is not None and end_s > planned_end_s  # the narrower team needs longer
    assert ph.deadline_s == pytest.approx(mission.duration_s + end_s - planned_end_s)
    assert _covered(session) >= 0.995
