"""JSBSim F450 backend behind the same interface, flown by the same controller."""

import numpy as np
from flight_sim import hover_target, simulate, step_metrics

from sim_bridge.flight.control import FlightController
from sim_bridge.flight.fleet import make_fleet
from sim_bridge.flight.rotation import yaw_from_quat


def test_f450_parameters_come_from_the_model() -> None:
    fleet = make_fleet("jsbsim", [[0.0, 0.0, 0.0]])
    p = fleet.params
    assert abs(p.mass_kg - 1.4) < 1e-6  # Mass.xml emptywt
    np.testing.assert_allclose(p.inertia_kg_m2, [0.019, 0.019, 0.0252], rtol=1e-3)
    assert abs(p.arm_length_m - 0.1651 * np.sqrt(2)) < 1e-6
    assert 2.0 < p.thrust_max_n / p.weight_n < 6.0
    assert fleet.state.on_ground[0] and abs(fleet.state.pos_enu_m[0, 2]) < 0.005


def test_f450_takes_off_hovers_and_tracks_a_5m_step() -> None:
    spawn = np.array([[10.0, -5.0, 0.0]])
    fleet = make_fleet("jsbsim", spawn, spawn_yaw_rad=np.array([0.5]))
    np.testing.assert_allclose(fleet.state.pos_enu_m, spawn, atol=0.005)
    assert abs(yaw_from_quat(fleet.state.quat_wxyz)[0] - 0.5) < 1e-6
    ctrl = FlightController(fleet.params, 1)
    target = hover_target(1, spawn[0] + [0.0, 0.0, 3.0], yaw_enu_rad=0.5)
    takeoff = simulate(fleet, ctrl, target, 8.0)
    assert not takeoff.on_ground[-1, 0]
    assert abs(takeoff.pos[-1, 0, 2] - 3.0) < 0.1  # measured 0.018 m
    hover = simulate(fleet, ctrl, target, 10.0)
    assert np.abs(hover.pos[:, 0, 2] - 3.0).max() < 0.2  # measured 0.018 m
    np.testing.assert_allclose(hover.thrust_n[-250:, 0].mean(), fleet.params.weight_n, rtol=0.02)
    target.pos_enu_m[0] = spawn[0] + [5.0, 0.0, 3.0]
    step = simulate(fleet, ctrl, target, 10.0)
    overshoot, settle_s = step_metrics(step.t - step.t[0], step.pos[:, 0, 0], 10.0, 15.0)
    assert overshoot < 0.20  # measured 7.9 %
    assert settle_s < 8.0  # measured 4.7 s
    assert np.abs(step.pos[:, 0, 2] - 3.0).max() < 0.1


def test_f450_with_motors_off_stays_on_the_ground_and_falls_when_killed() -> None:
    fleet = make_fleet("jsbsim", [[0.0, 0.0, 0.0], [3.0, 0.0, 5.0]])
    fleet.set_motors_enabled(np.array([True, False]))
    ctrl = FlightController(fleet.params, 2)
    target = hover_target(2, [[0.0, 0.0, 0.0], [3.0, 0.0, 5.0]])
    target.motors_on[0] = False
    trace = simulate(fleet, ctrl, target, 2.5)
    assert np.abs(trace.pos[:, 0, 2]).max() < 0.005
    assert trace.on_ground[-1].all()
    assert trace.pos[:, 1, 2].min() > -0.04  # the killed one fell 5 m and stopped on the ground
    assert np.abs(trace.vel[-1]).max() < 0.01
