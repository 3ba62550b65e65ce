"""Faults contained by the session and stops in any phase, against in-memory fake PX4s on
virtual time: a non-finite command for one vehicle, an exception in the control tick, an
operator stop while the vehicles are arming."""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from fake_px4 import FakePx4, run_session, spawn_origin
from test_session_fake_px4 import ORIGIN, _mission

from gcs_swarm.coordinator.outcome import describe, vehicle_outcomes
from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession

SET_POSITION_TARGET_LOCAL_NED = "SET_POSITION_TARGET_LOCAL_NED"
FAULT_AT_TASK_S = 3.0


def _fleet(n: int = 3) -> tuple[CoordinatorSession, list[FakePx4]]:
    mission, start = _mission(n)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p)) for i, p in enumerate(start)]
    return CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0)), vehicles


def _setpoint_values(v: FakePx4) -> np.ndarray:
    return np.array([[m.x, m.y, m.z, m.vx, m.vy, m.vz] for m in v.received
                     if m.get_type() == SET_POSITION_TARGET_LOCAL_NED])


def test_nonfinite_command_for_one_vehicle_lands_it_and_the_others_finish(caplog) -> None:
    session, vehicles = _fleet()
    real_tick = session.loop.tick

    def nan_for_2(t_s, pos_m_by_id, **kw):  # the control law's output for vehicle 2 goes NaN
        cmd = real_tick(t_s, pos_m_by_id, **kw)
        if t_s >= FAULT_AT_TASK_S and 2 in cmd.sys_ids:
            vel = cmd.vel_m_s.copy()
            vel[cmd.sys_ids.index(2)] = math.nan
            cmd = dataclasses.replace(cmd, vel_m_s=vel)
        return cmd

    session.loop.tick = nan_for_2  # type: ignore[method-assign]
    with caplog.at_level(logging.ERROR, logger="gcs_swarm"):
        run_session(session, vehicles, 300.0)
    ph = session.phases
    assert ph.phase is Phase.DONE and ph.exit_code == 0 and ph.completed
    assert ph.lost_ids == [2] and ph.plans[2].faulted
    for v in vehicles:  # nothing non-finite reached any vehicle; all landed and disarmed
        assert np.isfinite(_setpoint_values(v)).all(), v.sys_id
        assert not v.armed and v.pos_ned[2] == 0.0, v.sys_id
    assert [r.getMessage().split(" (")[0] for r in caplog.records] == [
        "vehicle 2: non-finite setpoint"]
    errors = [e.text for e in ph.events if e.level == "error"]
    assert len(errors) == 1 and errors[0].startswith("vehicle 2: control fault at task 3.0 s")
    # vehicles 1 and 3 flew the whole task, vehicle 2 none of it after the fault
    last_t = {sid: max(r.t_s for r in session.stats.rows if r.sys_id == sid) for sid in (1, 2, 3)}
    assert last_t[2] <= FAULT_AT_TASK_S + 0.1
    assert min(last_t[1], last_t[3]) >= session.mission.duration_s - 0.1


def test_exception_in_the_control_tick_is_logged_once_and_every_vehicle_lands(caplog) -> None:
    session, vehicles = _fleet()
    real_tick = session.loop.tick

    def broken(t_s, pos_m_by_id, **kw):
        if t_s >= FAULT_AT_TASK_S:
            raise ZeroDivisionError("a bug in the control law")
        return real_tick(t_s, pos_m_by_id, **kw)

    session.loop.tick = broken  # type: ignore[method-assign]
    with caplog.at_level(logging.ERROR, logger="gcs_swarm"):
        t_end = run_session(session, vehicles, 300.0)  # tick never raises
    ph = session.phases
    assert ph.phase is Phase.ABORTED and ph.exit_code == 1
    records = [r for r in caplog.records if r.exc_info]
    assert len(records) == 1 and records[0].exc_info[0] is ZeroDivisionError
    assert "fault in the control tick" in records[0].getMessage()
    errors = [e.text for e in ph.events if e.level == "error"]
    assert errors == ["fault in the control tick at task 3.0 s: ZeroDivisionError: a bug in "
                      "the control law (traceback in the log)"]
    assert all(not v.armed and v.pos_ned[2] == 0.0 for v in vehicles)
    assert describe(vehicle_outcomes(session, t_end)) == "3 vehicles landed"


def test_stop_while_arming_leaves_nobody_armed() -> None:
    """The arm commands are out, the heartbeats do not show it yet: the stop disarms."""
    session, vehicles = _fleet()
    stopped: dict[str, float] = {}

    def stop_at_arm(t: float) -> None:
        if session.phases.phase is Phase.ARM and not stopped:
            stopped["t"] = t
            session.stop(t, "operator")

    t_end = run_session(session, vehicles, 60.0, stop_at_arm)
    assert stopped and session.phases.phase is Phase.ABORTED
    assert all(not v.armed for v in vehicles)
    # arming went out before the stop; a disarm after it, and nothing (no retry) after that
    for v in vehicles:
        arm = [m.param1 for m in v.received if m.get_type() == "COMMAND_LONG"
               and m.command == 400]
        assert arm[0] == 1.0 and arm[-1] == 0.0, arm
    assert describe(vehicle_outcomes(session, t_end)) == "3 vehicles on the ground"



def test_run_setpoints_are_the_same_whichever_way_the_batch_is_built() -> None:
    """In RUN every streamed vehicle is a partition member and the batch is built straight
    from the command; the general path (holds, members missing) must give each vehicle the
    very same packet payload."""
    from gcs_swarm.mavlink import Packer

    session, vehicles = _fleet()
    payloads: list[tuple[dict[int, bytes], dict[int, bytes]]] = []

    def compare(t: float) -> None:
        cmd = session.stats.last_command
        if session.phases.phase is not Phase.RUN or cmd is None or len(payloads) >= 20:
            return
        saved = session.fleet.take_outbox()
        both = []
        for stream in (list(cmd.sys_ids), list(cmd.sys_ids)[::-1]):  # fast, then general
            session._send_trajectory_setpoints(t, stream, cmd, 1234)
            both.append({sid: Packer(245, 190).pack(m)[10:]
                         for sid, m in session.fleet.take_outbox()})
        session.fleet.send_many([s for s, _ in saved], [m for _, m in saved])
        payloads.append((both[0], both[1]))

    run_session(session, vehicles, 40.0, on_tick=compare)
    assert len(payloads) == 20
    for fast, general in payloads:
        assert fast == general and len(fast) == 3
