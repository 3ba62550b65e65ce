"""The paper's coverage control laws as pure functions over arrays.

All positions and velocities are (N, 3) arrays in the mission world frame (ENU, m, m/s);
gains are the diagonals of the paper's diagonal gain matrices, shape (3,).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    from gcs_swarm.mission.domain import ControlConfig

FloatArray = NDArray[np.float64]


def linear_law(centroid_m: ArrayLike, pos_m: ArrayLike, gain_diag: ArrayLike) -> FloatArray:
    """Eq. 16: u_i = K-bar (C_Vi - p_i), K-bar diagonal positive definite. Returns (N, 3) m/s."""
    err = np.asarray(centroid_m, dtype=float) - np.asarray(pos_m, dtype=float)
    return err * np.asarray(gain_diag, dtype=float)


def bounded_law(
    centroid_m: ArrayLike, pos_m: ArrayLike, gain_diag: ArrayLike, gamma: float
) -> FloatArray:
    """Eq. 17: u_i = K tanh(gamma (C_Vi - p_i)), element-wise tanh. Returns (N, 3) m/s.

    |u_i| never exceeds `bounded_law_max_speed(gain_diag)` (eq. 18).
    """
    err = np.asarray(centroid_m, dtype=float) - np.asarray(pos_m, dtype=float)
    return np.tanh(gamma * err) * np.asarray(gain_diag, dtype=float)


def bounded_law_max_speed(gain_diag: ArrayLike) -> float:
    """Eq. 18: the bound sqrt(k_x^2 + k_y^2 + k_z^2) on |u_i| of eq. 17, m/s."""
    return float(np.linalg.norm(np.asarray(gain_diag, dtype=float)))


def pair_push(
    pos_m: ArrayLike,
    gain_diag: ArrayLike,
    distance_m: float,
    magnitude: Callable[[FloatArray], FloatArray],
    reach_m: float = np.inf,
) -> FloatArray:
    """sum_j K_ij magnitude(|p_i - p_j|) (p_i - p_j) / |p_i - p_j| over pairs closer than d_c.

    The shared shape of the repulsion terms of eq. 37 and eq. 45 (both vanish beyond d_c), so
    a k-d tree query keeps it O(N log N). Coincident vehicles get no push (no direction).
    ``reach_m`` further limits the pairs (the communication range r_c of eq. 2).
    """
    pos = np.asarray(pos_m, dtype=float).reshape(-1, 3)
    out = np.zeros_like(pos)
    reach = min(distance_m, reach_m)
    if len(pos) < 2 or reach <= 0.0:
        return out
    pairs = cKDTree(pos).query_pairs(reach, output_type="ndarray")
    if len(pairs) == 0:
        return out
    i, j = pairs[:, 0], pairs[:, 1]
    diff = pos[i] - pos[j]
    dist = np.linalg.norm(diff, axis=1)
    ok = dist > 0.0
    i, j, diff, dist = i[ok], j[ok], diff[ok], dist[ok]
    push = (magnitude(dist) / dist)[:, None] * diff * np.asarray(gain_diag, dtype=float)
    return scatter_add(len(pos), np.concatenate([i, j]), np.concatenate([push, -push]))


def scatter_add(n: int, rows: NDArray[np.intp], values: FloatArray) -> FloatArray:
    """(n, 3) zeros with ``values[k]`` (K, 3) added to row ``rows[k]``, k in order: the bits
    of ``np.add.at(zeros, rows, values)`` (each sum runs in the same order), a few times
    faster (one ``bincount`` per column)."""
    out = np.empty((n, 3))
    for c in range(3):
        out[:, c] = np.bincount(rows, weights=values[:, c], minlength=n)
    return out


def repulsion(
    pos_m: ArrayLike,
    gain_diag: ArrayLike,
    gamma: float,
    distance_m: float,
    comm_range_m: float = np.inf,
) -> FloatArray:
    """The pairwise term of eq. 37, summed over neighbours j in N_i (eq. 2).

    sum_j K_ij tanh(gamma max(0, d_c^2 - |p_i - p_j|^2)) (p_i - p_j) / |p_i - p_j|.
    """
    return pair_push(
        pos_m,
        gain_diag,
        distance_m,
        lambda d: np.tanh(gamma * np.maximum(0.0, distance_m**2 - d**2)),
        comm_range_m,
    )


def repulsive_law(
    centroid_m: ArrayLike,
    pos_m: ArrayLike,
    gain_diag: ArrayLike,
    gamma: float,
    repulsion_gain_diag: ArrayLike,
    distance_m: float,
    comm_range_m: float = np.inf,
) -> FloatArray:
    """Eq. 37: eq. 17 plus pairwise repulsion from neighbours closer than d_c."""
    return bounded_law(centroid_m, pos_m, gain_diag, gamma) + repulsion(
        pos_m, repulsion_gain_diag, gamma, distance_m, comm_range_m
    )


def clamp_speed(vel_m_s: ArrayLike, max_speed_m_s: float) -> FloatArray:
    """Scale each row down to at most max_speed_m_s (u_max of eq. 11), keeping direction."""
    vel = np.asarray(vel_m_s, dtype=float)
    speed = np.linalg.norm(vel, axis=1)
    scale = np.minimum(1.0, max_speed_m_s / np.maximum(speed, 1e-300))
    return vel * scale[:, None]


def control_input(
    control: ControlConfig, centroid_m: FloatArray, pos_m: FloatArray, comm_range_m: float
) -> FloatArray:
    """u_i of the mission's configured law (eq. 16, 17 or 37) for every vehicle, (N, 3) m/s:
    the velocity command both the coordinator's control tick and the kinematic simulation
    apply."""
    if control.law == "linear":
        return linear_law(centroid_m, pos_m, control.gain_diag)
    if control.law == "bounded":
        return bounded_law(centroid_m, pos_m, control.gain_diag, control.gamma)
    return repulsive_law(
        centroid_m,
        pos_m,
        control.gain_diag,
        control.gamma,
        control.repulsion_gain_diag,
        control.repulsion_distance_m,
        comm_range_m,
    )
