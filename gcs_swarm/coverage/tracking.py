"""The paper's section-8 tracking law (eq. 42-45, sign slip fixed) and the differential
flatness map (eq. 46-51) from the desired force to an attitude and a collective thrust.

Pure numpy, mission frame (ENU, z up), body frame FLU. Rows are vehicles: positions (N, 3) m,
velocities (N, 3) m/s, accelerations (N, 3) m/s^2, rotations (N, 3, 3) (columns = body x, y, z
axes in ENU).

Derivation (DESIGN.md: as printed, eq. 45's feedback has the wrong sign for e_p = p - c).
With e_p = p - c (eq. 42), e_v = v - c' (eq. 43) and the sliding variable (eq. 44)

    sigma = e_v + L1 tanh(mu1 e_p),

the translational dynamics m v' = f - m g e3 (f the thrust force) give

    sigma' = f / m - g e3 - c'' + L1 mu1 sech^2(mu1 e_p) ⊙ e_v.

Choosing (eq. 45, corrected; a_des is a force)

    a_des / m = g e3 + c'' - L1 mu1 sech^2(mu1 e_p) ⊙ e_v - L2 tanh(mu2 sigma)
                + sum_j Lij max(0, d_c^2 - |p_i - p_j|^2) (p_i - p_j) / |p_i - p_j|

makes sigma' = -L2 tanh(mu2 sigma) (+ the repulsion) per axis: V = |sigma|^2 / 2 has
V' = -sigma . L2 tanh(mu2 sigma) < 0, so sigma -> 0, and on sigma = 0, e_p' = -L1 tanh(mu1 e_p)
so e_p -> 0. The printed "+ L2 tanh" gives sigma' = +L2 tanh(mu2 sigma): sigma runs away.

Writing sigma = v - v_ref with v_ref = c' - L1 tanh(mu1 e_p) lets a safety layer limit v_ref
(u_max, geofence, separation) before the feedback uses it: unlimited, the law is the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.coverage.control import pair_push

FloatArray = NDArray[np.float64]
GRAVITY_M_S2 = 9.80665
E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class TrackingLaw:
    """Gains of eq. 44-45 (diagonals over ENU x, y, z), slopes mu1, mu2 (1/m, s/m) and the
    repulsion distance d_c (m)."""

    l1_diag: FloatArray
    l2_diag: FloatArray
    lij_diag: FloatArray
    mu1: float
    mu2: float
    repulsion_distance_m: float

    @classmethod
    def of(cls, l1: ArrayLike, l2: ArrayLike, lij: ArrayLike, mu1: float, mu2: float,
           repulsion_distance_m: float) -> TrackingLaw:
        """Validated gains; ValueError for non-positive or malformed ones."""
        arrs = []
        for name, val in (("l1", l1), ("l2", l2), ("lij", lij)):
            arr = np.array(val, dtype=float).reshape(-1)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValueError(f"tracking gain {name}: expected 3 non-negative numbers")
            arrs.append(arr)
        if not (mu1 > 0 and mu2 > 0 and repulsion_distance_m >= 0):
            raise ValueError("tracking mu1, mu2 must be positive and d_c >= 0")
        return cls(arrs[0], arrs[1], arrs[2], float(mu1), float(mu2), float(repulsion_distance_m))


def reference_velocity(law: TrackingLaw, pos_err_m: ArrayLike, target_vel_m_s: ArrayLike
                       ) -> FloatArray:
    """v_ref = c' - L1 tanh(mu1 e_p), so that sigma (eq. 44) = v - v_ref; (N, 3) m/s."""
    e_p = np.asarray(pos_err_m, dtype=float)
    return np.asarray(target_vel_m_s, dtype=float) - law.l1_diag * np.tanh(law.mu1 * e_p)


def repulsion_accel(pos_m: ArrayLike, lij_diag: ArrayLike, distance_m: float) -> FloatArray:
    """Eq. 45's pair term: sum_j Lij max(0, d_c^2 - |p_i - p_j|^2) (p_i - p_j)/|p_i - p_j|,
    (N, 3) m/s^2 (only pairs closer than d_c contribute; coincident pairs have no direction)."""
    return pair_push(pos_m, lij_diag, distance_m, lambda d: np.maximum(0.0, distance_m**2 - d**2))


