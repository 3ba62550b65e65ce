"""Closed-loop behaviour of the PX4-style cascade on the rigid-body fleet (x500 parameters)."""

import numpy as np
import pytest
from flight_sim import hover_target, simulate, step_metrics

from sim_bridge.flight.control import ControlLimits, FlightController
from sim_bridge.flight.dynamics import RateError
from sim_bridge.flight.fleet import make_fleet
from sim_bridge.flight.rotation import euler_from_quat, quat_from_euler, yaw_from_quat
from sim_bridge.flight.types import ControlTarget


def _hovering(n: int = 1, z: float = 3.0, settle_s: float = 8.0):  # type: ignore[no-untyped-def]
    spawn = np.column_stack((np.arange(n) * 10.0, np.zeros(n), np.zeros(n)))
    fleet = make_fleet("rigid", spawn)
    ctrl = FlightController(fleet.params, n)
    target = hover_target(n, spawn + np.array([0.0, 0.0, z]))
    simulate(fleet, ctrl, target, settle_s)
    return fleet, ctrl, target


def test_hover_thrust_equals_weight_within_one_percent() -> None:
    fleet, ctrl, target = _hovering(settle_s=15.0)
    trace = simulate(fleet, ctrl, target, 2.0)
    thrust_ratio = trace.thrust_n[:, 0].mean() / fleet.params.weight_n
    assert abs(thrust_ratio - 1.0) < 0.01  # measured 1.000002
    assert np.abs(trace.pos[:, 0] - [0.0, 0.0, 3.0]).max() < 0.01


def test_takeoff_from_the_ground_reaches_the_setpoint() -> None:
    fleet = make_fleet("rigid", [[0.0, 0.0, 0.0]])
    ctrl = FlightController(fleet.params, 1)
    trace = simulate(fleet, ctrl, hover_target(1, [0.0, 0.0, 3.0]), 8.0)
    assert not trace.on_ground[-1, 0]
    assert abs(trace.pos[-1, 0, 2] - 3.0) < 0.05
    assert trace.vel[:, 0, 2].max() <= 3.0 + 1e-6  # MPC_Z_VEL_MAX_UP


def test_horizontal_5m_step_settles_with_little_overshoot() -> None:
    fleet, ctrl, target = _hovering()
    target.pos_enu_m[0] = [5.0, 0.0, 3.0]
    trace = simulate(fleet, ctrl, target, 12.0)
    overshoot, settle_s = step_metrics(trace.t - trace.t[0], trace.pos[:, 0, 0], 0.0, 5.0)
    assert overshoot < 0.20  # measured 5.1 %
    assert settle_s < 6.0  # measured 4.6 s (2 % band)
    assert np.abs(trace.pos[:, 0, 2] - 3.0).max() < 0.05  # altitude held meanwhile


def test_vertical_5m_steps_settle_without_overshoot() -> None:
    fleet, ctrl, target = _hovering()
    target.pos_enu_m[0] = [0.0, 0.0, 8.0]
    up = simulate(fleet, ctrl, target, 10.0)
    target.pos_enu_m[0] = [0.0, 0.0, 3.0]
    down = simulate(fleet, ctrl, target, 10.0)
    up_os, up_settle = step_metrics(up.t - up.t[0], up.pos[:, 0, 2], 3.0, 8.0)
    dn_os, dn_settle = step_metrics(down.t - down.t[0], down.pos[:, 0, 2], 8.0, 3.0)
    assert up_os < 0.20 and dn_os < 0.20  # measured 0 % and 0 %
    assert up_settle < 6.0 and dn_settle < 6.0  # measured 4.8 s and 4.9 s
    assert up.vel[:, 0, 2].max() < 3.05 and down.vel[:, 0, 2].min() > -1.55  # MPC_Z_VEL_MAX_*


