"""The section-8 tracking law (corrected eq. 45) and the flatness map (eq. 46-51)."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_swarm.coverage.tracking import (
    GRAVITY_M_S2,
    TrackingLaw,
    collective_thrust,
    flat_attitude,
    limit_tilt,
    repulsion_accel,
    tracking_accel,
)

PAPER = TrackingLaw.of([2, 2.5, 3], [2.5, 3, 4], [1, 1, 1], 2.0, 1.5, 0.5)


def _lawnmower(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A target moving north at 1 m/s, then east at 1 m/s after 10 s (a corner)."""
    if t < 10.0:
        return np.array([0.0, t, 2.0]), np.array([0.0, 1.0, 0.0]), np.zeros(3)
    return np.array([t - 10.0, 10.0, 2.0]), np.array([1.0, 0.0, 0.0]), np.zeros(3)


def _fly_point_mass(law: TrackingLaw, p0, t_end: float, dt: float = 0.002,
                    control_dt: float = 0.02):
    """A double integrator p'' = a_des/m - g e3 (gravity and thrust of the law), the law
    sampled at 50 Hz with a zero-order hold; returns times, |p - c|, |v|."""
    p, v = np.array([p0], dtype=float), np.zeros((1, 3))
    acc = np.zeros((1, 3))
    ts, errs, speeds = [], [], []
    hold_steps = round(control_dt / dt)
    for k in range(int(t_end / dt)):
        t = k * dt
        c, c_dot, c_ddot = _lawnmower(t)
        if k % hold_steps == 0:
            acc = tracking_accel(law, p, v, c[None], c_dot[None], c_ddot[None])
        v = v + (acc - GRAVITY_M_S2 * np.array([0, 0, 1.0])) * dt
        p = p + v * dt
        ts.append(t)
        errs.append(float(np.linalg.norm(p[0] - c)))
        speeds.append(float(np.linalg.norm(v[0])))
    return np.array(ts), np.array(errs), np.array(speeds)


def test_closed_loop_converges_to_a_moving_target_and_through_a_corner() -> None:
    t, err, speed = _fly_point_mass(PAPER, [3.0, -4.0, 0.0], 20.0)
    assert err[0] > 4.0
    assert err[(t > 6.0) & (t < 9.9)].max() < 0.02  # locked on before the corner
    assert err[(t > 10.0)].max() < 0.5  # the corner costs a small transient only
    assert err[-1] < 0.02
    # while far, the speed is bounded by |c'| + |L1| (the sliding surface's velocity bound)
    assert speed.max() <= 1.0 + np.linalg.norm(PAPER.l1_diag) + 0.2


def test_sign_the_printed_eq45_diverges_and_the_corrected_one_drives_sigma_down() -> None:
    pos, vel = np.array([[1.0, -0.5, 0.3]]), np.array([[0.2, 0.1, -0.4]])
    c, c_dot, c_ddot = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))
    e_p, e_v = pos - c, vel - c_dot
    sigma = e_v + PAPER.l1_diag * np.tanh(PAPER.mu1 * e_p)
    acc = tracking_accel(PAPER, pos, vel, c, c_dot, c_ddot)
    # sigma' = a/m - g e3 - c'' + L1 mu1 sech^2(mu1 e_p) e_v  (the derivative of eq. 44)
    sech2 = 1.0 - np.tanh(PAPER.mu1 * e_p) ** 2
    sigma_dot = acc - GRAVITY_M_S2 * np.array([0, 0, 1.0]) + PAPER.l1_diag * PAPER.mu1 * sech2 * e_v
    np.testing.assert_allclose(sigma_dot, -PAPER.l2_diag * np.tanh(PAPER.mu2 * sigma))
    assert float((sigma * sigma_dot).sum()) < 0.0
    # the printed "+ L2 tanh(mu2 sigma)" flips the feedback: sigma grows
    printed = acc + 2.0 * PAPER.l2_diag * np.tanh(PAPER.mu2 * sigma)
    sigma_dot_printed = (printed - GRAVITY_M_S2 * np.array([0, 0, 1.0])
                         + PAPER.l1_diag * PAPER.mu1 * sech2 * e_v)
    assert float((sigma * sigma_dot_printed).sum()) > 0.0


def test_hover_at_the_target_needs_exactly_gravity() -> None:
    acc = tracking_accel(PAPER, [[1, 2, 3]], [[0, 0, 0]], [[1, 2, 3]], [[0, 0, 0]], [[0, 0, 0]])
    np.testing.assert_allclose(acc, [[0, 0, GRAVITY_M_S2]])


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_flatness_puts_the_thrust_axis_along_a_des_with_the_reference_yaw(yaw) -> None:
    rng = np.random.default_rng(3)
    force = rng.normal(size=(20, 3)) + np.array([0, 0, 12.0])
    rot = flat_attitude(force, yaw)
    for r, f in zip(rot, force, strict=True):
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
        np.testing.assert_allclose(r[:, 2], f / np.linalg.norm(f), atol=1e-12)
        # x_B is perpendicular to y_C: the heading of x_B's horizontal part is psi
        assert np.arctan2(r[1, 0], r[0, 0]) == pytest.approx(yaw, abs=1e-9)
    # eq. 51 with the current attitude equal to the desired one: T = |a_des|
    np.testing.assert_allclose(collective_thrust(force, rot), np.linalg.norm(force, axis=1))
    # a level vehicle: only the projection on its current body z counts
    level = np.repeat(np.eye(3)[None], len(force), axis=0)
    np.testing.assert_allclose(collective_thrust(force, level), force[:, 2])


def test_repulsion_pushes_apart_only_inside_d_c() -> None:
    pos = np.array([[0.0, 0.0, 2.0], [0.3, 0.0, 2.0], [5.0, 0.0, 2.0]])
    rep = repulsion_accel(pos, [1, 1, 1], 0.5)
    assert rep[0, 0] < 0 < rep[1, 0]
    assert rep[0, 0] == pytest.approx(-(0.25 - 0.09))
    np.testing.assert_allclose(rep[2], 0.0)


def test_limit_tilt_keeps_the_vertical_part() -> None:
    acc = limit_tilt([[30.0, 0.0, 9.8], [0.0, 0.0, -5.0]], np.radians(35), 3.0)
    assert np.degrees(np.arctan2(np.hypot(*acc[0, :2]), acc[0, 2])) == pytest.approx(35.0)
    assert acc[0, 2] == 9.8 and acc[1, 2] == 3.0


def test_bad_gains_are_refused() -> None:
    with pytest.raises(ValueError, match="l1"):
        TrackingLaw.of([1, 2], [1, 1, 1], [1, 1, 1], 1.0, 1.0, 0.5)
    with pytest.raises(ValueError, match="mu1"):
        TrackingLaw.of([1, 1, 1], [1, 1, 1], [1, 1, 1], 0.0, 1.0, 0.5)
