"""Rigid-body fleet: free fall, ground contact, quaternion norm, integrator accuracy, rates."""

import dataclasses

import numpy as np
import pytest
from flight_sim import hover_target, simulate

from sim_bridge.flight.control import FlightController
from sim_bridge.flight.dynamics import RateError, validate_rates
from sim_bridge.flight.fleet import make_fleet
from sim_bridge.flight.params import GRAVITY_M_S2, load_vehicle_params
from sim_bridge.flight.rigid_body import RigidBodyFleet
from sim_bridge.flight.types import ControlTarget

DT = 1.0 / 250.0
PARAMS = load_vehicle_params()
NO_DRAG = dataclasses.replace(PARAMS, linear_drag_coeff_n_s_m=np.zeros(3))


def test_free_fall_accelerates_at_g_then_rests_on_the_ground() -> None:
    fleet = RigidBodyFleet([[0.0, 0.0, 20.0]], NO_DRAG, ground_z_m=1.5)
    fleet.set_motors_enabled(np.array([False]))
    target = ControlTarget(1)
    trace = simulate(fleet, None, target, 3.0)
    airborne = ~trace.on_ground[:, 0]
    acc_z = np.diff(trace.vel[:, 0, 2]) / DT
    falling = airborne[1:] & airborne[:-1]
    assert falling.sum() > 400  # ~1.9 s of fall before contact
    np.testing.assert_allclose(acc_z[falling], -GRAVITY_M_S2, rtol=0.01)
    # Fall time from 18.5 m: sqrt(2 h / g) = 1.942 s (semi-implicit Euler: within one step).
    contact_t = trace.t[np.argmax(trace.on_ground[:, 0])]
    assert abs(contact_t - np.sqrt(2 * 18.5 / GRAVITY_M_S2)) < 2 * DT
    assert trace.pos[:, 0, 2].min() >= 1.5  # never below the ground
    rest = trace.on_ground[:, 0]
    np.testing.assert_array_equal(trace.pos[rest, 0, 2], 1.5)
    np.testing.assert_array_equal(trace.vel[rest, 0], 0.0)
    assert rest[-100:].all()  # and it stays there: no bouncing


def test_drag_reduces_the_fall_acceleration_by_c_v_over_m() -> None:
    fleet = RigidBodyFleet([[0.0, 0.0, 50.0]], PARAMS)
    fleet.set_motors_enabled(np.array([False]))
    trace = simulate(fleet, None, ControlTarget(1), 2.0)
    acc_z = np.diff(trace.vel[:, 0, 2]) / DT
    drag_z = PARAMS.linear_drag_coeff_n_s_m[2] / PARAMS.mass_kg
    expected = -GRAVITY_M_S2 - drag_z * trace.vel[:-1, 0, 2]
    np.testing.assert_allclose(acc_z[10:], expected[10:], rtol=0.01)


def test_vehicles_on_the_ground_stay_there_with_motors_off_or_idle() -> None:
    fleet = make_fleet("rigid", [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]], spawn_yaw_rad=[0.0, 1.0])
    ctrl = FlightController(fleet.params, 2)
    target = ControlTarget(2)
    target.motors_on[:] = [False, True]
    target.attitude_quat_wxyz[1] = [1.0, 0.0, 0.0, 0.0]
    target.thrust_norm[1] = 0.15  # idle spin, well below hover
    trace = simulate(fleet, ctrl, target, 5.0)
    assert trace.on_ground.all()
    np.testing.assert_array_equal(trace.pos[:, :, 2], 0.0)
    np.testing.assert_array_equal(trace.pos[-1, :, :2], [[0.0, 0.0], [5.0, 0.0]])
    assert trace.thrust_n[-1, 1] > 0.1 * PARAMS.thrust_max_n  # the idle rotors do spin


def test_quaternion_stays_unit_over_a_long_aggressive_run() -> None:
    fleet = make_fleet("rigid", [[0.0, 0.0, 10.0]])
    ctrl = FlightController(fleet.params, 1)
    target = ControlTarget(1)
    target.motors_on[:] = True
    target.thrust_norm[:] = 0.6

    def flip(now_s: float) -> None:  # fast rolls, pitches and yaw spins, changing each 0.5 s
        k = int(now_s / 0.5)
        target.body_rate_rad_s[0] = np.array([3.0, -2.0, 2.5]) * (1 if k % 2 else -1)

    trace = simulate(fleet, ctrl, target, 20.0, before_step=flip)
    norms = np.linalg.norm(trace.quat[:, 0], axis=1)
    assert np.abs(norms - 1.0).max() < 1e-9
    assert np.abs(trace.vel[:, 0]).max() > 1.0  # it really tumbled around


def test_semi_implicit_integrator_matches_rk4_on_a_closed_loop_manoeuvre() -> None:
    """Justifies the default integrator: < 2 cm from RK4 over a 5 m, 8 s manoeuvre."""
    traces = []
    for integrator in ("semi_implicit", "rk4"):
        fleet = RigidBodyFleet([[0.0, 0.0, 3.0]], PARAMS, integrator=integrator)
        ctrl = FlightController(PARAMS, 1)
        target = hover_target(1, [5.0, -3.0, 6.0], yaw_enu_rad=1.0)
        traces.append(simulate(fleet, ctrl, target, 8.0))
    err = np.linalg.norm(traces[0].pos - traces[1].pos, axis=2).max()
    assert err < 0.02


def test_torque_free_spin_conserves_energy() -> None:
    fleet = RigidBodyFleet([[0.0, 0.0, 100.0]], dataclasses.replace(
        NO_DRAG, angular_drag_coeff_n_m_s_rad=np.zeros(3)))
    fleet.set_motors_enabled(np.array([False]))
    fleet.state.omega_body_rad_s[:] = [2.0, 0.1, 1.0]
    inertia = PARAMS.inertia_kg_m2
    e0 = 0.5 * np.sum(inertia * fleet.state.omega_body_rad_s[0] ** 2)
    for _ in range(1000):
        fleet.step(np.zeros((1, 4)), DT)
    e1 = 0.5 * np.sum(inertia * fleet.state.omega_body_rad_s[0] ** 2)
    assert abs(e1 - e0) / e0 < 0.01


def test_rates_are_validated_like_pyflyt() -> None:
    validate_rates(250.0, 50.0)
    with pytest.raises(RateError):
        validate_rates(250.0, 60.0)
    with pytest.raises(ValueError):
        make_fleet("rigid", [[0.0, 0.0, 0.0]], physics_rate_hz=250.0, control_rate_hz=100.0)
    fleet = make_fleet("rigid", [[0.0, 0.0, 0.0]], physics_rate_hz=500.0, control_rate_hz=250.0)
    fleet.step(np.zeros((1, 4)), 1.0 / 250.0)  # two physics substeps
    with pytest.raises(RateError):
        fleet.step(np.zeros((1, 4)), 0.003)


def test_constant_wind_pushes_a_hovering_vehicle_downwind_until_it_compensates() -> None:
    fleet = make_fleet("rigid", [[0.0, 0.0, 5.0]], rng=np.random.default_rng(7))
    fleet.set_wind(np.array([4.0, 0.0, 0.0]), gust_std_m_s=0.5)
    ctrl = FlightController(fleet.params, 1)
    trace = simulate(fleet, ctrl, hover_target(1, [0.0, 0.0, 5.0]), 30.0)
    assert trace.pos[:, 0, 0].max() > 0.1  # blown east at first
    assert np.abs(trace.pos[-250:, 0] - [0.0, 0.0, 5.0]).max() < 0.3  # integrator holds it
