"""Vectorised rotation helpers: scalar-first quaternions (wxyz), rotation matrices, yaw.

Every function works on N rows at once: quaternions (N,4), vectors (N,3), matrices (N,3,3).
Quaternions rotate body vectors into the world frame (R = rotmat(q), v_world = R @ v_body).
"""

from __future__ import annotations

import numpy as np

from sim_bridge.flight.types import FloatArray


def _hamilton_table() -> FloatArray:
    """(16,4) C with (a ⊗ b)[:, i] = sum_jk a_j b_k C[4 j + k, i] (the Hamilton product)."""
    # sign and output index of e_j ⊗ e_k for the basis w, x, y, z
    table = np.zeros((16, 4))
    prod = {
        (0, 0): (1, 0), (0, 1): (1, 1), (0, 2): (1, 2), (0, 3): (1, 3),
        (1, 0): (1, 1), (1, 1): (-1, 0), (1, 2): (1, 3), (1, 3): (-1, 2),
        (2, 0): (1, 2), (2, 1): (-1, 3), (2, 2): (-1, 0), (2, 3): (1, 1),
        (3, 0): (1, 3), (3, 1): (1, 2), (3, 2): (-1, 1), (3, 3): (-1, 0),
    }
    for (j, k), (sign, i) in prod.items():
        table[4 * j + k, i] = sign
    return table


def _rotmat_table() -> FloatArray:
    """(16,9) M with rotmat(q).ravel() = (q q^T).ravel() @ M for unit q (homogeneous form)."""
    w, x, y, z = range(4)
    entries: list[list[tuple[float, int, int]]] = [
        [(1, w, w), (1, x, x), (-1, y, y), (-1, z, z)],
        [(2, x, y), (-2, w, z)],
        [(2, x, z), (2, w, y)],
        [(2, x, y), (2, w, z)],
        [(1, w, w), (-1, x, x), (1, y, y), (-1, z, z)],
        [(2, y, z), (-2, w, x)],
        [(2, x, z), (-2, w, y)],
        [(2, y, z), (2, w, x)],
        [(1, w, w), (-1, x, x), (-1, y, y), (1, z, z)],
    ]
    table = np.zeros((16, 9))
    for m, terms in enumerate(entries):
        for coeff, j, k in terms:
            table[4 * j + k, m] += coeff
    return table


_CONJ_SIGNS = np.array([1.0, -1.0, -1.0, -1.0])
#: Hamilton product as one matrix product on the (N,16) outer products (few numpy calls).
HAMILTON_16x4 = _hamilton_table()
#: conj(a) ⊗ b: the conjugate's sign folded into the table.
HAMILTON_CONJ_16x4 = HAMILTON_16x4 * np.repeat([1.0, -1.0, -1.0, -1.0], 4)[:, None]
ROTMAT_16x9 = _rotmat_table()


def _outer16(a: FloatArray, b: FloatArray) -> FloatArray:
    return (a[:, :, None] * b[:, None, :]).reshape(len(a), 16)


#: Above this many rows, per-component arithmetic beats the few-call matrix-product forms
#: (their (N,16) temporaries cost more than the per-call overhead they save).
SMALL_N = 256


