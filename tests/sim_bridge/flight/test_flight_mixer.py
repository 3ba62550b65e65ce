"""X mixer: allocation round trip and saturation priorities."""

import numpy as np

from sim_bridge.flight.mixer import XMixer, allocation_matrix, mix_x
from sim_bridge.flight.params import load_vehicle_params

PARAMS = load_vehicle_params()


def test_unsaturated_wrench_round_trips_through_rotor_thrusts() -> None:
    rng = np.random.default_rng(3)
    thrust = rng.uniform(10.0, 25.0, 50)
    torque = rng.uniform(-0.3, 0.3, (50, 3)) * [1.0, 1.0, 0.2]
    rotor = mix_x(thrust, torque, PARAMS)
    assert np.all(rotor > 0.0) and np.all(rotor < PARAMS.rotor_thrust_max_n)
    back = rotor @ allocation_matrix(PARAMS).T
    np.testing.assert_allclose(back[:, 0], thrust, atol=1e-9)
    np.testing.assert_allclose(back[:, 1:], torque, atol=1e-9)


def test_rotor_layout_matches_px4_quad_x() -> None:
    mixer = XMixer(PARAMS)
    # Positive roll (about FLU x) lifts the left side: the left rotors push harder.
    rotor = mixer.mix(np.array([20.0]), np.array([[0.2, 0.0, 0.0]]))[0]
    assert rotor[1] > rotor[0] and rotor[2] > rotor[3]  # rear-left, front-left up
    # Positive pitch (FLU y, nose down) needs the rear rotors harder.
    rotor = mixer.mix(np.array([20.0]), np.array([[0.0, 0.2, 0.0]]))[0]
    assert rotor[1] > rotor[2] and rotor[3] > rotor[0]
    # Positive yaw (counter-clockwise) needs the clockwise rotors (2, 3) harder.
    rotor = mixer.mix(np.array([20.0]), np.array([[0.0, 0.0, 0.05]]))[0]
    assert rotor[2] > rotor[0] and rotor[3] > rotor[1]


def test_saturation_sacrifices_yaw_and_keeps_thrust_roll_pitch() -> None:
    mixer = XMixer(PARAMS)
    thrust = np.array([30.0])
    torque = np.array([[0.3, -0.2, 1.0]])  # yaw far beyond what the rotors can give
    rotor = mixer.mix(thrust, torque)
    assert np.all(rotor >= 0.0) and np.all(rotor <= PARAMS.rotor_thrust_max_n + 1e-12)
    got_thrust, got_torque = mixer.wrench(rotor)
    assert abs(got_thrust[0] - 30.0) < 1e-9
    np.testing.assert_allclose(got_torque[0, :2], [0.3, -0.2], atol=1e-9)
    assert 0.0 < got_torque[0, 2] < 1.0  # yaw reduced, same sign


def test_thrust_beyond_range_shifts_collective_but_keeps_roll() -> None:
    mixer = XMixer(PARAMS)
    rotor = mixer.mix(np.array([40.0]), np.array([[0.5, 0.0, 0.0]]))
    got_thrust, got_torque = mixer.wrench(rotor)
    assert got_thrust[0] < 40.0
    assert abs(got_torque[0, 0] - 0.5) < 1e-9
    assert rotor.max() <= PARAMS.rotor_thrust_max_n + 1e-12
