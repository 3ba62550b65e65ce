"""The control tick over the real partition: convergence, drop/re-integrate, forms, limits."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_swarm.coordinator.loop import ControlLoop
from gcs_swarm.coverage.control import control_input
from gcs_swarm.mission.domain import (
    BarrierTask,
    ControlConfig,
    Mission,
    PathTask,
    VehicleTeam,
    frozen_array,
)
from gcs_swarm.safety import mission_fence
from gcs_swarm.task_motion import motion_for

WALL = frozen_array([[0, 0, 0], [20, 0, 0], [20, 0, 10], [0, 0, 10]])  # vertical, in x-z


def _mission(task, start, *, law="repulsive", form="velocity", u_max=3.0) -> Mission:
    return Mission(
        name="t", source="t.yaml", frame="local",
        vehicles=VehicleTeam(len(start), frozen_array(start), u_max, 5.0, 50.0),
        control=ControlConfig(law=law, gain_diag=(1.5, 1.5, 1.5), gamma=1.0,
                              repulsion_gain_diag=(1.0, 1.0, 1.0), repulsion_distance_m=0.5,
                              rate_hz=20.0, setpoint=form),
        task=task, duration_s=60.0,
    )


def _fly(loop: ControlLoop, pos: dict[int, np.ndarray], t0: float, t1: float, dt: float = 0.05):
    """Kinematic vehicles (p-dot = command); returns the last tick and the min separation."""
    min_sep, max_speed, cmd = np.inf, 0.0, None
    for t in np.arange(t0, t1, dt):
        cmd = loop.tick(float(t), pos)
        for row, sid in enumerate(cmd.sys_ids):
            pos[sid] = pos[sid] + cmd.vel_m_s[row] * dt
        p = np.array(list(pos.values()))
        d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e9
        min_sep = min(min_sep, float(d.min()))
        max_speed = max(max_speed, float(np.linalg.norm(cmd.vel_m_s, axis=1).max()))
    return cmd, min_sep, max_speed


def test_barrier_converges_to_centroids_within_limits() -> None:
    start = [[2, -8, 1], [6, -8, 1], [10, -8, 1], [14, -8, 1]]
    mission = _mission(BarrierTask(WALL), start)
    loop = ControlLoop(mission)
    pos = {i + 1: np.array(p, dtype=float) for i, p in enumerate(start)}
    cmd, min_sep, max_speed = _fly(loop, pos, 0.0, 30.0)
    assert cmd.cvt_error_m() < 0.05
    assert np.abs(cmd.pos_m[:, 1]).max() < 0.05  # on the wall plane y = 0
    assert min_sep > 0.5 and max_speed <= 3.0 + 1e-9
    # four equal cells along x: centroids at 2.5, 7.5, 12.5, 17.5
    assert np.sort(cmd.centroid_m[:, 0]) == pytest.approx([2.5, 7.5, 12.5, 17.5], abs=0.1)


def test_dropped_vehicle_leaves_the_partition_next_tick_and_can_come_back() -> None:
    start = [[2.5, 0, 5], [7.5, 0, 5], [12.5, 0, 5], [17.5, 0, 5]]
    loop = ControlLoop(_mission(BarrierTask(WALL), start))
    pos = {i + 1: np.array(p, dtype=float) for i, p in enumerate(start)}
    full = loop.tick(0.0, pos)
    assert full.sys_ids == (1, 2, 3, 4)
    without_4 = {k: v for k, v in pos.items() if k != 4}
    cmd = loop.tick(0.05, without_4)
    assert cmd.sys_ids == (1, 2, 3)
    # vehicle 3's cell now reaches the far end: its centroid moves right at once
    assert cmd.centroid_m[2, 0] > full.centroid_m[2, 0] + 1.0
    back = loop.tick(0.1, pos)
    assert back.sys_ids == (1, 2, 3, 4)
    assert back.centroid_m == pytest.approx(full.centroid_m, abs=1e-9)


def _lane(form: str) -> tuple[Mission, ControlLoop, dict[int, np.ndarray]]:
    """An 8 x 2 m F(0) moving 38 m north (1 m/s, 1 m/s^2), two vehicles in it."""
    verts = frozen_array([[0, 0, 2], [8, 0, 2], [8, 2, 2], [0, 2, 2]])
    task = PathTask(verts, frozen_array([[0, 0, 2], [0, 38, 2]]), speed_m_s=1.0,
                    max_accel_m_s2=1.0)
    start = [[2, 1, 2], [6, 1, 2]]
    mission = _mission(task, start, form=form, u_max=3.5)
    return mission, ControlLoop(mission), {1: np.array(start[0], float),
                                           2: np.array(start[1], float)}


def test_position_form_targets_centroid_with_region_velocity_feed_forward() -> None:
    """PX4 flies gain * (target - p) + feed-forward (MPC_XY_P 0.95, MPC_Z_P 1.0): the tick's
    target and feed-forward make that the law's safe command plus F(t)'s velocity."""
    mission, loop, pos = _lane("position")
    px4_gain = np.array([0.95, 0.95, 1.0])

    def px4_velocity(cmd):
        return px4_gain * (cmd.target_m - cmd.pos_m) + cmd.vel_m_s

    cmd = loop.tick(5.0, pos)  # F(5) is cruising north at 1 m/s, 4.5 m ahead of the vehicles
    assert cmd.target_m is not None
    u = control_input(mission.control, cmd.centroid_m, cmd.pos_m, 50.0) + np.array([0, 1.0, 0])
    speed = np.linalg.norm(u, axis=1, keepdims=True)
    expected = u * np.minimum(1.0, 3.5 / speed)  # the safety layer's u_max clamp
    assert px4_velocity(cmd) == pytest.approx(expected, abs=1e-9)
    assert np.linalg.norm(px4_velocity(cmd), axis=1).max() <= 3.5 + 1e-9
    # the target is the centroid (y ~ 5.5), here 4.5 m away: no further than u_max * 1 s
    assert np.linalg.norm(cmd.target_m - cmd.pos_m, axis=1) == pytest.approx([3.5, 3.5])
    assert (cmd.target_m[:, 1] > 1.0).all()
    # near their centroids the target is the centroid itself
    near = loop.tick(5.0, {k: c for k, c in zip(cmd.sys_ids, cmd.centroid_m, strict=True)})
    assert near.target_m == pytest.approx(near.centroid_m, abs=1e-9)
    # the acceleration feed-forward is F(t)'s: none while it cruises, max_accel (1 m/s^2
    # north) while it speeds up from rest (task 0-1 s)
    assert cmd.acc_m_s2 == pytest.approx(np.zeros((2, 3)), abs=1e-9)
    starting = loop.tick(0.5, pos)
    assert starting.acc_m_s2 == pytest.approx(np.array([[0.0, 1.0, 0.0]] * 2), abs=1e-9)


def test_velocity_form_sends_the_law_with_fs_acceleration_as_feed_forward() -> None:
    mission, loop, pos = _lane("velocity")
    cmd = loop.tick(0.5, pos)  # F(t) speeds up north at max_accel 1 m/s^2
    u = control_input(mission.control, cmd.centroid_m, cmd.pos_m, 50.0)
    assert cmd.vel_m_s == pytest.approx(u, abs=1e-12)  # the paper's law itself
    assert cmd.target_m is None
    assert cmd.acc_m_s2 == pytest.approx(np.array([[0.0, 1.0, 0.0]] * 2), abs=1e-9)
    assert loop.tick(5.0, pos).acc_m_s2 == pytest.approx(np.zeros((2, 3)), abs=1e-9)


def test_velocity_commands_respect_fence_and_u_max_far_outside() -> None:
    start = [[0, -200, 0], [5, -200, 0]]
    mission = _mission(BarrierTask(WALL), start, law="linear")
    motion = motion_for(mission.task)
    fence = mission_fence(mission, motion)
    assert (fence.min_m <= [-10, -210, -10]).all() and (fence.max_m >= [30, 10, 20]).all()
    cmd = ControlLoop(mission).tick(0.0, {1: np.array([0.0, -200, 0]), 2: np.array([5.0, -200, 0])})
    assert np.linalg.norm(cmd.vel_m_s, axis=1).max() <= 3.0 + 1e-9
    assert cmd.safety.speed_clamped.size == 2


def test_attitude_form_tracks_the_centroid_with_fs_velocity_as_feed_forward() -> None:
    task = PathTask(frozen_array([[0, 0, 2], [4, 0, 2], [4, 2, 2], [0, 2, 2]]),
                    frozen_array([[0, 0, 2], [0, 30, 2]]), speed_m_s=1.0, max_accel_m_s2=100.0)
    loop = ControlLoop(_mission(task, [[1, 0, 2], [3, 0, 2]], form="attitude"))
    cmd = loop.tick(5.0, {1: np.array([1.0, 5.0, 2.0]), 2: np.array([3.0, 5.0, 2.0])})
    assert cmd.target_m is not None
    np.testing.assert_allclose(cmd.target_m, cmd.centroid_m)
    assert cmd.vel_m_s == pytest.approx(np.array([[0.0, 1.0, 0.0]] * 2), abs=1e-6)


def test_survey_loses_a_vehicle_and_f_narrows_for_the_two_left() -> None:
    from pathlib import Path

    from gcs_swarm.mission.loader import load_mission
    from gcs_swarm.survey.replanner import InlineExecutor

    mission = load_mission(Path(__file__).parents[2] / "missions/examples/rectangular-plot.yaml")
    loop = ControlLoop(mission, replan_executor=InlineExecutor())
    assert loop.replanner is not None
    pos = {i + 1: np.array(p, dtype=float) for i, p in enumerate(
        loop.motion.region_at(0.0).vertices_m[:3].mean(axis=0) + np.array(
            [[-4.0, 0, 0], [0, 0, 0], [4.0, 0, 0]]))}
    end_3 = loop.task_end_s
    _fly(loop, pos, 0.0, 30.0)
    assert not loop.take_notes()
    width_3 = loop.replanner.plan.swath_width_m
    del pos[2]
    cmd = loop.tick(30.0, pos)
    assert cmd.sys_ids == (1, 3)
    notes = loop.take_notes()
    assert [lvl for lvl, _ in notes] == ["info"] and "re-planned for 2 vehicles" in notes[0][1]
    assert loop.replanner.plan.swath_width_m == pytest.approx(width_3 * 2 / 3)
    assert loop.task_end_s > end_3  # the narrower team needs longer
    # the survivors spread over the narrower F: one cell each, on the plane of F
    cmd, min_sep, _ = _fly(loop, pos, 30.0, 45.0)
    assert min_sep > 0.5 and cmd.cvt_error_m() < 1.0