def tracking_accel(
    law: TrackingLaw,
    pos_m: ArrayLike,
    vel_m_s: ArrayLike,
    target_m: ArrayLike,
    target_vel_m_s: ArrayLike,
    target_acc_m_s2: ArrayLike,
    *,
    ref_vel_m_s: ArrayLike | None = None,
    gravity_m_s2: float = GRAVITY_M_S2,
) -> FloatArray:
    """a_des / m of the corrected eq. 45 (thrust per unit mass, gravity included), (N, 3) m/s^2.

    ``target_*``: c, c', c'' (the centroid, F(t)'s velocity and acceleration there).
    ``ref_vel_m_s``: v_ref after a safety layer (default `reference_velocity`, the paper's
    sigma). The repulsion is computed over the given rows (see `repulsion_accel`).
    """
    pos = np.asarray(pos_m, dtype=float).reshape(-1, 3)
    vel = np.asarray(vel_m_s, dtype=float).reshape(-1, 3)
    c_dot = np.asarray(target_vel_m_s, dtype=float)
    e_p = pos - np.asarray(target_m, dtype=float)
    e_v = vel - c_dot
    v_ref = reference_velocity(law, e_p, c_dot) if ref_vel_m_s is None else np.asarray(
        ref_vel_m_s, dtype=float)
    sigma = vel - v_ref
    th = np.tanh(law.mu1 * e_p)
    acc = (gravity_m_s2 * E3 + np.asarray(target_acc_m_s2, dtype=float)
           - law.l1_diag * law.mu1 * (1.0 - th * th) * e_v
           - law.l2_diag * np.tanh(law.mu2 * sigma))
    return np.asarray(acc + repulsion_accel(pos, law.lij_diag, law.repulsion_distance_m))


def limit_tilt(acc_m_s2: ArrayLike, max_tilt_rad: float, min_up_m_s2: float) -> FloatArray:
    """Keep each thrust vector within ``max_tilt_rad`` of up and its vertical part at least
    ``min_up_m_s2`` (the horizontal part is scaled down; the vertical one kept), (N, 3)."""
    acc = np.array(acc_m_s2, dtype=float).reshape(-1, 3)
    acc[:, 2] = np.maximum(acc[:, 2], min_up_m_s2)
    horiz = np.linalg.norm(acc[:, :2], axis=1)
    allowed = acc[:, 2] * np.tan(max_tilt_rad)
    scale = np.where(horiz > allowed, allowed / np.maximum(horiz, 1e-12), 1.0)
    acc[:, :2] *= scale[:, None]
    return acc


def flat_attitude(force: ArrayLike, yaw_rad: ArrayLike = 0.0) -> FloatArray:
    """Eq. 46-50: the body rotations (N, 3, 3) whose z axis is along ``force`` (N, 3) and whose
    heading is ``yaw_rad`` (ENU, 0 = east, + counter-clockwise):

    z_B = a/|a|, y_C = [-sin psi, cos psi, 0], x_B = (y_C x z_B)/|y_C x z_B|, y_B = z_B x x_B.
    """
    f = np.asarray(force, dtype=float).reshape(-1, 3)
    z_b = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-12)
    psi = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (len(f),))
    y_c = np.column_stack([-np.sin(psi), np.cos(psi), np.zeros(len(f))])
    x_b = _cross(y_c, z_b)
    x_b /= np.maximum(np.sqrt((x_b * x_b).sum(axis=1, keepdims=True)), 1e-12)
    y_b = _cross(z_b, x_b)
    return np.stack([x_b, y_b, z_b], axis=2)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise a x b of (N, 3) arrays (np.cross is slow for small N)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def collective_thrust(force: ArrayLike, rot_now: ArrayLike) -> FloatArray:
    """Eq. 51: T = a_des . R e3 with R the current attitude (N, 3, 3); (N,) in force units."""
    f = np.asarray(force, dtype=float).reshape(-1, 3)
    z_now = np.asarray(rot_now, dtype=float).reshape(-1, 3, 3)[:, :, 2]
    return np.asarray(np.einsum("ij,ij->i", f, z_now))
