"""The attitude form's tracker: the latest centroids -> attitude + thrust at 50 Hz, through
the safety layer, flying point-mass quadrotors whose thrust axis follows with a lag."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gcs_swarm.coordinator.attitude import X500_THRUST, AttitudeTracker, ThrustModel
from gcs_swarm.coordinator.loop import ControlLoop
from gcs_swarm.coverage.tracking import GRAVITY_M_S2
from gcs_swarm.mission.domain import ControlConfig, Mission, PathTask, VehicleTeam, frozen_array

F0 = frozen_array([[0, 0, 2], [8, 0, 2], [8, 2, 2], [0, 2, 2]])


def _mission(start, u_max: float = 3.5) -> Mission:
    task = PathTask(F0, frozen_array([[0, 0, 2], [0, 30, 2]]), speed_m_s=1.0,
                    max_accel_m_s2=0.5)
    return Mission(
        name="t", source="t.yaml", frame="local",
        vehicles=VehicleTeam(len(start), frozen_array(start), u_max, 2.0, 10.0),
        control=ControlConfig(law="repulsive", gain_diag=(2, 2, 2), repulsion_gain_diag=(1, 1, 1),
                              repulsion_distance_m=0.5, rate_hz=20.0, setpoint="attitude"),
        task=task, duration_s=40.0,
    )


def test_x500_default_hovers_at_its_thrust_fraction() -> None:
    assert X500_THRUST.max_thrust_n == pytest.approx(34.2)
    assert X500_THRUST.hover_thrust_norm == pytest.approx(0.592, abs=1e-3)
    hover = X500_THRUST.thrust_norm(np.array([2.064 * GRAVITY_M_S2]))
    assert hover[0] == pytest.approx(X500_THRUST.hover_thrust_norm)
    with pytest.raises(ValueError):
        ThrustModel(2.0, 1.2)


def test_vehicles_join_and_follow_their_moving_centroids() -> None:
    start = [[1.0, -3.0, 2.0], [4.0, -3.0, 2.0], [7.0, -3.0, 2.0]]
    mission = _mission(start)
    loop = ControlLoop(mission)
    tracker = AttitudeTracker(mission, loop.motion, loop.safety)
    m, tau, dt = X500_THRUST.mass_kg, 0.15, 0.004
    pos = np.array(start)
    vel = np.zeros((3, 3))
    z_axis = np.tile([0.0, 0.0, 1.0], (3, 1))
    rot = np.tile(np.eye(3), (3, 1, 1))
    thrust_n = np.full(3, m * GRAVITY_M_S2)
    z_des = z_axis.copy()
    ids = (1, 2, 3)
    max_speed, min_sep, err = 0.0, np.inf, np.inf
    for k in range(int(30.0 / dt)):
        t = k * dt
        if k % round(0.05 / dt) == 0:  # partition at 20 Hz
            cmd = loop.tick(t, dict(zip(ids, pos, strict=True)))
            tracker.set_targets(t, cmd.sys_ids, cmd.centroid_m)
            err = float(np.linalg.norm(cmd.centroid_m - pos, axis=1).max())
        if k % round(0.02 / dt) == 0:  # attitude loop at 50 Hz
            rot[:, :, 2] = z_axis
            out = tracker.commands(t, ids, pos, vel, rot, {})
            z_des = np.array([c.rot_enu_flu[:, 2] for c in out])
            thrust_n = np.array([c.thrust_norm for c in out]) * X500_THRUST.max_thrust_n
            assert all(np.allclose(c.rot_enu_flu.T @ c.rot_enu_flu, np.eye(3)) for c in out)
        z_axis += (z_des - z_axis) * dt / tau  # the attitude loop's lag
        z_axis /= np.linalg.norm(z_axis, axis=1, keepdims=True)
        acc = thrust_n[:, None] * z_axis / m - [0, 0, GRAVITY_M_S2]
        vel += acc * dt
        pos += vel * dt
        if t > 1.0:
            max_speed = max(max_speed, float(np.linalg.norm(vel, axis=1).max()))
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(3) * 1e9
        min_sep = min(min_sep, float(d.min()))
    assert err < 0.2  # on the centroids of F(30) while F moves north at 1 m/s
    assert vel[:, 1] == pytest.approx(1.0, abs=0.05)
    assert pos[:, 2] == pytest.approx(2.0, abs=0.1)
    assert max_speed <= mission.vehicles.max_speed_m_s + 0.3  # v_ref is clamped to u_max
    assert min_sep > 0.5


def test_vehicle_outside_the_partition_holds_its_point() -> None:
    mission = _mission([[0.0, 0.0, 2.0]])
    loop = ControlLoop(mission)
    tracker = AttitudeTracker(mission, loop.motion, loop.safety)
    tracker.set_targets(0.0, (), np.empty((0, 3)))
    hold = {4: np.array([5.0, 5.0, 3.0])}
    level = np.eye(3)[None]
    at_hold = tracker.commands(0.0, [4], hold[4][None], np.zeros((1, 3)), level, hold)[0]
    np.testing.assert_allclose(at_hold.rot_enu_flu[:, 2], [0, 0, 1], atol=1e-12)
    assert at_hold.thrust_norm == pytest.approx(X500_THRUST.hover_thrust_norm)
    below = tracker.commands(0.0, [4], np.array([[5.0, 5.0, 2.0]]), np.zeros((1, 3)), level,
                             hold)[0]
    assert below.thrust_norm > X500_THRUST.hover_thrust_norm  # climbs back


class _Tuned:
    """A vehicle's own tuning, as its lifecycle gives it (hover thrust)."""

    def __init__(self, hover_thrust_norm: float | None) -> None:
        self.hover_thrust_norm = hover_thrust_norm


@pytest.mark.parametrize(("heading_deg", "forward_enu"), [(0.0, [0, 1, 0]), (90.0, [1, 0, 0]),
                                                           (None, [0, 1, 0])])
def test_each_vehicle_hovers_at_its_own_thrust_and_holds_the_missions_heading(
        heading_deg, forward_enu) -> None:
    mission = _mission([[0.0, 0.0, 2.0]])
    mission = dataclasses.replace(mission, control=dataclasses.replace(
        mission.control, heading_deg=heading_deg))
    loop = ControlLoop(mission)
    tuned = {1: _Tuned(0.45), 2: _Tuned(None)}  # 3: no lifecycle
    tracker = AttitudeTracker(mission, loop.motion, loop.safety, tuning=tuned.get,
                              yaw_enu_rad=loop.yaw_enu_rad)
    tracker.set_targets(0.0, (), np.empty((0, 3)))
    hold = {i: np.array([5.0 * i, 5.0, 3.0]) for i in (1, 2, 3)}
    pos = np.array([hold[i] for i in (1, 2, 3)])
    out = tracker.commands(0.0, [1, 2, 3], pos, np.zeros((3, 3)), np.tile(np.eye(3), (3, 1, 1)),
                           hold)
    # at rest on its hold point a vehicle needs exactly its hover thrust
    assert out[0].thrust_norm == pytest.approx(0.45)
    assert out[1].thrust_norm == pytest.approx(X500_THRUST.hover_thrust_norm)
    assert out[2].thrust_norm == pytest.approx(X500_THRUST.hover_thrust_norm)
    # body x (forward) along the commanded compass heading (default north)
    for o in out:
        np.testing.assert_allclose(o.rot_enu_flu[:, 0], forward_enu, atol=1e-12)
