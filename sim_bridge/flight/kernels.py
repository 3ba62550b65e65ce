"""Compiled per-step kernels of the rigid-body dynamics and the flight controller's inner loops.

The world takes one physics step (rigid body) and one inner controller pass (attitude P,
body-rate PI) per vehicle at 250 Hz. Written with numpy on (N,3) arrays, each is some sixty
array operations whose per-call overhead (~1 us each) dominates for a few vehicles: ~150 us a
step for 3. These kernels do the same arithmetic per vehicle in scalars, compiled by numba
(cached on disk after the first run), in a few microseconds for any N. The numpy forms in
``rigid_body`` and ``control`` stay the reference (RK4, wind, and no numba installed);
``tests/sim_bridge/flight/test_flight_kernels.py`` checks that both agree to rounding.

``AVAILABLE`` is False without numba or with GCS_SWARM_NO_JIT=1; then nothing here may be
called. numba is imported
and the kernels compiled (first run) or loaded from the cache on their first call, or by
``warm_up`` beforehand (the simulator does it in a worker while the ground station starts,
`sim_bridge.world.SimBridge.start`).
"""

from __future__ import annotations

import importlib.util
import math
import os
import tempfile
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

#: numba is a dependency; a bare install still runs on the numpy forms, and so does
#: GCS_SWARM_NO_JIT=1 (as for the coordinator's partition kernels)
AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("GCS_SWARM_NO_JIT", "") not in ("1", "true", "yes"))
_lock = threading.Lock()
_loaded: dict[str, Any] = {}
_failed: list[BaseException] = []  # a load that failed: the numpy forms fly from then on


def _compiled(fn: Callable[..., Any]) -> Any:
    """fn compiled by numba with an on-disk cache (next to this module if writable, else
    numba's user-wide cache, else a per-user directory under the temp dir, else none)."""
    from numba import njit
    from numba.core import config as _numba_config

    try:
        return njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        pass
    saved = _numba_config.CACHE_DIR  # type: ignore[attr-defined]
    try:
        _numba_config.CACHE_DIR = os.path.join(  # type: ignore[attr-defined]
            tempfile.gettempdir(), f"sim_bridge-numba-{os.getuid()}")
        return njit(cache=True, nogil=True, error_model="numpy")(fn)
    except (RuntimeError, OSError):
        return njit(nogil=True, error_model="numpy")(fn)
    finally:
        _numba_config.CACHE_DIR = saved  # type: ignore[attr-defined]


