"""Vectorised 6-DOF rigid-body dynamics of N quadrotors (paper eq. 38-41, e3 = [0, 0, 1]).

    p' = v
    v' = -g e3 + (T R e3 + R F_drag_body) / m,   F_drag_body = -D R^T (v - wind)
    R' = R skew(Omega)                           (quaternion: q' = q ⊗ (0, Omega) / 2)
    I Omega' = -Omega x I Omega + tau - D_w Omega

with (T, tau) = A @ t (allocation matrix of sim_bridge.flight.mixer), rotor thrusts t lagging
their commands through a first-order motor model (discretised exactly for a command held over
the step) and clipped to [0, rotor_thrust_max_n].

Integrators (fixed step h = 1 / physics_rate_hz):

- ``"semi_implicit"`` (default): symplectic Euler. v and Omega are advanced with the forces at
  the start of the step, then p with the new v and q with the exact exponential map of the new
  Omega (q <- q ⊗ exp(Omega h / 2)), then q is renormalised. First order, but it conserves
  energy on average, is exact for rotation at a constant rate and costs one force evaluation
  per step; ``tests/sim_bridge/flight/test_flight_integrator.py`` bounds its error against RK4.
- ``"rk4"``: classical Runge-Kutta on (p, v, q, Omega), quaternion renormalised each step.

With numba (a dependency), the semi-implicit step runs as one compiled kernel per step
(`sim_bridge.flight.kernels.rigid_substep`, the same arithmetic per vehicle); the numpy form
below is the reference, and what RK4 uses.

Ground contact (plane z = ground_z_m, the vehicle's reference point = its centre of mass):
a vehicle resting on the ground stays there (v = Omega = 0, level at its yaw) until its thrust's
vertical component exceeds its weight; a vehicle reaching the plane from above is stopped on
it (z = ground, v = Omega = 0, roll and pitch zeroed), so nothing falls through and nothing
bounces.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from sim_bridge.flight import kernels
from sim_bridge.flight.dynamics import (
    SensorNoise,
    WindModel,
    measure_state,
    substeps_for,
    validate_rates,
)
from sim_bridge.flight.mixer import allocation_matrix
from sim_bridge.flight.params import GRAVITY_M_S2, VehicleParams, load_vehicle_params
from sim_bridge.flight.rotation import (
    SMALL_N,
    clamp,
    quat_exp_rate,
    quat_from_yaw,
    quat_multiply,
    rotmat_flat,
    yaw_from_quat,
)
from sim_bridge.flight.types import BoolArray, FleetState, FloatArray

Integrator = Literal["semi_implicit", "rk4"]


class RigidBodyFleet:
    """N rigid-body quadrotors (see the module docstring for the model and integrators).

    spawn_enu_m: (N,3) initial positions [m ENU]; vehicles at or below ground_z_m start resting
    on the ground. spawn_yaw_rad: (N,) initial ENU yaw [rad] (default 0 = facing east).
    rng: generator for gusts and sensor noise (default: seeded with 0, deterministic).
    """

    def __init__(
        self,
        spawn_enu_m: FloatArray,
        params: VehicleParams | None = None,
        *,
        physics_rate_hz: float = 250.0,
        control_rate_hz: float | None = None,
        ground_z_m: float = 0.0,
        integrator: Integrator = "semi_implicit",
        spawn_yaw_rad: FloatArray | None = None,
        sensor_noise: SensorNoise | None = None,
        rng: np.random.Generator | None = None,
    ) -> None:
        validate_rates(physics_rate_hz, control_rate_hz)
        if integrator not in ("semi_implicit", "rk4"):
            raise ValueError(f"integrator must be 'semi_implicit' or 'rk4', got {integrator!r}")
        spawn = np.array(spawn_enu_m, dtype=float).reshape(-1, 3)
        self.n = len(spawn)
        self.params = params if params is not None else load_vehicle_params()
        self.physics_rate_hz = float(physics_rate_hz)
        self.ground_z_m = float(ground_z_m)
        self.integrator: Integrator = integrator
        self.sensor_noise = sensor_noise
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.wind = WindModel(self.n, self._rng)

        grounded = spawn[:, 2] <= self.ground_z_m
        spawn[grounded, 2] = self.ground_z_m
        self.state = FleetState.at_rest(spawn)
        self.state.on_ground = grounded
        if spawn_yaw_rad is not None:
            self.state.quat_wxyz = quat_from_yaw(np.broadcast_to(spawn_yaw_rad, (self.n,)))
        self.motors_enabled = np.ones(self.n, dtype=bool)

        p = self.params
        self._h = 1.0 / self.physics_rate_hz
        self._motor_keep = math.exp(-self._h / p.motor_time_constant_s)
        self._alloc_t = allocation_matrix(p).T.copy()
        self._inertia = np.asarray(p.inertia_kg_m2)
        self._drag = np.asarray(p.linear_drag_coeff_n_s_m)
        self._ang_drag = np.asarray(p.angular_drag_coeff_n_m_s_rad)
        self._inv_mass = 1.0 / p.mass_kg
        self._neg_drag_per_mass = -self._drag / p.mass_kg
        self._inv_inertia = 1.0 / self._inertia
        self._ang_drag_per_inertia = self._ang_drag / self._inertia
        ix, iy, iz = (float(v) for v in self._inertia)
        # (omega omega^T).ravel() @ _gyro = -(omega x I omega) / I for the diagonal inertia.
        self._gyro = np.zeros((9, 3))
        self._gyro[5, 0] = -(iz - iy) / ix
        self._gyro[6, 1] = -(ix - iz) / iy
        self._gyro[1, 2] = -(iy - ix) / iz
        self._all_enabled = True
        self._gyro3 = np.array([self._gyro[5, 0], self._gyro[6, 1], self._gyro[1, 2]])
        self._no_wind = np.zeros((self.n, 3))
        #: the compiled step (`kernels.rigid_substep`) instead of the numpy form
        self.compiled = kernels.AVAILABLE and integrator == "semi_implicit"

    # -- interface -------------------------------------------------------------------------

    def step(self, rotor_thrust_cmd_n: FloatArray, dt_s: float) -> None:
        """Advance by dt_s (whole physics steps) with (N,4) rotor thrust commands [N] held."""
        cmd = np.asarray(rotor_thrust_cmd_n, dtype=float)
        if cmd.shape != (self.n, 4):
            raise ValueError(f"rotor_thrust_cmd_n must have shape ({self.n}, 4), got {cmd.shape}")
        if self.compiled and kernels.usable():
            steps = 1 if dt_s == self._h else substeps_for(dt_s, self.physics_rate_hz)
            for _ in range(steps):
                self._compiled_substep(cmd)
            return
        # First-order motor lag: t <- cmd + (t - cmd) keep = t keep + cmd (1 - keep).
        cmd_in = clamp(cmd, 0.0, self.params.rotor_thrust_max_n) * (1.0 - self._motor_keep)
        if not self._all_enabled:
            cmd_in = np.where(self.motors_enabled[:, None], cmd_in, 0.0)
        if dt_s == self._h:
            self._substep(cmd_in)
            return
        for _ in range(substeps_for(dt_s, self.physics_rate_hz)):
            self._substep(cmd_in)

    def set_motors_enabled(self, mask: BoolArray) -> None:
        """(N,) False stops those vehicles' rotors (their thrust decays with the motor lag)."""
        self.motors_enabled = np.broadcast_to(np.asarray(mask, dtype=bool), (self.n,)).copy()
        self._all_enabled = bool(self.motors_enabled.all())

    def set_wind(
        self,
        mean_enu_m_s: FloatArray,
        gust_std_m_s: float = 0.0,
        gust_time_constant_s: float = 2.0,
    ) -> None:
        """Constant wind (3,) or (N,3) [m/s ENU, where the air moves to] plus random gusts."""
        self.wind.configure(mean_enu_m_s, gust_std_m_s, gust_time_constant_s)

    def measured_state(self) -> FleetState:
        """The state as sensors report it: true state plus ``sensor_noise`` (if configured)."""
        if self.sensor_noise is None:
            return self.state
        return measure_state(self.state, self.sensor_noise, self._rng)

    # -- model -----------------------------------------------------------------------------

    def _derivatives(
        self,
        vel: FloatArray,
        quat: FloatArray,
        omega: FloatArray,
        thrust_n: FloatArray,
        torque_nm: FloatArray,
        wind: FloatArray | None,
    ) -> tuple[FloatArray, FloatArray]:
        """(acceleration [m/s^2 ENU], angular acceleration [rad/s^2 FLU]) at the given state."""
        n = len(vel)
        rot = rotmat_flat(quat).reshape(n, 3, 3)
        v_air = vel if wind is None else vel - wind
        # Body-frame drag and thrust, per unit mass: R^T v_air is the row vector v_air^T R.
        # (Batched 3x3 matmul has the least per-call overhead; einsum wins for large N.)
        small = n <= SMALL_N
        if small:
            v_body = (v_air[:, None, :] @ rot)[:, 0, :]
        else:
            v_body = np.einsum("nji,nj->ni", rot, v_air)
        f_body = v_body * self._neg_drag_per_mass
        f_body[:, 2] += thrust_n * self._inv_mass
        acc = (rot @ f_body[:, :, None])[:, :, 0] if small else np.einsum("nij,nj->ni", rot, f_body)
        acc[:, 2] -= GRAVITY_M_S2
        # (tau - omega x I omega - D omega) / I, the gyroscopic term as one matrix product.
        gyro = (omega[:, :, None] * omega[:, None, :]).reshape(n, 9) @ self._gyro
        ang_acc = torque_nm * self._inv_inertia + gyro - self._ang_drag_per_inertia * omega
        return acc, ang_acc

    def _substep(self, cmd_in: FloatArray) -> None:
        s = self.state
        h = self._h
        s.rotor_thrust_n = s.rotor_thrust_n * self._motor_keep + cmd_in
        wrench = s.rotor_thrust_n @ self._alloc_t
        thrust, torque = wrench[:, 0], wrench[:, 1:]
        wind = self.wind.advance(h) if self.wind.active else None

        if self.integrator == "semi_implicit":
            acc, ang_acc = self._derivatives(
                s.vel_enu_m_s, s.quat_wxyz, s.omega_body_rad_s, thrust, torque, wind
            )
            vel = s.vel_enu_m_s + acc * h
            pos = s.pos_enu_m + vel * h
            omega = s.omega_body_rad_s + ang_acc * h
            quat = quat_multiply(s.quat_wxyz, quat_exp_rate(omega, h))
        else:
            pos, vel, quat, omega, acc = self._rk4(thrust, torque, wind)
        quat /= np.sqrt((quat * quat).sum(axis=1))[:, None]
        self._apply_ground(pos, vel, quat, omega, acc)

    def _compiled_substep(self, cmd: FloatArray) -> None:
        """`_substep` as one compiled kernel (motor lag and enable mask included)."""
        s = self.state
        p = self.params
        wind = self.wind.advance(self._h) if self.wind.active else None
        rotor, pos, vel, quat, omega, acc, ground = kernels.rigid_substep(
            s.rotor_thrust_n, cmd, self.motors_enabled, p.rotor_thrust_max_n,
            self._motor_keep, self._alloc_t, s.pos_enu_m, s.vel_enu_m_s, s.quat_wxyz,
            s.omega_body_rad_s, self._no_wind if wind is None else wind, wind is not None,
            s.on_ground, self._neg_drag_per_mass, self._inv_mass, self._gyro3,
            self._inv_inertia, self._ang_drag_per_inertia, self._h, GRAVITY_M_S2,
            self.ground_z_m)
        s.rotor_thrust_n = rotor
        if ground:
            self._apply_ground(pos, vel, quat, omega, acc)
        else:
            s.pos_enu_m, s.vel_enu_m_s, s.quat_wxyz, s.omega_body_rad_s = pos, vel, quat, omega

    def _rk4(
        self, thrust: FloatArray, torque: FloatArray, wind: FloatArray | None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        s = self.state
        h = self._h
        p0, v0, q0, w0 = s.pos_enu_m, s.vel_enu_m_s, s.quat_wxyz, s.omega_body_rad_s

        def qdot(q: FloatArray, w: FloatArray) -> FloatArray:
            return 0.5 * quat_multiply(q, np.concatenate((np.zeros((len(w), 1)), w), axis=1))

        a1, b1 = self._derivatives(v0, q0, w0, thrust, torque, wind)
        k1 = (v0, a1, qdot(q0, w0), b1)
        v2, q2, w2 = v0 + 0.5 * h * a1, q0 + 0.5 * h * k1[2], w0 + 0.5 * h * b1
        a2, b2 = self._derivatives(v2, q2, w2, thrust, torque, wind)
        k2 = (v2, a2, qdot(q2, w2), b2)
        v3, q3, w3 = v0 + 0.5 * h * a2, q0 + 0.5 * h * k2[2], w0 + 0.5 * h * b2
        a3, b3 = self._derivatives(v3, q3, w3, thrust, torque, wind)
        k3 = (v3, a3, qdot(q3, w3), b3)
        v4, q4, w4 = v0 + h * a3, q0 + h * k3[2], w0 + h * b3
        a4, b4 = self._derivatives(v4, q4, w4, thrust, torque, wind)
        k4 = (v4, a4, qdot(q4, w4), b4)
        out = [
            x0 + (h / 6.0) * (d1 + 2.0 * d2 + 2.0 * d3 + d4)
            for x0, d1, d2, d3, d4 in zip((p0, v0, q0, w0), k1, k2, k3, k4, strict=True)
        ]
        return out[0], out[1], out[2], out[3], a1

    def _apply_ground(
        self, pos: FloatArray, vel: FloatArray, quat: FloatArray, omega: FloatArray, acc: FloatArray
    ) -> None:
        s = self.state
        g = self.ground_z_m
        was_grounded = s.on_ground
        if not was_grounded.any() and pos[:, 2].min() > g:
            # Everyone airborne and above the ground: nothing to hold.
            s.pos_enu_m, s.vel_enu_m_s, s.quat_wxyz, s.omega_body_rad_s = pos, vel, quat, omega
            return
        # A resting vehicle lifts off only when thrust beats weight (acc > 0 upward).
        stays = was_grounded & (acc[:, 2] <= 0.0)
        if stays.all():
            # Everyone resting and staying: only the rotor thrusts changed.
            s.vel_enu_m_s, s.omega_body_rad_s = np.zeros_like(vel), np.zeros_like(omega)
            return
        touches = ~stays & (pos[:, 2] <= g)
        held = stays | touches
        if np.any(held):
            # Touch-down levels the airframe at its yaw; resting ones keep their attitude.
            level = quat_from_yaw(yaw_from_quat(quat))
            quat = np.where(touches[:, None], level, np.where(stays[:, None], s.quat_wxyz, quat))
            pos[held, 2] = g
            vel[held] = 0.0
            omega[held] = 0.0
            # Resting vehicles do not slide.
            pos[stays] = s.pos_enu_m[stays]
        s.pos_enu_m, s.vel_enu_m_s, s.quat_wxyz, s.omega_body_rad_s = pos, vel, quat, omega
        s.on_ground = held
