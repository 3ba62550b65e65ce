"""The paper's sliding-mode law (eq. 42-45, sign corrected) with section 8.3's gains."""

import numpy as np
from flight_sim import hover_target, simulate, step_metrics

from sim_bridge.flight.control import FlightController
from sim_bridge.flight.fleet import make_fleet
from sim_bridge.flight.sliding_mode import SlidingModeGains, sliding_mode_accel, sliding_surface


def test_corrected_law_drives_sigma_and_the_error_to_zero_on_a_double_integrator() -> None:
    """Ideal translational dynamics: sigma' = -L2 tanh(mu2 sigma), then e_p' = -L1 tanh(mu1 e_p)."""
    gains = SlidingModeGains()
    e_p = np.array([[4.0, -3.0, 2.0]])
    e_v = np.array([[0.0, 1.0, -1.0]])
    dt = 0.001
    sigma0 = np.abs(sliding_surface(e_p, e_v, gains)).max()
    for _ in range(int(8.0 / dt)):
        acc = sliding_mode_accel(e_p, e_v, np.zeros((1, 3)), gains)
        e_v = e_v + acc * dt
        e_p = e_p + e_v * dt
    assert np.abs(sliding_surface(e_p, e_v, gains)).max() < 1e-3 * sigma0
    assert np.abs(e_p).max() < 1e-3
    # The printed sign (+ L2 tanh) diverges from the same start.
    e_p, e_v = np.array([[0.1, 0.0, 0.0]]), np.zeros((1, 3))
    for _ in range(2000):
        th = np.tanh(gains.mu1 * e_p)
        sigma = e_v + gains.l1 * th
        acc = -gains.l1 * gains.mu1 * (1 - th**2) * e_v + gains.l2 * np.tanh(gains.mu2 * sigma)
        e_v, e_p = e_v + acc * dt, e_p + (e_v + acc * dt) * dt
    assert abs(e_p[0, 0]) > 1.0


def test_paper_gains_track_a_target_moving_at_1_m_s_with_bounded_error() -> None:
    fleet = make_fleet("rigid", [[0.0, 0.0, 2.0]])
    ctrl = FlightController(fleet.params, 1)
    target = hover_target(1, [0.0, 0.0, 2.0])
    target.use_sliding_mode[:] = True
    simulate(fleet, ctrl, target, 2.0)
    start = np.array([0.0, 0.0, 2.0])
    vel = np.array([0.6, 0.8, 0.0])  # 1 m/s, north-east

    def move(now_s: float) -> None:
        target.pos_enu_m[0] = start + vel * now_s
        target.vel_enu_m_s[0] = vel

    trace = simulate(fleet, ctrl, target, 20.0, before_step=move)
    err = np.linalg.norm(trace.pos[:, 0] - (start + vel * trace.t[:, None]), axis=1)
    assert err.max() < 0.5  # transient when the target starts moving; measured 0.31 m
    assert err[trace.t > 8.0].max() < 0.03  # steady state; measured 0.010 m (drag)
    speed = np.linalg.norm(trace.vel[trace.t > 8.0, 0], axis=1)
    np.testing.assert_allclose(speed, 1.0, atol=0.02)


def test_sliding_mode_step_converges_with_bounded_speed() -> None:
    fleet = make_fleet("rigid", [[0.0, 0.0, 2.0]])
    ctrl = FlightController(fleet.params, 1)
    target = hover_target(1, [0.0, 0.0, 2.0])
    target.use_sliding_mode[:] = True
    simulate(fleet, ctrl, target, 2.0)
    target.pos_enu_m[0] = [3.0, -2.0, 4.0]
    trace = simulate(fleet, ctrl, target, 8.0)
    assert np.linalg.norm(trace.pos[-1, 0] - [3.0, -2.0, 4.0]) < 0.01
    for axis, (y0, y1) in enumerate([(0.0, 3.0), (0.0, -2.0), (2.0, 4.0)]):
        overshoot, _ = step_metrics(trace.t, trace.pos[:, 0, axis], y0, y1)
        assert overshoot < 0.2  # measured 4 %, 13 %, 8 %
    # On the sliding surface |e_v| <= lambda_max(L1) = 3 m/s (the paper's velocity bound).
    assert np.linalg.norm(trace.vel[:, 0], axis=1).max() < 3.5