def _rigid_substep(
    rotor: np.ndarray, cmd: np.ndarray, enabled: np.ndarray, rotor_max_n: float,
    keep: float, alloc_t: np.ndarray, pos: np.ndarray, vel: np.ndarray, quat: np.ndarray,
    omega: np.ndarray, wind: np.ndarray, use_wind: bool, on_ground: np.ndarray,
    neg_drag_per_mass: np.ndarray, inv_mass: float, gyro: np.ndarray,
    inv_inertia: np.ndarray, ang_drag_per_inertia: np.ndarray, h: float, gravity: float,
    ground_z: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """One semi-implicit Euler step of every vehicle (`RigidBodyFleet`'s model): motor lag,
    wrench, drag, gravity, gyroscopic term, the exact exponential map of the new body rate.
    Returns new (rotor, pos, vel, quat, omega, acc) arrays and whether the ground may hold a
    vehicle (one resting, or one at or below the plane): `RigidBodyFleet._apply_ground` then.
    ``gyro``: (-(Iz-Iy)/Ix, -(Ix-Iz)/Iy, -(Iy-Ix)/Iz)."""
    n = pos.shape[0]
    rotor_o = np.empty((n, 4))
    pos_o = np.empty((n, 3))
    vel_o = np.empty((n, 3))
    quat_o = np.empty((n, 4))
    omega_o = np.empty((n, 3))
    acc_o = np.empty((n, 3))
    lag_in = 1.0 - keep
    ground = False
    for i in range(n):
        t = np.empty(4)
        for k in range(4):
            c = min(max(cmd[i, k], 0.0), rotor_max_n) * lag_in
            if not enabled[i]:
                c = 0.0
            t[k] = rotor[i, k] * keep + c
            rotor_o[i, k] = t[k]
        thrust = t[0] * alloc_t[0, 0] + t[1] * alloc_t[1, 0] + t[2] * alloc_t[2, 0] \
            + t[3] * alloc_t[3, 0]
        tau0 = t[0] * alloc_t[0, 1] + t[1] * alloc_t[1, 1] + t[2] * alloc_t[2, 1] \
            + t[3] * alloc_t[3, 1]
        tau1 = t[0] * alloc_t[0, 2] + t[1] * alloc_t[1, 2] + t[2] * alloc_t[2, 2] \
            + t[3] * alloc_t[3, 2]
        tau2 = t[0] * alloc_t[0, 3] + t[1] * alloc_t[1, 3] + t[2] * alloc_t[2, 3] \
            + t[3] * alloc_t[3, 3]
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        r00 = w * w + x * x - y * y - z * z
        r01 = 2.0 * (x * y) - 2.0 * (w * z)
        r02 = 2.0 * (x * z) + 2.0 * (w * y)
        r10 = 2.0 * (x * y) + 2.0 * (w * z)
        r11 = w * w - x * x + y * y - z * z
        r12 = 2.0 * (y * z) - 2.0 * (w * x)
        r20 = 2.0 * (x * z) - 2.0 * (w * y)
        r21 = 2.0 * (y * z) + 2.0 * (w * x)
        r22 = w * w - x * x - y * y + z * z
        va0, va1, va2 = vel[i, 0], vel[i, 1], vel[i, 2]
        if use_wind:
            va0 -= wind[i, 0]
            va1 -= wind[i, 1]
            va2 -= wind[i, 2]
        # body-frame drag and thrust per unit mass (R^T v_air), back to the world frame
        fb0 = (va0 * r00 + va1 * r10 + va2 * r20) * neg_drag_per_mass[0]
        fb1 = (va0 * r01 + va1 * r11 + va2 * r21) * neg_drag_per_mass[1]
        fb2 = (va0 * r02 + va1 * r12 + va2 * r22) * neg_drag_per_mass[2] + thrust * inv_mass
        a0 = r00 * fb0 + r01 * fb1 + r02 * fb2
        a1 = r10 * fb0 + r11 * fb1 + r12 * fb2
        a2 = r20 * fb0 + r21 * fb1 + r22 * fb2 - gravity
        w0, w1, w2 = omega[i, 0], omega[i, 1], omega[i, 2]
        b0 = tau0 * inv_inertia[0] + (w1 * w2) * gyro[0] - ang_drag_per_inertia[0] * w0
        b1 = tau1 * inv_inertia[1] + (w2 * w0) * gyro[1] - ang_drag_per_inertia[1] * w1
        b2 = tau2 * inv_inertia[2] + (w0 * w1) * gyro[2] - ang_drag_per_inertia[2] * w2
        v0 = vel[i, 0] + a0 * h
        v1 = vel[i, 1] + a1 * h
        v2 = vel[i, 2] + a2 * h
        p2 = pos[i, 2] + v2 * h
        pos_o[i, 0] = pos[i, 0] + v0 * h
        pos_o[i, 1] = pos[i, 1] + v1 * h
        pos_o[i, 2] = p2
        vel_o[i, 0], vel_o[i, 1], vel_o[i, 2] = v0, v1, v2
        o0, o1, o2 = w0 + b0 * h, w1 + b1 * h, w2 + b2 * h
        omega_o[i, 0], omega_o[i, 1], omega_o[i, 2] = o0, o1, o2
        acc_o[i, 0], acc_o[i, 1], acc_o[i, 2] = a0, a1, a2
        # q <- q ⊗ exp(Omega h / 2), renormalised
        rate = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2)
        half = (0.5 * h) * rate
        scale = math.sin(half) / max(rate, 1e-300)
        dw, dx, dy, dz = math.cos(half), o0 * scale, o1 * scale, o2 * scale
        qw = w * dw - x * dx - y * dy - z * dz
        qx = w * dx + x * dw + y * dz - z * dy
        qy = w * dy - x * dz + y * dw + z * dx
        qz = w * dz + x * dy - y * dx + z * dw
        norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        quat_o[i, 0], quat_o[i, 1] = qw / norm, qx / norm
        quat_o[i, 2], quat_o[i, 3] = qy / norm, qz / norm
        if on_ground[i] or p2 <= ground_z:
            ground = True
    return rotor_o, pos_o, vel_o, quat_o, omega_o, acc_o, ground


