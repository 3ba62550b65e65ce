"""The safety layer every velocity command passes through (pure numpy, mission ENU frame).

Order of `SafetyLayer.apply`: minimum-separation guard, geofence, then the speed clamp to
u_max last, so the final command never exceeds u_max whatever the other stages did.

- Separation: for each pair closer than ``slow_distance_m``, each vehicle's velocity component
  *towards* the other is scaled down linearly, to zero at ``stop_distance_m`` (moving apart is
  never limited).
- Geofence (box or cylinder): the velocity component towards a wall is limited to
  ``gain_1_s * distance_to_wall``, so a vehicle brakes smoothly to the wall and one outside it
  is pushed back in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from gcs_swarm.coverage.control import clamp_speed

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BoxFence:
    """Axis-aligned box in the mission frame, ENU m."""

    min_m: FloatArray
    max_m: FloatArray

    def limit_velocity(self, pos_m: FloatArray, vel_m_s: FloatArray, gain_1_s: float) -> FloatArray:
        """Clip each axis to [gain (min - p), gain (max - p)] m/s."""
        lo = gain_1_s * (self.min_m - pos_m)
        hi = gain_1_s * (self.max_m - pos_m)
        return np.asarray(np.clip(vel_m_s, lo, np.maximum(hi, lo)))

    def clamp_position(self, pos_m: FloatArray) -> FloatArray:
        """Nearest points inside the box."""
        return np.asarray(np.clip(pos_m, self.min_m, self.max_m))

    def contains(self, pos_m: FloatArray) -> NDArray[np.bool_]:
        """Which positions are inside (N,)."""
        p = np.atleast_2d(pos_m)
        return np.asarray(np.all((p >= self.min_m) & (p <= self.max_m), axis=1))


@dataclass(frozen=True)
class CylinderFence:
    """Vertical cylinder: centre (x, y) m, radius m, floor and ceiling z m (ENU)."""

    center_xy_m: FloatArray
    radius_m: float
    z_min_m: float
    z_max_m: float

    def limit_velocity(self, pos_m: FloatArray, vel_m_s: FloatArray, gain_1_s: float) -> FloatArray:
        """Radial component <= gain (R - r); vertical as a box."""
        out = np.array(vel_m_s, dtype=float)
        rel = pos_m[:, :2] - self.center_xy_m
        r = np.linalg.norm(rel, axis=1)
        radial = np.divide(rel, r[:, None], out=np.zeros_like(rel), where=r[:, None] > 0)
        v_r = np.einsum("ij,ij->i", out[:, :2], radial)
        excess = v_r - gain_1_s * (self.radius_m - r)
        out[:, :2] -= np.maximum(excess, 0.0)[:, None] * radial
        lo = gain_1_s * (self.z_min_m - pos_m[:, 2])
        hi = gain_1_s * (self.z_max_m - pos_m[:, 2])
        out[:, 2] = np.clip(out[:, 2], lo, np.maximum(hi, lo))
        return out

    def clamp_position(self, pos_m: FloatArray) -> FloatArray:
        """Nearest points inside the cylinder."""
        p = np.array(pos_m, dtype=float)
        rel = p[..., :2] - self.center_xy_m
        r = np.linalg.norm(rel, axis=-1, keepdims=True)
        scale = np.minimum(1.0, self.radius_m / np.maximum(r, 1e-12))
        p[..., :2] = self.center_xy_m + rel * scale
        p[..., 2] = np.clip(p[..., 2], self.z_min_m, self.z_max_m)
        return p

    def contains(self, pos_m: FloatArray) -> NDArray[np.bool_]:
        """Which positions are inside (N,)."""
        p = np.atleast_2d(pos_m)
        r = np.linalg.norm(p[:, :2] - self.center_xy_m, axis=1)
        inside_z = (p[:, 2] >= self.z_min_m) & (p[:, 2] <= self.z_max_m)
        return np.asarray((r <= self.radius_m) & inside_z)


Geofence = BoxFence | CylinderFence


def separation_guard(
    pos_m: ArrayLike, vel_m_s: ArrayLike, stop_distance_m: float, slow_distance_m: float
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Scale down each vehicle's velocity component towards too-close neighbours.

    Returns (limited velocities (N, 3) m/s, indices of vehicles that were limited).
    Within ``stop_distance_m`` the approach component is removed entirely.
    """
    pos = np.asarray(pos_m, dtype=float)
    vel = np.array(vel_m_s, dtype=float)
    if len(pos) < 2:
        return vel, np.empty(0, dtype=np.int64)
    pairs = cKDTree(pos).query_pairs(slow_distance_m, output_type="ndarray")
    limited: set[int] = set()
    span = max(slow_distance_m - stop_distance_m, 1e-9)
    for i, j in pairs:
        diff = pos[j] - pos[i]
        d = float(np.linalg.norm(diff))
        if d == 0.0:
            continue
        u = diff / d
        keep = float(np.clip((d - stop_distance_m) / span, 0.0, 1.0))
        for k, direction in ((i, u), (j, -u)):
            approach = float(vel[k] @ direction)
            if approach > 0.0 and keep < 1.0:
                vel[k] -= (1.0 - keep) * approach * direction
                limited.add(int(k))
    return vel, np.array(sorted(limited), dtype=np.int64)


@dataclass(frozen=True)
class SafetyReport:
    """What the safety layer changed on one tick (indices into the rows it was given)."""

    separation_limited: NDArray[np.int64]
    fenced: NDArray[np.int64]
    speed_clamped: NDArray[np.int64]


@dataclass(frozen=True)
class SafetyLayer:
    """u_max, geofence and separation limits of one mission."""

    max_speed_m_s: float
    fence: Geofence | None = None
    stop_distance_m: float = 0.5
    slow_distance_m: float = 1.5
    fence_gain_1_s: float = 1.0
    _eps: float = field(default=1e-9, repr=False)

    def apply(self, pos_m: ArrayLike, vel_m_s: ArrayLike) -> tuple[FloatArray, SafetyReport]:
        """Limit velocity commands (N, 3) m/s for vehicles at pos_m (N, 3) m."""
        pos = np.asarray(pos_m, dtype=float).reshape(-1, 3)
        vel = np.asarray(vel_m_s, dtype=float).reshape(-1, 3)
        vel, sep = separation_guard(pos, vel, self.stop_distance_m, self.slow_distance_m)
        fenced = np.empty(0, dtype=np.int64)
        if self.fence is not None:
            before = vel
            vel = self.fence.limit_velocity(pos, vel, self.fence_gain_1_s)
            fenced = np.flatnonzero(np.any(np.abs(vel - before) > self._eps, axis=1))
        speed = np.linalg.norm(vel, axis=1)
        clamped = np.flatnonzero(speed > self.max_speed_m_s + self._eps)
        vel = clamp_speed(vel, self.max_speed_m_s) if len(vel) else vel
        return vel, SafetyReport(sep, fenced, clamped)

    def clamp_position(self, target_m: ArrayLike) -> FloatArray:
        """Position targets moved inside the fence (unchanged without one)."""
        target = np.asarray(target_m, dtype=float)
        return target if self.fence is None else self.fence.clamp_position(target)