def test_velocity_setpoint_is_tracked_and_limited() -> None:
    fleet, ctrl, target = _hovering()
    target.pos_enu_m[:] = np.nan
    target.vel_enu_m_s[0] = [2.0, -1.0, 0.5]
    trace = simulate(fleet, ctrl, target, 6.0)
    np.testing.assert_allclose(trace.vel[-250:, 0].mean(axis=0), [2.0, -1.0, 0.5], atol=0.05)
    ctrl.limits = ControlLimits(vel_max_xy_m_s=4.0)
    target.vel_enu_m_s[0] = [10.0, 10.0, 0.0]
    trace = simulate(fleet, ctrl, target, 8.0)
    speed_xy = np.hypot(trace.vel[:, 0, 0], trace.vel[:, 0, 1])
    assert speed_xy.max() < 4.1 and speed_xy[-250:].min() > 3.9


def test_position_with_velocity_feed_forward_and_acceleration_only_axes() -> None:
    fleet, ctrl, target = _hovering()
    # x: acceleration only; y: velocity only; z: position hold.
    target.pos_enu_m[0] = [np.nan, np.nan, 3.0]
    target.vel_enu_m_s[0] = [np.nan, 1.0, np.nan]
    target.acc_enu_m_s2[0] = [1.0, np.nan, np.nan]
    trace = simulate(fleet, ctrl, target, 3.0)
    acc_x = np.diff(trace.vel[:, 0, 0]) / (trace.t[1] - trace.t[0])
    drag_x = fleet.params.linear_drag_coeff_n_s_m[0] * trace.vel[:-1, 0, 0] / fleet.params.mass_kg
    np.testing.assert_allclose((acc_x + drag_x)[-100:].mean(), 1.0, atol=0.05)
    assert abs(trace.vel[-1, 0, 1] - 1.0) < 0.05
    assert abs(trace.pos[-1, 0, 2] - 3.0) < 0.1


def test_yaw_setpoint_and_yaw_rate() -> None:
    fleet, ctrl, target = _hovering()
    target.yaw_enu_rad[0] = 2.5
    trace = simulate(fleet, ctrl, target, 4.0)
    assert abs(yaw_from_quat(trace.quat[-1])[0] - 2.5) < 0.02
    assert np.abs(trace.pos[:, 0] - [0.0, 0.0, 3.0]).max() < 0.1
    target.yaw_enu_rad[0] = np.nan
    target.yaw_rate_rad_s[0] = 0.5
    trace = simulate(fleet, ctrl, target, 2.0)
    yaw = np.unwrap(yaw_from_quat(trace.quat[:, 0]))
    rate = (yaw[-1] - yaw[-250]) / (trace.t[-1] - trace.t[-250])
    assert abs(rate - 0.5) < 0.02


def test_attitude_and_thrust_target() -> None:
    fleet, ctrl, target = _hovering()
    target.pos_enu_m[:] = np.nan
    target.attitude_quat_wxyz[:] = quat_from_euler(
        np.array([0.15]), np.array([-0.1]), np.array([0.3])
    )
    target.thrust_norm[:] = 0.62
    trace = simulate(fleet, ctrl, target, 1.5)
    roll, pitch, yaw = euler_from_quat(trace.quat[-1])
    np.testing.assert_allclose([roll[0], pitch[0], yaw[0]], [0.15, -0.1, 0.3], atol=0.01)
    # thrust_norm maps linearly onto 0..4 rotor_thrust_max (no saturation at this thrust).
    np.testing.assert_allclose(trace.thrust_n[-1, 0], 0.62 * fleet.params.thrust_max_n, rtol=0.01)


def test_body_rate_target() -> None:
    fleet, ctrl, target = _hovering()
    target.pos_enu_m[:] = np.nan
    target.body_rate_rad_s[0] = [0.0, 0.0, 1.2]
    target.thrust_norm[0] = fleet.params.hover_thrust_norm
    trace = simulate(fleet, ctrl, target, 2.0)
    yaw = np.unwrap(yaw_from_quat(trace.quat[:, 0]))
    assert abs(fleet.state.omega_body_rad_s[0, 2] - 1.2) < 0.02
    # Heading rate = body z rate while (nearly) level.
    assert abs((yaw[-1] - yaw[-100]) / (trace.t[-1] - trace.t[-100]) - 1.2) < 0.05


