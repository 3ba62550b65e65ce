"""Vectorised PX4-style flight controller for N quadrotors: ControlTarget -> rotor thrusts.

Cascade, per vehicle (PX4's PositionControl + attitude + rate controllers, in ENU/FLU):

1. position P -> velocity setpoint (+ velocity feed-forward), limited to the horizontal and
   vertical velocity limits; per-axis NaN masking as PX4: position+velocity = feed-forward,
   velocity only, acceleration only (no velocity loop on that axis);
2. velocity PID (tracking anti-windup, derivative on the measured acceleration) -> acceleration
   setpoint (+ acceleration feed-forward), limited; or, where ``use_sliding_mode`` is set and a
   position is given, the paper's sliding-mode law (``sim_bridge.flight.sliding_mode``);
3. differential flatness (eq. 46-51): force f = m (a + g e3) with its tilt limited,
   z_B,des = f / |f|, x_B,des from the yaw through y_C = [-sin psi, cos psi, 0], collective
   thrust T = f . R e3;
4. attitude P on the quaternion error -> body rates (+ yaw-rate feed-forward), limited;
5. body-rate PI -> angular acceleration -> torque tau = I alpha + Omega x I Omega;
6. X mixer (thrust/roll/pitch before yaw) -> (N,4) rotor thrusts [N].

Steps 1-3 run at ``position_rate_hz`` (50 Hz, PX4's mc_pos_control rate in SITL), steps 4-6
on every call at ``control_rate_hz`` (250 Hz); the ratio must be a whole number.

Attitude targets (``attitude_quat_wxyz`` + ``thrust_norm``) enter at step 4, body-rate targets
(``body_rate_rad_s`` + ``thrust_norm``) at step 5; thrust_norm 0..1 maps linearly onto
0..4 rotor_thrust_max_n. ``motors_on`` False gives zero thrust and resets the integrators.

With numba (a dependency), steps 1-3 and steps 4-5 with the plain mix run as compiled kernels
(`sim_bridge.flight.kernels.position_loop` and ``inner_loop``, the same arithmetic per
vehicle); the numpy form below is the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim_bridge.flight import kernels
from sim_bridge.flight.dynamics import RateError, validate_rates
from sim_bridge.flight.mixer import XMixer
from sim_bridge.flight.params import GRAVITY_M_S2, VehicleParams
from sim_bridge.flight.rotation import (
    clamp,
    quat_conj_multiply,
    quat_from_euler,
    rotmat_flat,
    wrap_angle,
)
from sim_bridge.flight.sliding_mode import SlidingModeGains, sliding_mode_accel
from sim_bridge.flight.types import BoolArray, ControlTarget, FleetState, FloatArray


def _vec3(x: tuple[float, float, float] | FloatArray) -> FloatArray:
    return np.array(x, dtype=float).reshape(3)


@dataclass(frozen=True)
class ControllerGains:
    """Cascade gains (PX4 x500 defaults where PX4 has a physical equivalent).

    Position P [1/s] (MPC_XY_P, MPC_Z_P); velocity PID on acceleration [1/s, 1/s^2, -]
    (MPC_XY_VEL_*_ACC, MPC_Z_VEL_*_ACC); attitude P [1/s] (MC_ROLL_P, MC_PITCH_P, MC_YAW_P);
    body-rate PI as angular-acceleration gains [1/s, 1/s^2], body FLU x, y, z.
    """

    pos_p: FloatArray = field(default_factory=lambda: _vec3((0.95, 0.95, 1.0)))
    vel_p: FloatArray = field(default_factory=lambda: _vec3((1.8, 1.8, 4.0)))
    vel_i: FloatArray = field(default_factory=lambda: _vec3((0.4, 0.4, 2.0)))
    vel_d: FloatArray = field(default_factory=lambda: _vec3((0.2, 0.2, 0.0)))
    vel_int_max_m_s2: FloatArray = field(default_factory=lambda: _vec3((3.0, 3.0, 6.0)))
    vel_i_err_scale_m_s: float = 1.0
    accel_filter_hz: float = 8.0
    att_p: FloatArray = field(default_factory=lambda: _vec3((6.5, 6.5, 2.8)))
    rate_p: FloatArray = field(default_factory=lambda: _vec3((20.0, 20.0, 10.0)))
    rate_i: FloatArray = field(default_factory=lambda: _vec3((10.0, 10.0, 5.0)))
    rate_int_max_rad_s2: FloatArray = field(default_factory=lambda: _vec3((10.0, 10.0, 5.0)))

    def __post_init__(self) -> None:
        for name in (
            "pos_p", "vel_p", "vel_i", "vel_d", "vel_int_max_m_s2",
            "att_p", "rate_p", "rate_i", "rate_int_max_rad_s2",
        ):
            arr = _vec3(getattr(self, name))
            if np.any(~np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"ControllerGains.{name}: expected 3 non-negative numbers")
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class ControlLimits:
    """Flight envelope the controller enforces (PX4 parameter defaults in brackets).

    Horizontal speed [MPC_XY_VEL_MAX 12 m/s], climb [MPC_Z_VEL_MAX_UP 3 m/s], descent
    [MPC_Z_VEL_MAX_DN 1.5 m/s], horizontal acceleration [MPC_ACC_HOR 3 m/s^2], vertical
    acceleration up/down [MPC_ACC_UP_MAX 4, MPC_ACC_DOWN_MAX 3 m/s^2], tilt [MPC_TILTMAX_AIR
    45 deg], body rates [MC_*RATE_MAX 220/220/200 deg/s], minimum collective thrust as a
    fraction of the maximum [MPC_THR_MIN 0.12; lower here so landing stays gentle].
    """

    vel_max_xy_m_s: float = 12.0
    vel_max_up_m_s: float = 3.0
    vel_max_down_m_s: float = 1.5
    acc_max_xy_m_s2: float = 3.0
    acc_max_up_m_s2: float = 4.0
    acc_max_down_m_s2: float = 3.0
    tilt_max_rad: float = math.radians(45.0)
    rate_max_rad_s: FloatArray = field(
        default_factory=lambda: np.radians(np.array([220.0, 220.0, 200.0]))
    )
    thrust_min_norm: float = 0.05

    def __post_init__(self) -> None:
        for name in (
            "vel_max_xy_m_s", "vel_max_up_m_s", "vel_max_down_m_s", "acc_max_xy_m_s2",
            "acc_max_up_m_s2", "acc_max_down_m_s2",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"ControlLimits.{name} must be positive")
        if not 0 < self.tilt_max_rad < math.radians(89.0):
            raise ValueError("ControlLimits.tilt_max_rad must be in (0, 89 deg)")
        if not 0 <= self.thrust_min_norm < 1:
            raise ValueError("ControlLimits.thrust_min_norm must be in [0, 1)")
        object.__setattr__(self, "rate_max_rad_s", _vec3(self.rate_max_rad_s))


def _fmax(col: FloatArray) -> float:
    """Largest non-NaN value of a 1-D array; NaN only if every entry is NaN."""
    return float(np.fmax.reduce(col))


def _limit_xy_norm(vec: FloatArray, max_norm: float) -> FloatArray:
    """Scale the horizontal part of (N,3) vectors down to at most max_norm (in place)."""
    norm = np.hypot(vec[:, 0], vec[:, 1])
    scale = np.minimum(1.0, max_norm / np.maximum(norm, 1e-12))
    vec[:, :2] *= scale[:, None]
    return vec


class FlightController:
    """The cascade of the module docstring for N vehicles sharing one VehicleParams.

    ``compute(state, target, dt_s)`` returns (N,4) rotor thrust commands [N] in the mixer's
    rotor order; call it once per control period dt_s [s] (1 / ``control_rate_hz``). As in PX4,
    the attitude and rate loops run on every call and the position/velocity loops (steps 1-3)
    on every ``control_rate_hz / position_rate_hz``-th call, over the time since their last run;
    in between, the attitude loop tracks the held attitude setpoint and projects the held force
    on the current body z. A change of a vehicle's mode or motors runs the position loop at once.
    ``limits`` may be replaced at any time (the autopilot lowers them for take-off and landing).
    """

    def __init__(
        self,
        params: VehicleParams,
        n: int,
        *,
        gains: ControllerGains | None = None,
        smc: SlidingModeGains | None = None,
        limits: ControlLimits | None = None,
        control_rate_hz: float = 250.0,
        position_rate_hz: float = 50.0,
    ) -> None:
        try:
            validate_rates(control_rate_hz, position_rate_hz)
        except RateError as exc:
            raise RateError(
                f"control_rate_hz ({control_rate_hz}) must be a positive whole multiple of "
                f"position_rate_hz ({position_rate_hz})"
            ) from exc
        self.params = params
        self.n = n
        self.gains = gains if gains is not None else ControllerGains()
        self.smc = smc if smc is not None else SlidingModeGains()
        self.limits = limits if limits is not None else ControlLimits()
        self.mixer = XMixer(params)
        self.control_rate_hz = float(control_rate_hz)
        self.position_rate_hz = float(position_rate_hz)
        self.position_every = round(control_rate_hz / position_rate_hz)
        self._inertia = np.asarray(params.inertia_kg_m2)
        ix, iy, iz = (float(v) for v in self._inertia)
        # (omega omega^T).ravel() @ _gyro = omega x (I omega) for the diagonal inertia.
        self._gyro = np.zeros((9, 3))
        self._gyro[5, 0], self._gyro[6, 1], self._gyro[1, 2] = iz - iy, ix - iz, iy - ix
        self._gyro3 = np.array([iz - iy, ix - iz, iy - ix])
        self._no_mode = np.zeros(n, dtype=bool)
        self._no_limit = np.zeros((n, 3), dtype=bool)
        self._no_extra = np.zeros((n, 3))
        self._limits_key: ControlLimits | None = None
        self._limits_vec = np.zeros(7)
        #: steps 4-5 as the compiled `kernels.inner_loop` instead of the numpy form
        self.compiled = kernels.AVAILABLE
        self._att_gain_pos = 2.0 * self.gains.att_p
        self._rate_i_dt: tuple[float, FloatArray] = (0.0, np.zeros(3))
        self._vel_int = np.zeros((n, 3))
        self._rate_int = np.zeros((n, 3))
        self._acc_est = np.zeros((n, 3))
        self._vel_prev = np.full((n, 3), np.nan)
        self._yaw_sp = np.full(n, np.nan)
        self._all_pos_mode = np.ones(n, dtype=bool)
        # Held outputs of the position loop and its schedule.
        self._force_sp_n = np.zeros((n, 3))
        self._q_pos_sp = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
        self._yaw_rate_ff = np.zeros(n)
        self._yaw_ff_active = False
        self._since_pos_s = 0.0
        self._calls = 0
        self._pos_due = True
        self._last_pos_mode: BoolArray | None = None
        self._last_motors_on: BoolArray | None = None
        # Last outputs, for telemetry (ATTITUDE_TARGET) and tests.
        self.attitude_sp_quat_wxyz = self._q_pos_sp.copy()
        self.rate_sp_body_rad_s = np.zeros((n, 3))
        self.thrust_sp_n = np.zeros(n)
        self.acc_sp_enu_m_s2 = np.zeros((n, 3))

    def reset(self, mask: BoolArray) -> None:
        """Clear integrators and the held yaw of the masked vehicles (on arm/disarm)."""
        self._clear(np.broadcast_to(np.asarray(mask, dtype=bool), (self.n,)))
        self._pos_due = True

    def _clear(self, m: BoolArray) -> None:
        self._vel_int[m] = 0.0
        self._rate_int[m] = 0.0
        self._acc_est[m] = 0.0
        self._vel_prev[m] = np.nan
        self._yaw_sp[m] = np.nan

    def compute(
        self,
        state: FleetState,
        target: ControlTarget,
        dt_s: float,
        extra_acc_enu_m_s2: FloatArray | None = None,
    ) -> FloatArray:
        """(N,4) rotor thrust commands [N] driving ``state`` toward ``target`` over dt_s [s].

        extra_acc_enu_m_s2: optional (N,3) acceleration added after the position controller
        (eq. 45's repulsion term, when the coordinator computes it on board).
        """
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        p, lim = self.params, self.limits
        motors_on = target.motors_on
        all_on = bool(motors_on.all())
        if not all_on and not motors_on.any():
            return self._all_off()
        if all_on:
            if self._last_motors_on is not None:
                self._pos_due = True
                self._last_motors_on = None
        elif self._last_motors_on is None or not np.array_equal(motors_on, self._last_motors_on):
            self._pos_due = True
            self._last_motors_on = motors_on.copy()

        # A target level is "requested" when its first component is finite.
        any_att = not math.isnan(_fmax(target.attitude_quat_wxyz[:, 0]))
        any_rate = not math.isnan(_fmax(target.body_rate_rad_s[:, 0]))
        if any_att or any_rate:
            rate_mode = np.isfinite(target.body_rate_rad_s[:, 0])
            att_mode = np.isfinite(target.attitude_quat_wxyz[:, 0])
            pos_mode = ~(att_mode | rate_mode)
            last = self._last_pos_mode
            if last is None or not np.array_equal(last, pos_mode):
                self._pos_due = True
                self._last_pos_mode = pos_mode
        else:
            pos_mode = self._all_pos_mode
            if self._last_pos_mode is not None:
                self._pos_due = True
                self._last_pos_mode = None

        quat = state.quat_wxyz
        self._since_pos_s += dt_s
        self._calls += 1
        position_due = self._pos_due or self._calls >= self.position_every
        if self.compiled and kernels.usable():
            if position_due:
                self._position_compiled(state, target, pos_mode, extra_acc_enu_m_s2)
            if any_att or any_rate:
                thrust, q_sp, rate_sp, torque, rotor = self._inner_compiled(
                    state, target, dt_s, pos_mode, att_mode, rate_mode)
            else:
                thrust, q_sp, rate_sp, torque, rotor = self._inner_compiled(
                    state, target, dt_s, pos_mode, self._no_mode, self._no_mode)
            return self._mix(thrust, torque, q_sp, rate_sp, motors_on, all_on, rotor)
        rot = rotmat_flat(quat)  # (N,9) row-major
        if position_due:
            self._position_loop(state, target, rot, pos_mode, extra_acc_enu_m_s2)

        # --- thrust along the current body z, attitude setpoint ------------------------------
        force = self._force_sp_n
        thrust = (force * rot[:, 2::3]).sum(axis=1)
        q_sp = self._q_pos_sp
        if any_att or any_rate:
            thrust_norm = np.where(
                np.isfinite(target.thrust_norm), target.thrust_norm, p.hover_thrust_norm
            )
            thrust_att = np.minimum(np.maximum(thrust_norm, 0.0), 1.0) * p.thrust_max_n
            thrust = np.where(pos_mode, thrust, thrust_att)
        if any_att:
            q_target = np.where(att_mode[:, None], target.attitude_quat_wxyz, 1.0)
            q_target = q_target / np.sqrt((q_target * q_target).sum(axis=1))[:, None]
            q_sp = np.where(att_mode[:, None], q_target, q_sp)
        thrust_max_n = p.thrust_max_n
        thrust = np.minimum(np.maximum(thrust, lim.thrust_min_norm * thrust_max_n), thrust_max_n)

        # --- attitude P -> body rates ---------------------------------------------------------
        q_err = quat_conj_multiply(quat, q_sp)
        # 2 sign(q_w) q_vec: the shorter way round (q and -q are the same attitude).
        rate_sp = np.copysign(self._att_gain_pos, q_err[:, :1]) * q_err[:, 1:]
        if self._yaw_ff_active:
            # Yaw-rate feed-forward about world z, expressed in the body frame (row 2 of R).
            rate_sp += rot[:, 6:9] * self._yaw_rate_ff[:, None]
        if any_rate:
            # Body rates alone replace the attitude loop; with an attitude they feed forward.
            body_rate = np.where(rate_mode[:, None], target.body_rate_rad_s, 0.0)
            rate_sp = np.where((rate_mode & ~att_mode)[:, None], body_rate, rate_sp + body_rate)
        rate_max = lim.rate_max_rad_s
        rate_sp = np.minimum(np.maximum(rate_sp, -rate_max), rate_max)

        torque = self._rate_control(state.omega_body_rad_s, rate_sp, dt_s)
        return self._mix(thrust, torque, q_sp, rate_sp, motors_on, all_on)

    def _inner_compiled(
        self, state: FleetState, target: ControlTarget, dt_s: float, pos_mode: BoolArray,
        att_mode: BoolArray, rate_mode: BoolArray,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray | None]:
        """Thrust, attitude P and body-rate PI of every vehicle (`kernels.inner_loop`):
        (thrust (N,) [N], attitude setpoint (N,4), rate setpoint (N,3), torque (N,3), rotor
        thrusts (N,4) of the plain inverse mix, None if one saturates)."""
        g, lim, p = self.gains, self.limits, self.params
        if self._rate_i_dt[0] != dt_s:
            self._rate_i_dt = (dt_s, g.rate_i * dt_s)
        mixer = self.mixer
        any_limited = mixer.any_limited and mixer.limited.shape == self._rate_int.shape
        thrust, q_sp, rate_sp, self._rate_int, torque, rotor, fits = kernels.inner_loop(
            state.quat_wxyz, state.omega_body_rad_s, self._force_sp_n, self._q_pos_sp,
            pos_mode, att_mode, rate_mode, target.attitude_quat_wxyz, target.body_rate_rad_s,
            target.thrust_norm, p.hover_thrust_norm, p.thrust_max_n,
            lim.thrust_min_norm * p.thrust_max_n, self._yaw_rate_ff, self._yaw_ff_active,
            self._att_gain_pos, lim.rate_max_rad_s, g.rate_p, self._rate_i_dt[1],
            g.rate_int_max_rad_s2, self._rate_int,
            mixer.limited if any_limited else self._no_limit, any_limited, self._inertia,
            self._gyro3, mixer.torque_columns, mixer.rotor_max_n)
        return thrust, q_sp, rate_sp, torque, rotor if fits else None

    def _position_compiled(
        self, state: FleetState, target: ControlTarget, pos_mode: BoolArray,
        extra_acc_enu_m_s2: FloatArray | None,
    ) -> None:
        """`_position_loop` as the compiled `kernels.position_loop`."""
        dt_s = self._since_pos_s
        self._since_pos_s = 0.0
        self._calls = 0
        self._pos_due = False
        g, lim, smc = self.gains, self.limits, self.smc
        if self._limits_key is not lim:
            self._limits_vec = np.array([
                lim.vel_max_xy_m_s, lim.vel_max_up_m_s, lim.vel_max_down_m_s,
                lim.acc_max_xy_m_s2, lim.acc_max_up_m_s2, lim.acc_max_down_m_s2,
                math.tan(lim.tilt_max_rad)])
            self._limits_key = lim
        alpha = dt_s / (dt_s + 1.0 / (2.0 * math.pi * g.accel_filter_hz))
        extra = extra_acc_enu_m_s2
        (self.acc_sp_enu_m_s2, self._force_sp_n, self._q_pos_sp, self._yaw_sp,
         self._yaw_rate_ff, self._vel_int, self._acc_est, self._vel_prev,
         self._yaw_ff_active) = kernels.position_loop(
            state.pos_enu_m, state.vel_enu_m_s, state.quat_wxyz, target.pos_enu_m,
            target.vel_enu_m_s, target.acc_enu_m_s2, target.yaw_enu_rad, target.yaw_rate_rad_s,
            pos_mode, target.use_sliding_mode, self._no_extra if extra is None else extra,
            extra is not None, self._vel_int, self._acc_est, self._vel_prev, self._yaw_sp,
            dt_s, alpha, g.pos_p, g.vel_p, g.vel_i, g.vel_d, g.vel_int_max_m_s2,
            g.vel_i_err_scale_m_s, self._limits_vec, smc.l1, smc.l2, smc.mu1, smc.mu2,
            self.params.mass_kg, GRAVITY_M_S2)

    def _mix(
        self, thrust: FloatArray, torque: FloatArray, q_sp: FloatArray, rate_sp: FloatArray,
        motors_on: BoolArray, all_on: bool, unsaturated: FloatArray | None = None,
    ) -> FloatArray:
        """Step 6 and the outputs kept for telemetry; rotors of vehicles with motors off 0.
        ``unsaturated``: the plain inverse mix, already known to fit the rotors' range."""
        if unsaturated is not None:
            self.mixer.note_unsaturated(len(unsaturated))
            rotor = unsaturated
        else:
            rotor = self.mixer.mix(thrust, torque)
        if not all_on:
            off = ~np.asarray(motors_on, dtype=bool)
            self._clear(off)
            rotor[off] = 0.0
            thrust = np.where(off, 0.0, thrust)
        self.attitude_sp_quat_wxyz = q_sp
        self.rate_sp_body_rad_s = rate_sp
        self.thrust_sp_n = thrust
        return rotor

    def attitude_setpoint(self, i: int) -> tuple[tuple[float, float, float, float],
                                                 tuple[float, float, float], float]:
        """Vehicle ``i``'s last attitude setpoint, as PX4's ATTITUDE_TARGET reports its
        controller's in every mode: (quaternion w, x, y, z FLU body -> ENU, body rates FLU
        rad/s, collective thrust 0..1 of the maximum)."""
        q = self.attitude_sp_quat_wxyz[i]
        w = self.rate_sp_body_rad_s[i]
        thrust = float(self.thrust_sp_n[i]) / float(self.params.thrust_max_n)
        return ((float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                (float(w[0]), float(w[1]), float(w[2])), min(max(thrust, 0.0), 1.0))

    def _all_off(self) -> FloatArray:
        """Every vehicle's motors off: zero thrust, integrators and held yaw cleared."""
        n = self.n
        self._clear(np.ones(n, dtype=bool))
        self._last_motors_on = np.zeros(n, dtype=bool)
        self._pos_due = True
        self.thrust_sp_n = np.zeros(n)
        self.rate_sp_body_rad_s = np.zeros((n, 3))
        return np.zeros((n, 4))

    # -- stages ----------------------------------------------------------------------------

    def _position_loop(
        self,
        state: FleetState,
        target: ControlTarget,
        rot: FloatArray,
        pos_mode: BoolArray,
        extra_acc_enu_m_s2: FloatArray | None,
    ) -> None:
        """Steps 1-3 over the time since their last run: held force and attitude setpoints."""
        dt_s = self._since_pos_s
        self._since_pos_s = 0.0
        self._calls = 0
        self._pos_due = False
        yaw_now = np.arctan2(rot[:, 3], rot[:, 0])
        self._yaw_sp = np.where(np.isnan(self._yaw_sp), yaw_now, self._yaw_sp)
        self._update_accel_estimate(state.vel_enu_m_s, dt_s)
        acc_sp = self._acceleration_setpoint(state, target, dt_s, pos_mode)
        if extra_acc_enu_m_s2 is not None:
            acc_sp = acc_sp + extra_acc_enu_m_s2
        self.acc_sp_enu_m_s2 = acc_sp
        self._force_sp_n = self._limit_force(acc_sp) * self.params.mass_kg
        yaw_sp, self._yaw_rate_ff = self._yaw_setpoint(target, dt_s, pos_mode, yaw_now)
        self._yaw_ff_active = bool(self._yaw_rate_ff.any())
        self._q_pos_sp = self._attitude_from_force(self._force_sp_n, yaw_sp)

    def _update_accel_estimate(self, vel: FloatArray, dt_s: float) -> None:
        fresh = np.isnan(self._vel_prev[:, 0])
        raw = np.where(fresh[:, None], 0.0, (vel - self._vel_prev) / dt_s)
        alpha = dt_s / (dt_s + 1.0 / (2.0 * math.pi * self.gains.accel_filter_hz))
        self._acc_est += alpha * (raw - self._acc_est)
        self._vel_prev = vel.copy()

    def _acceleration_setpoint(
        self, state: FleetState, target: ControlTarget, dt_s: float, pos_mode: BoolArray
    ) -> FloatArray:
        g, lim = self.gains, self.limits
        pos, vel = state.pos_enu_m, state.vel_enu_m_s
        has_pos = np.isfinite(target.pos_enu_m)
        has_vel = np.isfinite(target.vel_enu_m_s)
        has_acc = np.isfinite(target.acc_enu_m_s2)
        pos_err = np.where(has_pos, pos - target.pos_enu_m, 0.0)
        vel_ff = np.where(has_vel, target.vel_enu_m_s, 0.0)
        acc_ff = np.where(has_acc, target.acc_enu_m_s2, 0.0)

        # PX4 cascade: velocity loop on every axis with a position or velocity setpoint.
        vel_sp = vel_ff - g.pos_p * pos_err
        vel_sp = _limit_xy_norm(vel_sp, lim.vel_max_xy_m_s)
        vel_sp[:, 2] = clamp(vel_sp[:, 2], -lim.vel_max_down_m_s, lim.vel_max_up_m_s)
        vel_active = (has_pos | has_vel) & pos_mode[:, None]
        vel_err = np.where(vel_active, vel_sp - vel, 0.0)
        acc_pid = g.vel_p * vel_err + self._vel_int - g.vel_d * self._acc_est
        acc_cascade = np.where(vel_active, acc_pid, 0.0) + acc_ff

        # Sliding-mode law where selected and a position is given on that axis.
        use_smc = np.asarray(target.use_sliding_mode, dtype=bool)
        smc_axes = has_pos & use_smc[:, None] if use_smc.any() else None
        if smc_axes is not None and smc_axes.any():
            acc_smc = sliding_mode_accel(pos_err, vel - vel_ff, acc_ff, self.smc)
            acc_unsat = np.where(smc_axes, acc_smc, acc_cascade)
        else:
            smc_axes = None
            acc_unsat = acc_cascade
        acc_sp = _limit_xy_norm(acc_unsat.copy(), lim.acc_max_xy_m_s2)
        acc_sp[:, 2] = clamp(acc_sp[:, 2], -lim.acc_max_down_m_s2, lim.acc_max_up_m_s2)

        # Tracking anti-windup (PX4): integrate the error minus the saturation excess.
        integrate = vel_active if smc_axes is None else vel_active & ~smc_axes
        arw = 2.0 / np.maximum(g.vel_p, 1e-6)
        vel_err_lim = vel_err - arw * (acc_unsat - acc_sp)
        # Integrate less while the error is large (PX4's rate-loop i_factor): the integrator
        # learns steady disturbances, not the transient of a large step.
        i_factor = clamp(1.0 - (vel_err / g.vel_i_err_scale_m_s) ** 2, 0.0, 1.0)
        vel_int = self._vel_int + (g.vel_i * dt_s) * i_factor * vel_err_lim
        vel_int = clamp(vel_int, -g.vel_int_max_m_s2, g.vel_int_max_m_s2)
        self._vel_int = np.where(integrate, vel_int, self._vel_int)
        return acc_sp

    def _limit_force(self, acc_sp: FloatArray) -> FloatArray:
        """Specific force a + g e3 [m/s^2] with a positive vertical part and tilt <= limit."""
        f = acc_sp.copy()
        f[:, 2] = np.maximum(f[:, 2] + GRAVITY_M_S2, 0.1 * GRAVITY_M_S2)
        return _limit_xy_norm_rows(f, f[:, 2] * math.tan(self.limits.tilt_max_rad))

    def _yaw_setpoint(
        self, target: ControlTarget, dt_s: float, pos_mode: BoolArray, yaw_now: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        has_yaw = np.isfinite(target.yaw_enu_rad)
        has_rate = np.isfinite(target.yaw_rate_rad_s)
        rate = np.where(has_rate, target.yaw_rate_rad_s, 0.0)
        held = np.where(has_yaw, target.yaw_enu_rad, self._yaw_sp + rate * dt_s)
        held = wrap_angle(held)
        # Outside position mode the held yaw follows the vehicle (no jump on mode change).
        self._yaw_sp = np.where(pos_mode, held, yaw_now)
        return self._yaw_sp, np.where(pos_mode, rate, 0.0)

    @staticmethod
    def _attitude_from_force(force: FloatArray, yaw_rad: FloatArray) -> FloatArray:
        """Eq. 47-51: (N,4) attitude whose body z is along force, heading yaw_rad.

        x_B,des = y_C x z_B,des / |.| with y_C = Rz(psi) e2 keeps x_B in the plane of Rz(psi) e1
        and e3, i.e. R_des = Rz(psi) Ry(theta) Rx(phi) (z-y-x Euler angles) with
        Rz(psi)^T z_B,des = (sin theta cos phi, -sin phi, cos theta cos phi): the same matrix
        as eq. 47-50, built without the cross products and a matrix-to-quaternion conversion.
        """
        inv = 1.0 / np.sqrt((force * force).sum(axis=1))
        zx, zy, zz = force[:, 0] * inv, force[:, 1] * inv, force[:, 2] * inv
        c, s = np.cos(yaw_rad), np.sin(yaw_rad)
        zx_yawed = c * zx + s * zy
        zy_yawed = -s * zx + c * zy
        roll = np.arcsin(clamp(-zy_yawed, -1.0, 1.0))
        pitch = np.arctan2(zx_yawed, zz)
        return quat_from_euler(roll, pitch, yaw_rad)

    def _rate_control(self, omega: FloatArray, rate_sp: FloatArray, dt_s: float) -> FloatArray:
        g = self.gains
        err = rate_sp - omega
        if self._rate_i_dt[0] != dt_s:
            self._rate_i_dt = (dt_s, g.rate_i * dt_s)
        int_max = g.rate_int_max_rad_s2
        rate_int = np.minimum(
            np.maximum(self._rate_int + self._rate_i_dt[1] * err, -int_max), int_max
        )
        # Freeze the axes the mixer could not deliver last time (anti-windup, as PX4).
        mixer = self.mixer
        if mixer.any_limited and mixer.limited.shape == rate_int.shape:
            rate_int = np.where(mixer.limited, self._rate_int, rate_int)
        self._rate_int = rate_int
        ang_acc = g.rate_p * err + rate_int
        n = len(omega)
        gyro = (omega[:, :, None] * omega[:, None, :]).reshape(n, 9) @ self._gyro
        return ang_acc * self._inertia + gyro


def _limit_xy_norm_rows(vec: FloatArray, max_norm: FloatArray) -> FloatArray:
    """Scale the horizontal part of each row of (N,3) vec to at most max_norm[i] (in place)."""
    norm = np.hypot(vec[:, 0], vec[:, 1])
    scale = np.minimum(1.0, max_norm / np.maximum(norm, 1e-12))
    vec[:, :2] *= scale[:, None]
    return vec