def _inner_loop(
    quat: np.ndarray, omega: np.ndarray, force_sp: np.ndarray, q_pos_sp: np.ndarray,
    pos_mode: np.ndarray, att_mode: np.ndarray, rate_mode: np.ndarray,
    target_quat: np.ndarray, target_rate: np.ndarray, target_thrust: np.ndarray,
    hover_thrust_norm: float, thrust_max_n: float, thrust_min_n: float,
    yaw_rate_ff: np.ndarray, yaw_ff_active: bool, att_gain: np.ndarray,
    rate_max: np.ndarray, rate_p: np.ndarray, rate_i_dt: np.ndarray, rate_int_max: np.ndarray,
    rate_int: np.ndarray, limited: np.ndarray, any_limited: bool, inertia: np.ndarray,
    gyro: np.ndarray, mix_torque: np.ndarray, rotor_max_n: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
    """`FlightController.compute` after the position loop, per vehicle: collective thrust on
    the current body z (or the attitude target's), attitude P on the quaternion error (+ yaw
    rate feed-forward, or body-rate targets), rate limits, body-rate PI with the mixer's
    anti-windup, torque I alpha + Omega x I Omega, and the plain inverse mix. Returns
    (thrust (N,), q_sp (N,4), rate_sp (N,3), rate_int (N,3), torque (N,3), rotor (N,4),
    fits): ``fits`` False if a rotor falls outside [0, rotor_max_n] (then `XMixer.mix`
    decides). ``gyro``: (Iz-Iy, Ix-Iz, Iy-Ix); ``mix_torque``: the (3,4) torque columns of
    the inverse allocation."""
    n = quat.shape[0]
    rotor_o = np.empty((n, 4))
    fits = True
    thrust_o = np.empty(n)
    q_sp_o = np.empty((n, 4))
    rate_o = np.empty((n, 3))
    int_o = np.empty((n, 3))
    torque_o = np.empty((n, 3))
    for i in range(n):
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        # body z in the world (column 2 of R) and world z in the body (row 2 of R)
        r02 = 2.0 * (x * z) + 2.0 * (w * y)
        r12 = 2.0 * (y * z) - 2.0 * (w * x)
        r22 = w * w - x * x - y * y + z * z
        if pos_mode[i]:
            thrust = force_sp[i, 0] * r02 + force_sp[i, 1] * r12 + force_sp[i, 2] * r22
        else:
            tn = target_thrust[i]
            if math.isnan(tn):
                tn = hover_thrust_norm
            thrust = min(max(tn, 0.0), 1.0) * thrust_max_n
        thrust_o[i] = min(max(thrust, thrust_min_n), thrust_max_n)
        sw, sx, sy, sz = q_pos_sp[i, 0], q_pos_sp[i, 1], q_pos_sp[i, 2], q_pos_sp[i, 3]
        if att_mode[i]:
            tw, tx, ty, tz = target_quat[i, 0], target_quat[i, 1], target_quat[i, 2], \
                target_quat[i, 3]
            norm = math.sqrt(tw * tw + tx * tx + ty * ty + tz * tz)
            sw, sx, sy, sz = tw / norm, tx / norm, ty / norm, tz / norm
        q_sp_o[i, 0], q_sp_o[i, 1], q_sp_o[i, 2], q_sp_o[i, 3] = sw, sx, sy, sz
        # conj(q) ⊗ q_sp; 2 sign(e_w) e_vec is the shorter way round
        ew = w * sw + x * sx + y * sy + z * sz
        ex = w * sx - x * sw - y * sz + z * sy
        ey = w * sy + x * sz - y * sw - z * sx
        ez = w * sz - x * sy + y * sx - z * sw
        rs0 = math.copysign(att_gain[0], ew) * ex
        rs1 = math.copysign(att_gain[1], ew) * ey
        rs2 = math.copysign(att_gain[2], ew) * ez
        if yaw_ff_active:
            r20 = 2.0 * (x * z) - 2.0 * (w * y)
            r21 = 2.0 * (y * z) + 2.0 * (w * x)
            ff = yaw_rate_ff[i]
            rs0 += r20 * ff
            rs1 += r21 * ff
            rs2 += r22 * ff
        if rate_mode[i]:
            if att_mode[i]:
                rs0 += target_rate[i, 0]
                rs1 += target_rate[i, 1]
                rs2 += target_rate[i, 2]
            else:
                rs0, rs1, rs2 = target_rate[i, 0], target_rate[i, 1], target_rate[i, 2]
        rs = (min(max(rs0, -rate_max[0]), rate_max[0]),
              min(max(rs1, -rate_max[1]), rate_max[1]),
              min(max(rs2, -rate_max[2]), rate_max[2]))
        om = (omega[i, 0], omega[i, 1], omega[i, 2])
        for k in range(3):
            err = rs[k] - om[k]
            ri = min(max(rate_int[i, k] + rate_i_dt[k] * err, -rate_int_max[k]),
                     rate_int_max[k])
            if any_limited and limited[i, k]:
                ri = rate_int[i, k]  # the mixer could not deliver this axis: freeze it
            int_o[i, k] = ri
            rate_o[i, k] = rs[k]
            torque_o[i, k] = (rate_p[k] * err + ri) * inertia[k]
        tq0 = torque_o[i, 0] + (om[1] * om[2]) * gyro[0]
        tq1 = torque_o[i, 1] + (om[2] * om[0]) * gyro[1]
        tq2 = torque_o[i, 2] + (om[0] * om[1]) * gyro[2]
        torque_o[i, 0], torque_o[i, 1], torque_o[i, 2] = tq0, tq1, tq2
        quarter = thrust_o[i] * 0.25
        for k in range(4):
            u = tq0 * mix_torque[0, k] + tq1 * mix_torque[1, k] + tq2 * mix_torque[2, k] \
                + quarter
            rotor_o[i, k] = u
            if not 0.0 <= u <= rotor_max_n:
                fits = False
    return thrust_o, q_sp_o, rate_o, int_o, torque_o, rotor_o, fits


def _position_loop(
    pos: np.ndarray, vel: np.ndarray, quat: np.ndarray, t_pos: np.ndarray, t_vel: np.ndarray,
    t_acc: np.ndarray, t_yaw: np.ndarray, t_yaw_rate: np.ndarray, pos_mode: np.ndarray,
    use_smc: np.ndarray, extra_acc: np.ndarray, use_extra: bool, vel_int: np.ndarray,
    acc_est: np.ndarray, vel_prev: np.ndarray, yaw_sp: np.ndarray, dt: float,
    accel_alpha: float, pos_p: np.ndarray, vel_p: np.ndarray, vel_i: np.ndarray,
    vel_d: np.ndarray, vel_int_max: np.ndarray, vel_i_err_scale: float, limits: np.ndarray,
    l1: np.ndarray, l2: np.ndarray, mu1: float, mu2: float, mass: float, gravity: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
           np.ndarray, np.ndarray, bool]:
    """`FlightController._position_loop` per vehicle (steps 1-3 over ``dt`` s): the
    acceleration estimate, position P, velocity PID with tracking anti-windup (or the
    sliding-mode law), limits, force with its tilt limited, the yaw setpoint and the attitude
    of the force. ``limits``: (vel_max_xy, vel_max_up, vel_max_down, acc_max_xy, acc_max_up,
    acc_max_down, tan(tilt_max)). Returns new (acc_sp, force_sp_n, q_pos_sp, yaw_sp,
    yaw_rate_ff, vel_int, acc_est, vel_prev, any yaw_rate_ff)."""
    n = pos.shape[0]
    acc_o = np.empty((n, 3))
    force_o = np.empty((n, 3))
    q_o = np.empty((n, 4))
    yaw_o = np.empty(n)
    rate_o = np.empty(n)
    int_o = np.empty((n, 3))
    est_o = np.empty((n, 3))
    prev_o = np.empty((n, 3))
    any_rate = False
    vel_max_xy, vel_up, vel_down = limits[0], limits[1], limits[2]
    acc_max_xy, acc_up, acc_down, tan_tilt = limits[3], limits[4], limits[5], limits[6]
    for i in range(n):
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        yaw_now = math.atan2(2.0 * (x * y) + 2.0 * (w * z), w * w + x * x - y * y - z * z)
        held_yaw = yaw_now if math.isnan(yaw_sp[i]) else yaw_sp[i]
        fresh = math.isnan(vel_prev[i, 0])
        e_p = np.empty(3)
        e_v = np.empty(3)
        a_ff = np.empty(3)
        v_ff = np.empty(3)
        v_sp = np.empty(3)
        active = np.empty(3, dtype=np.bool_)
        smc = np.empty(3, dtype=np.bool_)
        for k in range(3):
            raw = 0.0 if fresh else (vel[i, k] - vel_prev[i, k]) / dt
            est_o[i, k] = acc_est[i, k] + accel_alpha * (raw - acc_est[i, k])
            prev_o[i, k] = vel[i, k]
            has_pos = not math.isnan(t_pos[i, k])
            has_vel = not math.isnan(t_vel[i, k])
            e_p[k] = pos[i, k] - t_pos[i, k] if has_pos else 0.0
            v_ff[k] = t_vel[i, k] if has_vel else 0.0
            a_ff[k] = t_acc[i, k] if not math.isnan(t_acc[i, k]) else 0.0
            v_sp[k] = v_ff[k] - pos_p[k] * e_p[k]
            active[k] = (has_pos or has_vel) and pos_mode[i]
            smc[k] = has_pos and use_smc[i]
        # horizontal parts scaled to a norm of at most the limit (`control._limit_xy_norm`)
        scale = min(1.0, vel_max_xy / max(math.hypot(v_sp[0], v_sp[1]), 1e-12))
        v_sp[0], v_sp[1] = v_sp[0] * scale, v_sp[1] * scale
        v_sp[2] = min(max(v_sp[2], -vel_down), vel_up)
        acc_unsat = np.empty(3)
        for k in range(3):
            e_v[k] = v_sp[k] - vel[i, k] if active[k] else 0.0
            pid = vel_p[k] * e_v[k] + vel_int[i, k] - vel_d[k] * est_o[i, k]
            cascade = (pid if active[k] else 0.0) + a_ff[k]
            if smc[k]:
                th = math.tanh(mu1 * e_p[k])
                ev_smc = vel[i, k] - v_ff[k]
                sigma = ev_smc + l1[k] * th
                surface_rate = l1[k] * mu1 * (1.0 - th * th) * ev_smc
                acc_unsat[k] = a_ff[k] - surface_rate - l2[k] * math.tanh(mu2 * sigma)
            else:
                acc_unsat[k] = cascade
        scale = min(1.0, acc_max_xy / max(math.hypot(acc_unsat[0], acc_unsat[1]), 1e-12))
        a0, a1 = acc_unsat[0] * scale, acc_unsat[1] * scale
        a2 = min(max(acc_unsat[2], -acc_down), acc_up)
        acc = (a0, a1, a2)
        for k in range(3):
            arw = 2.0 / max(vel_p[k], 1e-6)
            err_lim = e_v[k] - arw * (acc_unsat[k] - acc[k])
            ratio = e_v[k] / vel_i_err_scale
            i_factor = min(max(1.0 - ratio * ratio, 0.0), 1.0)
            new = vel_int[i, k] + (vel_i[k] * dt) * i_factor * err_lim
            new = min(max(new, -vel_int_max[k]), vel_int_max[k])
            int_o[i, k] = new if active[k] and not smc[k] else vel_int[i, k]
        if use_extra:
            a0 += extra_acc[i, 0]
            a1 += extra_acc[i, 1]
            a2 += extra_acc[i, 2]
        acc_o[i, 0], acc_o[i, 1], acc_o[i, 2] = a0, a1, a2
        # specific force with a positive vertical part and its tilt limited, times the mass
        f2 = max(a2 + gravity, 0.1 * gravity)
        scale = min(1.0, (f2 * tan_tilt) / max(math.hypot(a0, a1), 1e-12))
        f0, f1 = a0 * scale, a1 * scale
        f0, f1, f2 = f0 * mass, f1 * mass, f2 * mass
        force_o[i, 0], force_o[i, 1], force_o[i, 2] = f0, f1, f2
        # yaw: the target's, or the held one turned at the target rate (wrapped)
        has_rate = not math.isnan(t_yaw_rate[i])
        rate = t_yaw_rate[i] if has_rate else 0.0
        held = t_yaw[i] if not math.isnan(t_yaw[i]) else held_yaw + rate * dt
        held = (held + math.pi) % (2.0 * math.pi) - math.pi
        yaw = held if pos_mode[i] else yaw_now
        yaw_o[i] = yaw
        rate_o[i] = rate if pos_mode[i] else 0.0
        if rate_o[i] != 0.0:
            any_rate = True
        # eq. 47-51: body z along the force, heading yaw (z-y-x Euler angles)
        inv = 1.0 / math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        zx, zy, zz = f0 * inv, f1 * inv, f2 * inv
        c, s_ = math.cos(yaw), math.sin(yaw)
        zx_yawed = c * zx + s_ * zy
        zy_yawed = -s_ * zx + c * zy
        roll = math.asin(min(max(-zy_yawed, -1.0), 1.0))
        pitch = math.atan2(zx_yawed, zz)
        cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
        cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
        cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        crcp, srsp, srcp, crsp = cr * cp, sr * sp, sr * cp, cr * sp
        q_o[i, 0] = crcp * cy + srsp * sy
        q_o[i, 1] = srcp * cy - crsp * sy
        q_o[i, 2] = crsp * cy + srcp * sy
        q_o[i, 3] = crcp * sy - srsp * cy
    return acc_o, force_o, q_o, yaw_o, rate_o, int_o, est_o, prev_o, any_rate


def usable() -> bool:
    """The kernels may be called now without waiting: loaded, or nobody is loading them (a
    first call then loads them itself). False while `warm_up` runs in another thread: the
    callers step with their numpy forms meanwhile (a free-running simulator never stalls
    for a first-run compile)."""
    return not _failed and (bool(_loaded) or not _lock.locked())


def warm_up() -> None:
    """Import numba and compile or load every kernel now (thread-safe: a second caller waits
    for the first); a failure is raised and kept (`usable` is False from then on)."""
    with _lock:
        if _loaded:
            return
        try:
            _load()
        except Exception as exc:
            _failed.append(exc)
            raise


def _load() -> None:
    """Compile or load every kernel and call each once with the argument types the flight
    code passes (that loads its machine code)."""
    rigid, inner = _compiled(_rigid_substep), _compiled(_inner_loop)
    z3, z4, one = np.zeros((1, 3)), np.zeros((1, 4)), np.ones(1, dtype=bool)
    quat = np.array([[1.0, 0.0, 0.0, 0.0]])
    rigid(z4, z4, one, 1.0, 0.5, np.eye(4), z3, z3, quat, z3, z3, False, one, np.ones(3),
          1.0, np.zeros(3), np.ones(3), np.zeros(3), 0.004, 9.8, 0.0)
    inner(quat, z3, z3, quat, one, ~one, ~one, z4, z3, np.zeros(1), 0.5, 10.0, 1.0,
          np.zeros(1), False, np.ones(3), np.ones(3), np.ones(3), np.ones(3), np.ones(3),
          z3, np.zeros((1, 3), dtype=bool), False, np.ones(3), np.zeros(3), np.ones((3, 4)),
          5.0)
    position = _compiled(_position_loop)
    b = np.zeros(1, dtype=bool)
    position(z3, z3, quat, z3, z3, z3, np.zeros(1), np.zeros(1), one, b, z3, False, z3, z3,
             z3, np.zeros(1), 0.02, 0.1, np.ones(3), np.ones(3), np.ones(3), np.ones(3),
             np.ones(3), 1.0, np.ones(7), np.ones(3), np.ones(3), 2.0, 1.5, 2.0, 9.8)
    _loaded["rigid"], _loaded["inner"], _loaded["position"] = rigid, inner, position


def rigid_substep(*args: Any) -> Any:
    """`_rigid_substep`, compiled (loaded on the first call)."""
    kernel = _loaded.get("rigid")
    if kernel is None:
        warm_up()
        kernel = _loaded["rigid"]
    return kernel(*args)


def inner_loop(*args: Any) -> Any:
    """`_inner_loop`, compiled (loaded on the first call)."""
    kernel = _loaded.get("inner")
    if kernel is None:
        warm_up()
        kernel = _loaded["inner"]
    return kernel(*args)


def position_loop(*args: Any) -> Any:
    """`_position_loop`, compiled (loaded on the first call)."""
    kernel = _loaded.get("position")
    if kernel is None:
        warm_up()
        kernel = _loaded["position"]
    return kernel(*args)
