"""Closed-loop simulation helpers for the flight tests (fleet + controller, fixed step).

Imported by the test modules beside it (pytest puts this folder on sys.path)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim_bridge.flight.control import FlightController
from sim_bridge.flight.dynamics import FlightDynamics
from sim_bridge.flight.types import ControlTarget, FloatArray

CONTROL_DT_S = 1.0 / 250.0


@dataclass
class Trace:
    """Logged closed-loop run: t (T,), pos/vel (T,N,3), quat (T,N,4), thrust_n (T,N)."""

    t: FloatArray
    pos: FloatArray
    vel: FloatArray
    quat: FloatArray
    thrust_n: FloatArray
    on_ground: FloatArray


def simulate(
    fleet: FlightDynamics,
    ctrl: FlightController | None,
    target: ControlTarget,
    duration_s: float,
    *,
    dt_s: float = CONTROL_DT_S,
    before_step: Callable[[float], None] | None = None,
    t0_s: float = 0.0,
) -> Trace:
    """Run fleet + controller for duration_s, logging after every control step."""
    steps = round(duration_s / dt_s)
    n = fleet.n
    log_t = np.empty(steps)
    pos = np.empty((steps, n, 3))
    vel = np.empty((steps, n, 3))
    quat = np.empty((steps, n, 4))
    thrust = np.empty((steps, n))
    ground = np.empty((steps, n), dtype=bool)
    for k in range(steps):
        now = t0_s + k * dt_s
        if before_step is not None:
            before_step(now)
        cmd = np.zeros((n, 4)) if ctrl is None else ctrl.compute(fleet.state, target, dt_s)
        fleet.step(cmd, dt_s)
        s = fleet.state
        log_t[k] = now + dt_s
        pos[k], vel[k], quat[k] = s.pos_enu_m, s.vel_enu_m_s, s.quat_wxyz
        thrust[k] = s.rotor_thrust_n.sum(axis=1)
        ground[k] = s.on_ground
    return Trace(log_t, pos, vel, quat, thrust, ground)


def step_metrics(t: FloatArray, y: FloatArray, y0: float, y1: float) -> tuple[float, float]:
    """(overshoot fraction, 2 % settling time [s] from t[0]) of a step y0 -> y1."""
    frac = (y - y0) / (y1 - y0)
    overshoot = max(0.0, float(frac.max()) - 1.0)
    outside = np.nonzero(np.abs(frac - 1.0) > 0.02)[0]
    settle = float(t[outside[-1] + 1] - t[0]) if outside.size else 0.0
    return overshoot, settle


def hover_target(n: int, pos_enu_m: FloatArray, yaw_enu_rad: float = 0.0) -> ControlTarget:
    """Motors on, hold pos_enu_m ((3,) or (N,3) [m ENU]) at the given yaw."""
    target = ControlTarget(n)
    target.motors_on[:] = True
    target.pos_enu_m[:] = pos_enu_m
    target.yaw_enu_rad[:] = yaw_enu_rad
    return target