def test_motors_off_gives_zero_thrust_and_resets_integrators() -> None:
    fleet, ctrl, target = _hovering()
    target.motors_on[0] = False
    cmd = ctrl.compute(fleet.state, target, 1.0 / 250.0)
    np.testing.assert_array_equal(cmd, 0.0)
    assert not ctrl._vel_int.any() and not ctrl._rate_int.any()


def test_three_vehicles_with_different_targets_behave_independently() -> None:
    """Vectorised run == three separate single-vehicle runs, to rounding."""

    def make_target(i: int, n: int, row: int) -> ControlTarget:
        t = hover_target(n, [0.0, 0.0, 3.0])
        t.pos_enu_m[row] = [[4.0, 2.0, 5.0], [np.nan] * 3, [np.nan] * 3][i]
        if i == 1:
            t.vel_enu_m_s[row] = [-1.0, 0.5, 0.2]
            t.yaw_rate_rad_s[row] = 0.4
        if i == 2:
            t.attitude_quat_wxyz[row] = quat_from_euler(
                np.array([0.1]), np.array([0.0]), np.array([0.0])
            )[0]
            t.thrust_norm[row] = 0.61
        t.use_sliding_mode[row] = i == 0
        return t

    spawn = np.array([[0.0, 0.0, 2.0], [10.0, 0.0, 2.0], [20.0, 0.0, 2.0]])
    fleet = make_fleet("rigid", spawn)
    ctrl = FlightController(fleet.params, 3)
    target = ControlTarget(3)
    for i in range(3):
        single = make_target(i, 3, i)
        for name in ("pos_enu_m", "vel_enu_m_s", "yaw_enu_rad", "yaw_rate_rad_s",
                     "attitude_quat_wxyz", "thrust_norm", "use_sliding_mode", "motors_on"):
            getattr(target, name)[i] = getattr(single, name)[i]
    target.pos_enu_m[0] += spawn[0] - [0.0, 0.0, 3.0]
    together = simulate(fleet, ctrl, target, 3.0)
    for i in range(3):
        alone_fleet = make_fleet("rigid", spawn[i : i + 1])
        alone_ctrl = FlightController(alone_fleet.params, 1)
        alone_target = make_target(i, 1, 0)
        if i == 0:
            alone_target.pos_enu_m[0] += spawn[0] - [0.0, 0.0, 3.0]
        alone = simulate(alone_fleet, alone_ctrl, alone_target, 3.0)
        np.testing.assert_allclose(together.pos[:, i], alone.pos[:, 0], atol=1e-9)
    spread = np.linalg.norm(together.pos[-1] - spawn, axis=1)
    assert spread.min() > 0.5  # each really moved, differently


def test_position_loop_runs_at_50_hz_and_at_once_on_a_mode_change() -> None:
    fleet, ctrl, target = _hovering(settle_s=2.0)
    dt = 1.0 / 250.0
    target.pos_enu_m[0] = [2.0, 0.0, 3.0]
    acc = []
    for _ in range(10):
        ctrl.compute(fleet.state, target, dt)
        acc.append(ctrl.acc_sp_enu_m_s2[0, 0])
    # The new position shows within one 50 Hz period, then holds for 5 calls.
    first = next(k for k, a in enumerate(acc) if a > 0.1)
    assert first < 5
    assert len(set(acc[first:first + 5])) == 1
    # Motors off -> on runs the position loop on the very next call.
    target.motors_on[0] = False
    ctrl.compute(fleet.state, target, dt)
    target.motors_on[0] = True
    target.pos_enu_m[0] = [-2.0, 0.0, 3.0]
    ctrl.compute(fleet.state, target, dt)
    assert ctrl.acc_sp_enu_m_s2[0, 0] < -0.1


def test_position_rate_must_divide_the_control_rate() -> None:
    params = make_fleet("rigid", [[0.0, 0.0, 0.0]]).params
    with pytest.raises(RateError, match="whole multiple"):
        FlightController(params, 1, control_rate_hz=250.0, position_rate_hz=60.0)
    ctrl = FlightController(params, 1, control_rate_hz=250.0, position_rate_hz=50.0)
    assert ctrl.position_every == 5
