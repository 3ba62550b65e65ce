"""The safety layer every velocity command passes through (pure numpy, mission ENU frame).

Order of `SafetyLayer.apply`: minimum-separation guard, geofence, then the speed clamp to
u_max last, so the final command never exceeds u_max whatever the other stages did.

- Separation: for each pair closer than the guard distance, each vehicle's velocity component
  *towards* the other is cut to what the pair can still stop from before ``stop_distance_m``,
  given a reaction delay and a braking deceleration (moving apart is never limited).
- Geofence (box or cylinder): the velocity component towards a wall is limited to
  ``gain_1_s * distance_to_wall``, so a vehicle brakes smoothly to the wall and one outside it
  is pushed back in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from gcs_swarm.coverage.control import clamp_speed, scatter_add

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


#: Braking model of the separation guard: a vehicle follows a new velocity setpoint after
#: about REACT_S (telemetry age, one control tick, the autopilot's velocity loop) and then
#: decelerates at BRAKE_ACCEL_M_S2 (below PX4's MPC_ACC_HOR default of 3 m/s^2).
BRAKE_ACCEL_M_S2 = 2.0
REACT_S = 0.3


def stoppable_speed_m_s(gap_m: ArrayLike, accel_m_s2: float = BRAKE_ACCEL_M_S2,
                        react_s: float = REACT_S) -> FloatArray:
    """The closing speed from which a pair still stops within ``gap_m`` (m): v with
    v react + v^2 / (2 accel) = gap, m/s (0 for no gap)."""
    gap = np.maximum(np.asarray(gap_m, dtype=float), 0.0)
    return np.asarray(accel_m_s2 * (np.sqrt(react_s**2 + 2.0 * gap / accel_m_s2) - react_s))


def guard_distance_m(stop_distance_m: float, max_speed_m_s: float,
                     accel_m_s2: float = BRAKE_ACCEL_M_S2, react_s: float = REACT_S) -> float:
    """How far out the guard must look: the stop distance plus what a vehicle at u_max
    needs to stop (react, then brake), m."""
    v = max_speed_m_s
    return stop_distance_m + v * react_s + v * v / (2.0 * accel_m_s2)


def separation_guard(
    pos_m: ArrayLike, vel_m_s: ArrayLike, stop_distance_m: float, guard_distance_m: float,
    accel_m_s2: float = BRAKE_ACCEL_M_S2, react_s: float = REACT_S,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Limit the velocity commands of vehicles closing in on each other.

    For each pair closer than ``guard_distance_m`` the closing speed it may command is the one
    it can still stop from before ``stop_distance_m`` (`stoppable_speed_m_s`); each vehicle's
    component towards the other is cut to half of it (moving apart is never limited). The
    braking curve, not a fixed slow-down band, is what keeps a vehicle whose velocity lags
    its setpoint from coasting inside the stop distance.
    Returns (limited velocities (N, 3) m/s, indices of vehicles that were limited).
    """
    pos = np.asarray(pos_m, dtype=float)
    vel = np.array(vel_m_s, dtype=float)
    if len(pos) < 2:
        return vel, _NONE
    # A vehicle's approach speed is at most its speed, so a pair is limited only where half
    # its stoppable speed is below the fastest command: look no further than that distance
    # (plus a margin far above rounding); farther pairs would be left as they are anyway.
    fastest = float(np.sqrt(np.max(np.einsum("ij,ij->i", vel, vel))))
    reach_m = (stop_distance_m + 2.0 * fastest * react_s + 2.0 * fastest**2 / accel_m_s2
               + _REACH_MARGIN_M)
    radius_m = min(guard_distance_m, reach_m) if math.isfinite(reach_m) else guard_distance_m
    pairs = cKDTree(pos).query_pairs(radius_m, output_type="ndarray")
    if len(pairs) == 0:
        return vel, _NONE
    i, j = pairs[:, 0], pairs[:, 1]
    diff = pos[j] - pos[i]
    d = np.linalg.norm(diff, axis=1)
    if not d.all():  # coincident vehicles have no direction to brake along
        keep = d > 0.0
        i, j, diff, d = i[keep], j[keep], diff[keep], d[keep]
    u = diff / d[:, None]  # from i towards j
    allowed = 0.5 * stoppable_speed_m_s(d - stop_distance_m, accel_m_s2, react_s)
    sides = ((i, u), (j, -u))
    excesses = [np.maximum(np.einsum("ij,ij->i", vel[k], direction) - allowed, 0.0)
                for k, direction in sides]
    if not (excesses[0].any() or excesses[1].any()):
        return vel, _NONE  # the usual tick: nobody closes in too fast, nothing to change
    pushes = [-excess[:, None] * direction for (_, direction), excess
              in zip(sides, excesses, strict=True)]
    delta = scatter_add(len(vel), np.concatenate([i, j]), np.concatenate(pushes))
    limited = [k[excess > 0.0] for (k, _), excess in zip(sides, excesses, strict=True)]
    return vel + delta, np.unique(np.concatenate(limited)).astype(np.int64)


_NONE = np.empty(0, dtype=np.int64)
_NONE.setflags(write=False)
#: see `separation_guard`: 1 um, where the allowed speed grows by ~1e-6 m/s, far above the
#: ~1e-16 m/s its floating-point evaluation can be off by
_REACH_MARGIN_M = 1e-6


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
    fence_gain_1_s: float = 1.0
    _eps: float = field(default=1e-9, repr=False)

    @property
    def guard_distance_m(self) -> float:
        """Pairs closer than this are checked (`guard_distance_m`), m."""
        return guard_distance_m(self.stop_distance_m, self.max_speed_m_s)

    def apply(self, pos_m: ArrayLike, vel_m_s: ArrayLike) -> tuple[FloatArray, SafetyReport]:
        """Limit velocity commands (N, 3) m/s for vehicles at pos_m (N, 3) m."""
        pos = np.asarray(pos_m, dtype=float).reshape(-1, 3)
        vel = np.asarray(vel_m_s, dtype=float).reshape(-1, 3)
        vel, sep = separation_guard(pos, vel, self.stop_distance_m, self.guard_distance_m)
        fenced = np.empty(0, dtype=np.int64)
        if self.fence is not None:
            before = vel
            vel = self.fence.limit_velocity(pos, vel, self.fence_gain_1_s)
            fenced = np.flatnonzero(np.any(np.abs(vel - before) > self._eps, axis=1))
        speed = np.linalg.norm(vel, axis=1)
        clamped = np.flatnonzero(speed > self.max_speed_m_s + self._eps)
        # rows at or below u_max scale by exactly 1 in clamp_speed: skip it when all are
        # (not when a speed is NaN: max() is then NaN and the comparison False)
        if len(vel) and not speed.max() <= self.max_speed_m_s:
            vel = clamp_speed(vel, self.max_speed_m_s)
        return vel, SafetyReport(sep, fenced, clamped)

    def clamp_position(self, target_m: ArrayLike) -> FloatArray:
        """Position targets moved inside the fence (unchanged without one)."""
        target = np.asarray(target_m, dtype=float)
        return target if self.fence is None else self.fence.clamp_position(target)
