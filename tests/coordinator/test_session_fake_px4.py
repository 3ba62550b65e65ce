"""A whole mission through the sans-IO session against in-memory fake PX4s (virtual time)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from fake_px4 import FakePx4, run_session, spawn_origin

from gcs_swarm.coordinator.phases import Phase, PhaseConfig
from gcs_swarm.coordinator.session import CoordinatorSession, LogRow, TickRows
from gcs_swarm.mission.domain import (
    BarrierTask,
    ControlConfig,
    Mission,
    Origin,
    VehicleTeam,
    frozen_array,
)

ORIGIN = Origin(47.397742, 8.545594, 488.0)
WALL = frozen_array([[0, 0, 2], [12, 0, 2], [12, 12, 2], [0, 12, 2]])  # horizontal, z = 2


def _mission(n: int, end_action: str = "land") -> tuple[Mission, list[list[float]]]:
    start = [[1.0 + 3.0 * i, -2.0, 0.0] for i in range(n)]
    mission = Mission(
        name="fake", source="fake.yaml", frame="local",
        vehicles=VehicleTeam(n, frozen_array(start), 3.0, 5.0, 50.0),
        control=ControlConfig(law="repulsive", gain_diag=(1.5, 1.5, 1.5),
                              repulsion_gain_diag=(1.0, 1.0, 1.0), repulsion_distance_m=0.5),
        task=BarrierTask(WALL), duration_s=20.0, origin=ORIGIN, end_action=end_action,
    )
    return mission, start


def test_full_mission_connect_to_land_with_offboard_order_and_separation() -> None:
    mission, start = _mission(3)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p)) for i, p in enumerate(start)]
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    seps = []

    def watch(t: float) -> None:
        if session.phases.phase in (Phase.JOIN, Phase.RUN):
            p = np.array([v.enu_in(ORIGIN) for v in vehicles])
            d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(3) * 1e9
            seps.append(d.min())

    t = run_session(session, vehicles, 200.0, watch)
    phases = session.phases
    texts = [e.text for e in phases.events]
    assert phases.phase is Phase.DONE and phases.exit_code == 0, texts
    seen = [e.text.removeprefix("phase ") for e in phases.events if e.text.startswith("phase")]
    assert seen == ["preflight", "arm", "takeoff", "offboard", "join", "run", "end", "done"]
    assert any("COM_OF_LOSS_T=1" in s for s in texts)
    # PX4's order: every vehicle got setpoints before the OFFBOARD DO_SET_MODE
    for v in vehicles:
        kinds = [m.get_type() if m.get_type() != "COMMAND_LONG" else f"CMD{m.command}:{m.param2:g}"
                 for m in v.received]
        first_offboard = kinds.index("CMD176:6")
        assert "SET_POSITION_TARGET_LOCAL_NED" in kinds[:first_offboard]
        assert not v.armed and v.pos_ned[2] == 0.0  # landed and auto-disarmed
    assert min(seps) >= 0.5
    # during RUN the vehicles sat on their centroids of the 12 x 12 m square at z = 2
    rows = session.stats.rows
    last = {r.sys_id: r.pos_m for r in rows if r.t_s > 15.0}
    assert all(abs(p[2] - 2.0) < 0.1 for p in last.values())
    assert session.stats.last_command.cvt_error_m() < 0.1
    assert t < 200.0


def test_a_member_with_stale_position_is_held_out_of_the_partition_until_fresh() -> None:
    """Vehicle 2's position stream stops for 1 s of RUN (heartbeats go on, so it is not
    lost: the link timeout is 3 s): after TELEMETRY_MAX_AGE_S it leaves the partition and is
    sent holds where it was last seen; its stream back, it is partitioned again."""
    mission, start = _mission(3)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p)) for i, p in enumerate(start)]
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    seen: list[tuple[float, tuple[int, ...]]] = []
    stall: dict[str, Any] = {}
    held: list[Any] = []

    def watch(t: float) -> None:
        ph = session.phases
        if ph.phase is Phase.RUN and "from" not in stall:
            stall["from"] = t
        if "from" in stall:
            vehicles[1].streams_position = not (stall["from"] <= t < stall["from"] + 1.0)
            if t == stall["from"]:
                stall["ned"] = vehicles[1].pos_ned.copy()  # the last position it sent
            if stall["from"] + 0.4 <= t <= stall["from"] + 0.9:
                held.append(vehicles[1].sp)
            cmd = session.stats.last_command
            if cmd is not None:
                seen.append((t - stall["from"], cmd.sys_ids))

    run_session(session, vehicles, 200.0, watch)
    assert session.phases.exit_code == 0
    # the tick at stall + 0.3 s still has a 0.3 s old position (one per 0.05 s tick here);
    # from the next one on, vehicle 2 is out until its first position back (the vehicle
    # steps before the test's switch: at 1.05 s)
    out = [dt for dt, ids in seen if 2 not in ids]
    assert out and min(out) == pytest.approx(0.35, abs=1e-6)
    assert max(out) == pytest.approx(1.0, abs=1e-6)
    assert all(ids == (1, 2, 3) for dt, ids in seen if dt >= 1.05 - 1e-6)
    texts = [e.text for e in session.phases.events]
    assert sum("vehicle 2: position telemetry" in t and "held" in t for t in texts) == 1
    assert sum("vehicle 2: position telemetry fresh again" in t for t in texts) == 1
    assert "dropped" not in " ".join(texts)
    # held meanwhile: position targets (zero velocity and acceleration feed-forward, heading
    # north: MAVSDK's set_position_velocity_acceleration mask) where it was last seen
    assert held and all(m.type_mask == 0x0800 for m in held)
    assert all(m.yaw == pytest.approx(0.0, abs=1e-5) for m in held)
    assert all([m.afx, m.afy, m.afz] == [0.0, 0.0, 0.0] for m in held)
    for m in held:
        assert [m.x, m.y, m.z] == pytest.approx(stall["ned"], abs=1e-3)
        assert [m.vx, m.vy, m.vz] == [0.0, 0.0, 0.0]


def test_vehicle_that_refuses_to_arm_is_dropped_and_quorum_decides() -> None:
    mission, start = _mission(3)
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p), refuse_arm=(i == 1))
                for i, p in enumerate(start)]
    session = CoordinatorSession(mission, config=PhaseConfig(quorum=2, connect_timeout_s=5.0))
    run_session(session, vehicles, 200.0)
    assert session.phases.phase is Phase.DONE
    assert any("vehicle 2 dropped: refused to arm (temporarily_rejected)" in e.text
               for e in session.phases.events)
    strict = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p), refuse_arm=(i == 1))
                for i, p in enumerate(start)]
    run_session(strict, vehicles, 200.0)
    assert strict.phases.exit_code == 1
    assert all(not v.armed for v in vehicles)  # nobody left armed on the ground


def test_lost_vehicle_is_dropped_and_neighbours_repartition_within_a_second() -> None:
    mission, start = _mission(3)
    mission = Mission(**{**mission.__dict__, "duration_s": 30.0})
    vehicles = [FakePx4(i + 1, spawn_origin(ORIGIN, p)) for i, p in enumerate(start)]
    session = CoordinatorSession(mission, config=PhaseConfig(connect_timeout_s=5.0))
    marks: dict[str, float] = {}

    def kill_and_watch(t: float) -> None:
        ph = session.phases
        if ph.phase is Phase.RUN and ph.task_time_s(t) > 5.0 and vehicles[2].alive:
            vehicles[2].alive = False
            marks["killed"] = t
        if "killed" in marks and "dropped" not in marks and 3 in ph.lost_ids:
            marks["dropped"] = t
        cmd = session.stats.last_command
        if "dropped" in marks and "repartitioned" not in marks and cmd is not None \
                and cmd.sys_ids == (1, 2):
            marks["repartitioned"] = t

    run_session(session, vehicles, 300.0, kill_and_watch)
    assert session.phases.phase is Phase.DONE and session.phases.lost_ids == [3]
    # 3 s after the last 1 Hz heartbeat, which came up to 1 s before the kill
    assert 2.0 <= marks["dropped"] - marks["killed"] <= 3.1
    assert marks["repartitioned"] - marks["dropped"] <= 1.0


def test_trajectory_log_reads_back_row_by_row_in_tick_order() -> None:
    rows = TickRows()
    assert not rows and len(rows) == 0 and list(rows) == []
    pos = np.arange(9.0).reshape(3, 3)
    rows.add_tick(0.02, (1, 2, 5), pos, -pos)
    pos[:] = 0.0  # the log keeps its own copy
    rows.append(LogRow(0.04, 2, np.array([7.0, 8.0, 9.0]), np.zeros(3)))
    assert len(rows) == 4
    got = [(r.t_s, r.sys_id, r.pos_m.tolist(), r.vel_m_s.tolist()) for r in rows]
    assert got == [(0.02, 1, [0.0, 1.0, 2.0], [-0.0, -1.0, -2.0]),
                   (0.02, 2, [3.0, 4.0, 5.0], [-3.0, -4.0, -5.0]),
                   (0.02, 5, [6.0, 7.0, 8.0], [-6.0, -7.0, -8.0]),
                   (0.04, 2, [7.0, 8.0, 9.0], [0.0, 0.0, 0.0])]
    assert rows[2].sys_id == 5 and rows[-1].t_s == 0.04 and rows[-4].sys_id == 1
    assert [r.sys_id for r in rows[1:3]] == [2, 5]
    with pytest.raises(IndexError):
        rows[4]
    with pytest.raises(ValueError):
        rows.add_tick(0.06, (1, 2), np.zeros((3, 3)), np.zeros((3, 3)))