def _hamilton_components(a: FloatArray, b: FloatArray) -> FloatArray:
    aw, ax, ay, az = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bw, bx, by, bz = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    out = np.empty((len(a), 4))
    out[:, 0] = aw * bw - ax * bx - ay * by - az * bz
    out[:, 1] = aw * bx + ax * bw + ay * bz - az * by
    out[:, 2] = aw * by - ax * bz + ay * bw + az * bx
    out[:, 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product a ⊗ b of (N,4) wxyz quaternions."""
    if len(a) > SMALL_N:
        return _hamilton_components(a, b)
    return _outer16(a, b) @ HAMILTON_16x4


def quat_conj_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """conj(a) ⊗ b of (N,4) wxyz quaternions (the rotation from a to b, for unit a)."""
    if len(a) > SMALL_N:
        return _hamilton_components(a * _CONJ_SIGNS, b)
    return _outer16(a, b) @ HAMILTON_CONJ_16x4


def rotmat_flat(q: FloatArray) -> FloatArray:
    """(N,9) row-major rotation matrices of unit (N,4) wxyz quaternions (4 numpy calls)."""
    if len(q) > SMALL_N:
        return quat_to_rotmat(q).reshape(len(q), 9)
    return _outer16(q, q) @ ROTMAT_16x9


def quat_conjugate(q: FloatArray) -> FloatArray:
    """Conjugate (= inverse for unit quaternions) of (N,4) wxyz quaternions."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: FloatArray) -> FloatArray:
    """Unit quaternions, with the scalar part made non-negative (one canonical sign)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0.0, -q, q)


def quat_to_rotmat(q: FloatArray) -> FloatArray:
    """(N,3,3) rotation matrices of unit (N,4) wxyz quaternions."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1.0 - 2.0 * (yy + zz)
    r[:, 0, 1] = 2.0 * (xy - wz)
    r[:, 0, 2] = 2.0 * (xz + wy)
    r[:, 1, 0] = 2.0 * (xy + wz)
    r[:, 1, 1] = 1.0 - 2.0 * (xx + zz)
    r[:, 1, 2] = 2.0 * (yz - wx)
    r[:, 2, 0] = 2.0 * (xz - wy)
    r[:, 2, 1] = 2.0 * (yz + wx)
    r[:, 2, 2] = 1.0 - 2.0 * (xx + yy)
    return r


def rotmat_to_quat(r: FloatArray) -> FloatArray:
    """(N,4) unit wxyz quaternions (w >= 0) of (N,3,3) rotation matrices (Shepperd's method)."""
    n = len(r)
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    diag = np.stack((tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]), axis=1)
    k = np.argmax(diag, axis=1)
    q = np.empty((n, 4))
    # Pick the numerically largest component per row to divide by.
    s0 = np.sqrt(np.maximum(1.0 + tr, 1e-12)) * 2.0
    s1 = np.sqrt(np.maximum(1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2], 1e-12)) * 2.0
    s2 = np.sqrt(np.maximum(1.0 + r[:, 1, 1] - r[:, 0, 0] - r[:, 2, 2], 1e-12)) * 2.0
    s3 = np.sqrt(np.maximum(1.0 + r[:, 2, 2] - r[:, 0, 0] - r[:, 1, 1], 1e-12)) * 2.0
    c0 = np.stack(
        (0.25 * s0, (r[:, 2, 1] - r[:, 1, 2]) / s0, (r[:, 0, 2] - r[:, 2, 0]) / s0,
         (r[:, 1, 0] - r[:, 0, 1]) / s0), axis=1)
    c1 = np.stack(
        ((r[:, 2, 1] - r[:, 1, 2]) / s1, 0.25 * s1, (r[:, 0, 1] + r[:, 1, 0]) / s1,
         (r[:, 0, 2] + r[:, 2, 0]) / s1), axis=1)
    c2 = np.stack(
        ((r[:, 0, 2] - r[:, 2, 0]) / s2, (r[:, 0, 1] + r[:, 1, 0]) / s2, 0.25 * s2,
         (r[:, 1, 2] + r[:, 2, 1]) / s2), axis=1)
    c3 = np.stack(
        ((r[:, 1, 0] - r[:, 0, 1]) / s3, (r[:, 0, 2] + r[:, 2, 0]) / s3,
         (r[:, 1, 2] + r[:, 2, 1]) / s3, 0.25 * s3), axis=1)
    q = np.choose(k[:, None], (c0, c1, c2, c3))
    return quat_normalize(q)


def quat_from_yaw(yaw_rad: FloatArray) -> FloatArray:
    """(N,4) level attitudes with the given ENU yaw (0 = east, counter-clockwise)."""
    half = 0.5 * np.asarray(yaw_rad, dtype=float)
    q = np.zeros((half.size, 4))
    q[:, 0] = np.cos(half)
    q[:, 3] = np.sin(half)
    return q


def quat_from_euler(roll_rad: FloatArray, pitch_rad: FloatArray, yaw_rad: FloatArray) -> FloatArray:
    """(N,4) wxyz quaternions from intrinsic z-y-x (yaw, pitch, roll) angles [rad]."""
    cr, sr = np.cos(0.5 * roll_rad), np.sin(0.5 * roll_rad)
    cp, sp = np.cos(0.5 * pitch_rad), np.sin(0.5 * pitch_rad)
    cy, sy = np.cos(0.5 * yaw_rad), np.sin(0.5 * yaw_rad)
    crcp, srsp, srcp, crsp = cr * cp, sr * sp, sr * cp, cr * sp
    q = np.empty((*np.broadcast(crcp, cy).shape, 4))
    q[..., 0] = crcp * cy + srsp * sy
    q[..., 1] = srcp * cy - crsp * sy
    q[..., 2] = crsp * cy + srcp * sy
    q[..., 3] = crcp * sy - srsp * cy
    return q.reshape(-1, 4)


def yaw_from_quat(q: FloatArray) -> FloatArray:
    """(N,) yaw [rad] (heading of the body x axis, ENU: 0 = east, counter-clockwise)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def euler_from_quat(q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(roll, pitch, yaw) [rad], each (N,), intrinsic z-y-x convention."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    return roll, pitch, yaw_from_quat(q)


def quat_exp_rate(omega_body_rad_s: FloatArray, dt_s: float) -> FloatArray:
    """(N,4) rotation quaternions of constant body rates held for dt_s (exact exponential map)."""
    w = omega_body_rad_s
    rate = np.sqrt((w * w).sum(axis=1))
    half = (0.5 * dt_s) * rate
    # sin(half)/|omega|; below |omega| ~ 1e-300 the vector part w * scale is 0 either way.
    scale = np.sin(half) / np.maximum(rate, 1e-300)
    dq = np.empty((len(rate), 4))
    dq[:, 0] = np.cos(half)
    dq[:, 1:] = w * scale[:, None]
    return dq


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (N,3) arrays (several times faster than np.cross for small N)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def wrap_angle(angle_rad: FloatArray) -> FloatArray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi


def clamp(x: FloatArray, lo: FloatArray | float, hi: FloatArray | float) -> FloatArray:
    """Element-wise min(max(x, lo), hi): np.clip without its per-call overhead."""
    return np.minimum(np.maximum(x, lo), hi)
