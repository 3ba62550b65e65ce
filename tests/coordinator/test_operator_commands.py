"""Operator commands (`coordinator.operator`) against in-memory fake PX4s on virtual time:
pause holds F(t) and the vehicles, resume completes the task; one vehicle landed while the
others fly on and re-partition; refusals while unsafe; land all."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fake_px4 import FakePx4, run_session, spawn_origin
from test_session_fake_px4 import ORIGIN, _mission

from gcs_swarm.coordinator.operator import OperatorCommand
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession
from gcs_swarm.mission.domain import PathTask, frozen_array

DURATION_S = 30.0
PAUSE_AT_TASK_S = 8.0
PAUSE_S = 20.0  # the hold
#: the issue's bound on how far a vehicle may move while the task is paused
HOLD_TOL_M = 0.5
#: settling once F(t) stops: the law's gain is 1.5 /s (the fixture's), so 5 s is 7.5 time
#: constants of closing the lag behind the moving centroid
SETTLE_S = 5.0


def _moving_fleet(n: int = 3, form: str = "velocity"
                  ) -> tuple[CoordinatorSession, list[FakePx4]]:
    """The fake-PX4 mission with F(t) moving: the 12 x 12 m square at z = 2 m translated 30 m
    east at 1 m/s; setpoints of ``form``."""
    mission, start = _mission(n)
    task = PathTask(frozen_array([[0, 0, 2], [12, 0, 2], [12, 12, 2], [0, 12, 2]]),
                    frozen_array([[0, 0, 2], [30, 0, 2]]), speed_m_s=1.0)
    control = dataclasses.replace(mission.control, setpoint=form)
    mission = dataclasses.replace(mission, task=task, duration_s=DURATION_S, control=control)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p)) for i, p in enumerate(start)]
    return CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0)), vehicles


@pytest.mark.parametrize("form", ["velocity", "position"])
def test_pause_holds_f_and_every_vehicle_then_resume_completes_the_task(form: str) -> None:
    """(The position form's feed-forward carries F(t)'s motion: held, it has none.)"""
    session, vehicles = _moving_fleet(form=form)
    ph = session.phases
    paused_at: list[float] = []
    held: list[tuple[float, float, np.ndarray]] = []  # (mission s, task s, positions)

    def operator(t: float) -> None:
        if ph.phase is not Phase.RUN:
            return
        if not paused_at and ph.task_time_s(t) >= PAUSE_AT_TASK_S:
            assert session.operator_command(t, OperatorCommand("pause")).accepted
            paused_at.append(t)
        elif paused_at and ph.paused:
            held.append((t, ph.task_time_s(t), np.array([v.enu_in(ORIGIN) for v in vehicles])))
            if t - paused_at[0] >= PAUSE_S:
                assert session.operator_command(t, OperatorCommand("resume")).accepted

    run_session(session, vehicles, 300.0, operator)
    assert ph.phase is Phase.DONE and ph.exit_code == 0 and ph.completed
    # F(t) held: task time stood still for the whole pause
    task_s = np.array([h[1] for h in held])
    assert np.ptp(task_s) == 0.0 and held[-1][0] - held[0][0] >= PAUSE_S - 0.1
    settled = np.array([h[2] for h in held if h[0] - paused_at[0] >= SETTLE_S])
    drift_m = np.linalg.norm(settled - settled[0], axis=2).max()
    assert drift_m <= HOLD_TOL_M
    # the task then ran its full duration: resumed, not cut short by the pause
    last_row_t = max(r.t_s for r in session.stats.rows)
    assert last_row_t >= DURATION_S - 0.1
    texts = [e.text for e in ph.events]
    assert any(t.startswith("operator: task paused at task 8.0 s") for t in texts)
    assert any(t.startswith("operator: task resumed at task 8.0 s") for t in texts)


def test_one_vehicle_landed_by_the_operator_the_others_finish() -> None:
    session, vehicles = _moving_fleet()
    ph = session.phases
    sent: list[float] = []

    def operator(t: float) -> None:
        if ph.phase is Phase.RUN and not sent and ph.task_time_s(t) >= 5.0:
            reply = session.operator_command(t, OperatorCommand("land", 2))
            assert reply.accepted, reply.text
            sent.append(t)

    run_session(session, vehicles, 300.0, operator)
    assert ph.phase is Phase.DONE and ph.exit_code == 0 and ph.completed
    assert ph.lost_ids == []  # landed on purpose, not lost
    assert not vehicles[1].armed and vehicles[1].pos_ned[2] == 0.0
    assert [m.command for m in vehicles[1].received
            if m.get_type() == "COMMAND_LONG"].count(21) >= 1  # MAV_CMD_NAV_LAND
    # vehicles 1 and 3 flew the task to its end, vehicle 2 none of it after the command
    last_t = {sid: max(r.t_s for r in session.stats.rows if r.sys_id == sid) for sid in (1, 2, 3)}
    assert last_t[2] <= 5.0 + 0.1 and min(last_t[1], last_t[3]) >= DURATION_S - 0.1


def test_unsafe_or_meaningless_commands_are_refused_and_logged() -> None:
    session, vehicles = _moving_fleet()
    ph = session.phases
    replies: dict[str, str] = {}

    def operator(t: float) -> None:
        if ph.phase is not Phase.RUN:
            return
        task_s = ph.task_time_s(t)
        if "resume unpaused" not in replies:
            replies["resume unpaused"] = session.operator_command(
                t, OperatorCommand("resume")).text
            replies["land 9"] = session.operator_command(t, OperatorCommand("land", 9)).text
            assert session.operator_command(t, OperatorCommand("pause")).accepted
            vehicles[2].alive = False  # vehicle 3 goes silent in the air
        elif "resume lost" not in replies and ph.plans[3].dropped is not None:
            replies["resume lost"] = session.operator_command(
                t, OperatorCommand("resume")).text
            assert session.operator_command(t, OperatorCommand("land-all")).accepted
        assert task_s <= 1.0  # paused from the start of the task: F(t) never moved on

    run_session(session, vehicles, 300.0, operator)
    assert replies["resume unpaused"] == "resume the task: refused: not paused"
    assert replies["land 9"] == "land vehicle 9: refused: vehicle 9 is not in this mission"
    assert replies["resume lost"] == ("resume the task: refused: vehicle 3 is out of the "
                                      "mission but still in the air: land it first")
    # land all: the others landed and disarmed, the mission stopped (not completed)
    assert ph.phase is Phase.ABORTED and ph.exit_code == 1 and not ph.completed
    assert not vehicles[0].armed and not vehicles[1].armed
    warnings = [e.text for e in ph.events if e.level == "warning"]
    assert "operator: resume the task refused: not paused" in warnings
    assert any(w.startswith("stopping: operator: land every vehicle") for w in warnings)
