"""The compiled per-step kernels (`sim_bridge.flight.kernels`) fly exactly as the numpy
reference forms of `RigidBodyFleet` and `FlightController` they replace.

Each case runs the same closed loop twice, compiled and reference, from the same state and
the same seeded wind, through every target level the controller has (position, velocity +
feed-forward, acceleration-only axes, the sliding-mode law, an extra acceleration, yaw
rate, attitude + thrust, body rates, motors off),
take-off from and touch-down on the ground, rotor saturation (the mixer's anti-windup) and a
vehicle whose motors are disabled mid-flight. The kernels do the reference's arithmetic in
the same order, so the trajectories agree to rounding: 1e-9 m over seconds of flight (an
unstable closed loop would amplify a real difference far past that; a wrong term shows as
centimetres within a step).
"""

from __future__ import annotations

import numpy as np
import pytest

from sim_bridge.flight import kernels
from sim_bridge.flight.control import FlightController
from sim_bridge.flight.rigid_body import RigidBodyFleet
from sim_bridge.flight.types import ControlTarget, FloatArray

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed")

DT_S = 1.0 / 250.0
#: rounding only: the kernels do the same float operations, in the same order
TOL_M = 1e-9

EXTRA_ACC = np.array([[0.3, -0.2, 0.1], [0.0, 0.0, 0.0], [-0.5, 0.4, 0.0], [0.1, 0.1, -0.2]])
SPAWN = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 2.0], [0.0, 4.0, 2.0], [4.0, 4.0, 2.0]])


def _pair(wind: bool) -> tuple[list[RigidBodyFleet], list[FlightController]]:
    fleets, ctrls = [], []
    for compiled in (True, False):
        fleet = RigidBodyFleet(SPAWN, rng=np.random.default_rng(3))
        if wind:
            fleet.set_wind(np.array([2.0, -1.0, 0.0]), gust_std_m_s=0.8)
        ctrl = FlightController(fleet.params, len(SPAWN))
        fleet.compiled = compiled
        ctrl.compiled = compiled
        fleets.append(fleet)
        ctrls.append(ctrl)
    return fleets, ctrls


def _phase_targets(k: int, target: ControlTarget) -> None:
    """Change the targets every 0.6 s through every level of the cascade."""
    n = target.n
    for i in range(n):
        target.clear(i)
    target.motors_on[:] = True
    phase = (k // 150) % 6
    if phase == 0:  # take-off / hover at 3 m, one vehicle with a sliding-mode law
        target.pos_enu_m[:] = SPAWN + np.array([0.0, 0.0, 3.0])
        target.yaw_enu_rad[:] = 0.3
        target.use_sliding_mode[:] = [False, True, False, False]
    elif phase == 1:  # velocity with feed-forward, an acceleration-only axis, yaw rate
        target.pos_enu_m[:, :2] = SPAWN[:, :2] + np.array([6.0, -2.0])
        target.vel_enu_m_s[:, :2] = [1.5, -0.5]
        target.acc_enu_m_s2[:, 2] = 0.4
        target.yaw_rate_rad_s[:] = 0.8
    elif phase == 2:  # attitude + thrust on two, position on the others
        target.pos_enu_m[2:] = SPAWN[2:] + np.array([0.0, 0.0, 2.5])
        target.attitude_quat_wxyz[:2] = [0.98, 0.1, -0.15, 0.05]
        target.thrust_norm[:2] = [0.55, np.nan]
    elif phase == 3:  # body rates alone, and with an attitude (feed-forward)
        target.body_rate_rad_s[:2] = [[0.5, -0.4, 1.0], [3.0, 0.0, -2.0]]
        target.attitude_quat_wxyz[1] = [1.0, 0.0, 0.0, 0.0]
        target.thrust_norm[:2] = 0.5
        target.pos_enu_m[2:] = SPAWN[2:] + np.array([3.0, 3.0, 2.0])
    elif phase == 4:  # a violent yaw demand saturates the rotors; one vehicle motors off
        target.body_rate_rad_s[0] = [0.0, 0.0, 20.0]
        target.thrust_norm[0] = 0.9
        target.pos_enu_m[1:] = SPAWN[1:] + np.array([0.0, 0.0, 2.0])
        target.motors_on[3] = False
    else:  # descend to the ground (touch-down, then resting)
        target.pos_enu_m[:] = SPAWN * np.array([1.0, 1.0, 0.0]) + np.array([0.0, 0.0, -1.0])


def _fly(wind: bool, steps: int, kill_at: int | None = None) -> list[list[FloatArray]]:
    fleets, ctrls = _pair(wind)
    targets = [ControlTarget(len(SPAWN)) for _ in fleets]
    logs: list[list[FloatArray]] = [[], []]
    for k in range(steps):
        for j, (fleet, ctrl, target) in enumerate(zip(fleets, ctrls, targets, strict=True)):
            _phase_targets(k, target)
            if kill_at is not None and k == kill_at:
                fleet.set_motors_enabled(np.array([True, False, True, True]))
            # the coordinator's on-board repulsion term (eq. 45) during the velocity phase
            extra = EXTRA_ACC if (k // 150) % 6 == 1 else None
            cmd = ctrl.compute(fleet.state, target, DT_S, extra_acc_enu_m_s2=extra)
            fleet.step(cmd, DT_S)
            s = fleet.state
            logs[j].append(np.concatenate([
                s.pos_enu_m.ravel(), s.vel_enu_m_s.ravel(), s.quat_wxyz.ravel(),
                s.omega_body_rad_s.ravel(), s.rotor_thrust_n.ravel(), ctrl.thrust_sp_n,
                ctrl.rate_sp_body_rad_s.ravel(), ctrl.attitude_sp_quat_wxyz.ravel(),
                s.on_ground.astype(float)]))
    return logs


@pytest.mark.parametrize("wind", [False, True])
def test_compiled_step_flies_as_the_numpy_reference(wind: bool) -> None:
    compiled, reference = _fly(wind, steps=6 * 150 + 200, kill_at=700)
    a, b = np.array(compiled), np.array(reference)
    assert np.isfinite(a).all()
    # the flight went through everything: airborne, on the ground again, saturated
    assert a[:, 3 * 2 - 1].max() > 2.0  # vehicle 0 climbed
    worst = np.abs(a - b).max()
    assert worst <= TOL_M, f"compiled and numpy forms differ by {worst:g}"


def test_the_compiled_forms_are_used_by_default() -> None:
    fleet = RigidBodyFleet(SPAWN)
    ctrl = FlightController(fleet.params, len(SPAWN))
    assert fleet.compiled and ctrl.compiled
    assert not RigidBodyFleet(SPAWN, integrator="rk4").compiled
