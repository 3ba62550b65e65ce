"""Region motion F(t) (eq. 25-27) as pure functions of mission time.

Every motion answers two questions for any time t >= 0:
- ``region_at(t)``: the planar region F(t) (a `PlanarRegion` in the world frame);
- ``velocity_of(t, pts_m)``: g(t, r), the velocity of points r of F(t) (eq. 25), (N, 3) m/s.

``max_speed_m_s`` is g-bar of eq. 25 (checked against u_max, condition 26, at load time) and
``end_s`` is when the region stops moving (None for a region that never stops).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from gcs_swarm.geometry.region import PlanarRegion

FloatArray = NDArray[np.float64]


class RegionMotion(Protocol):
    """F(t): a planar region moving in time."""

    @property
    def max_speed_m_s(self) -> float: ...

    @property
    def end_s(self) -> float | None: ...

    def region_at(self, t_s: float) -> PlanarRegion: ...

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray: ...


#: half-step of the central difference that gives F(t)'s acceleration at a point, s
ACCEL_DIFF_S = 0.05


def acceleration_of(motion: RegionMotion, t_s: float, pts_m: ArrayLike,
                    half_step_s: float = ACCEL_DIFF_S) -> FloatArray:
    """(N, 3) acceleration of F(t) at points (m/s^2): the central difference of its velocity
    there over +-half_step_s (one-sided at t = 0). A path's rest-to-rest legs have piecewise
    constant accelerations; the difference smooths each switch over 2 half-steps."""
    pts = np.asarray(pts_m, dtype=float).reshape(-1, 3)
    h = half_step_s
    ahead, behind = motion.velocity_of(t_s + h, pts), motion.velocity_of(max(t_s - h, 0.0), pts)
    return np.asarray((ahead - behind) / (h + min(h, t_s)))


def _translation_velocity(pts_m: ArrayLike, vel_m_s: FloatArray) -> FloatArray:
    n = len(np.atleast_2d(np.asarray(pts_m, dtype=float)))
    return np.tile(vel_m_s, (n, 1))


@dataclass(frozen=True)
class StaticRegion:
    """A barrier: F(t) = B for all t."""

    region: PlanarRegion
    max_speed_m_s: float = 0.0
    end_s: float | None = 0.0

    def region_at(self, t_s: float) -> PlanarRegion:
        return self.region

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        return _translation_velocity(pts_m, np.zeros(3))


@dataclass(frozen=True)
class TrapezoidProfile:
    """Distance along a segment of length L travelled from rest to rest.

    Accelerates at ``accel`` to ``speed``, cruises, decelerates (triangular when L is short).
    """

    length_m: float
    speed_m_s: float
    accel_m_s2: float

    @cached_property
    def _shape(self) -> tuple[float, float, float]:
        """(peak speed, ramp time, cruise time)."""
        if self.accel_m_s2 == np.inf:
            return self.speed_m_s, 0.0, self.length_m / self.speed_m_s
        ramp_len = self.speed_m_s**2 / self.accel_m_s2
        if ramp_len >= self.length_m:  # triangular: never reaches cruise speed
            peak = float(np.sqrt(self.length_m * self.accel_m_s2))
            return peak, peak / self.accel_m_s2, 0.0
        return (
            self.speed_m_s,
            self.speed_m_s / self.accel_m_s2,
            (self.length_m - ramp_len) / self.speed_m_s,
        )

    @property
    def duration_s(self) -> float:
        _, ramp, cruise = self._shape
        return 2.0 * ramp + cruise

    def at(self, t_s: float) -> tuple[float, float]:
        """(distance m, speed m/s) at time t_s after the start of the segment."""
        peak, ramp, cruise = self._shape
        t = min(max(t_s, 0.0), self.duration_s)
        a = self.accel_m_s2
        if t < ramp:
            return 0.5 * a * t * t, a * t
        ramp_dist = 0.5 * peak * ramp
        if t < ramp + cruise:
            return ramp_dist + peak * (t - ramp), peak
        td = t - ramp - cruise
        return ramp_dist + peak * cruise + peak * td - 0.5 * a * td * td, peak - a * td


@dataclass(frozen=True)
class WaypointPath:
    """F(0) translated along waypoints at speed g0, from rest to rest at each waypoint.

    The displacement of F(t) is ``waypoint[k] - waypoint[0]`` on reaching waypoint k; the
    acceleration is bounded by ``max_accel_m_s2`` (|g-dot| of eq. 25), so turns of a
    lawn-mower pattern are taken by slowing down and stopping at the corner.
    """

    region0: PlanarRegion
    waypoints_m: FloatArray
    speed_m_s: float
    max_accel_m_s2: float = np.inf
    start_s: float = 0.0
    _segments: tuple[tuple[FloatArray, FloatArray, TrapezoidProfile], ...] = field(
        init=False, repr=False
    )
    _starts: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        wps = np.asarray(self.waypoints_m, dtype=float)
        segments = []
        starts = [self.start_s]
        for a, b in itertools.pairwise(wps):
            length = float(np.linalg.norm(b - a))
            if length == 0.0:
                continue
            prof = TrapezoidProfile(length, self.speed_m_s, self.max_accel_m_s2)
            segments.append((a - wps[0], (b - a) / length, prof))
            starts.append(starts[-1] + prof.duration_s)
        object.__setattr__(self, "_segments", tuple(segments))
        object.__setattr__(self, "_starts", np.array(starts))

    @property
    def max_speed_m_s(self) -> float:
        return self.speed_m_s

    @property
    def end_s(self) -> float:
        return float(self._starts[-1])

    @property
    def turn_times_s(self) -> FloatArray:
        """Times at which F(t) reaches an intermediate waypoint (the corners), s."""
        return self._starts[1:-1].copy()

    def _state(self, t_s: float) -> tuple[FloatArray, FloatArray]:
        """(displacement from F(0), velocity) at t_s."""
        if not self._segments:
            return np.zeros(3), np.zeros(3)
        k = int(np.searchsorted(self._starts, t_s, side="right")) - 1
        if k < 0:
            return np.zeros(3), np.zeros(3)
        if k >= len(self._segments):
            base, direction, prof = self._segments[-1]
            return base + direction * prof.length_m, np.zeros(3)
        base, direction, prof = self._segments[k]
        dist, speed = prof.at(t_s - self._starts[k])
        return base + direction * dist, direction * speed

    def region_at(self, t_s: float) -> PlanarRegion:
        offset, _ = self._state(t_s)
        return self.region0.translated(offset)

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        _, vel = self._state(t_s)
        return _translation_velocity(pts_m, vel)


def normal_translation(
    region0: PlanarRegion, speed_m_s: float, distance_m: float, max_accel_m_s2: float = np.inf
) -> WaypointPath:
    """F(0) moving along its normal a3 at g0 for distance_m (eq. 27), then holding.

    A negative distance moves against the normal.
    """
    end = np.asarray(region0.vertices_m[0]) + region0.normal * distance_m
    return WaypointPath(region0, np.array([region0.vertices_m[0], end]), speed_m_s, max_accel_m_s2)


@dataclass(frozen=True)
class Rotating:
    """Another motion, additionally rotated (tilted) about an axis through a pivot.

    The rotation angle ramps at ``rate_rad_s`` from ``t0_s`` until it reaches ``angle_rad``;
    the pivot moves with the base motion (it is given at t = 0). Used for obstacle avoidance
    by tilting F(t), as in the paper's simulation case 6.
    """

    base: RegionMotion
    axis: FloatArray
    pivot_m: FloatArray
    rate_rad_s: float
    angle_rad: float
    t0_s: float = 0.0

    def _angle(self, t_s: float) -> tuple[float, float]:
        """(angle, angular rate) at t_s."""
        t1 = self.t0_s + abs(self.angle_rad) / self.rate_rad_s
        if t_s <= self.t0_s:
            return 0.0, 0.0
        sign = float(np.sign(self.angle_rad))
        if t_s >= t1:
            return self.angle_rad, 0.0
        return sign * self.rate_rad_s * (t_s - self.t0_s), sign * self.rate_rad_s

    def _unit_axis(self) -> FloatArray:
        axis = np.asarray(self.axis, dtype=float)
        return axis / np.linalg.norm(axis)

    def _pivot_at(self, t_s: float) -> FloatArray:
        base0 = self.base.region_at(0.0).vertices_m[0]
        return np.asarray(self.pivot_m, dtype=float) + (
            self.base.region_at(t_s).vertices_m[0] - base0
        )

    @property
    def max_speed_m_s(self) -> float:
        region = self.base.region_at(0.0)
        reach = float(np.max(np.linalg.norm(region.vertices_m - self.pivot_m, axis=1)))
        return self.base.max_speed_m_s + self.rate_rad_s * reach

    @property
    def end_s(self) -> float | None:
        base_end = self.base.end_s
        t1 = self.t0_s + abs(self.angle_rad) / self.rate_rad_s
        return None if base_end is None else max(base_end, t1)

    def region_at(self, t_s: float) -> PlanarRegion:
        angle, _ = self._angle(t_s)
        base = self.base.region_at(t_s)
        if angle == 0.0:
            return base
        rot = Rotation.from_rotvec(self._unit_axis() * angle)
        pivot = self._pivot_at(t_s)
        return PlanarRegion(rot.apply(base.vertices_m - pivot) + pivot)

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        pts = np.atleast_2d(np.asarray(pts_m, dtype=float))
        _, rate = self._angle(t_s)
        vel = self.base.velocity_of(t_s, pts)
        if rate != 0.0:
            vel = vel + np.cross(self._unit_axis() * rate, pts - self._pivot_at(t_s))
        return vel


@dataclass(frozen=True)
class ShapeChange:
    """F(t) morphing from one outline to another (same vertex count) over [t0, t1].

    Vertices move linearly; used to shrink or widen F(t) around obstacles (paper case 6).
    """

    start_vertices_m: FloatArray
    end_vertices_m: FloatArray
    t0_s: float
    t1_s: float

    def _blend(self, t_s: float) -> tuple[float, float]:
        span = self.t1_s - self.t0_s
        if t_s <= self.t0_s:
            return 0.0, 0.0
        if t_s >= self.t1_s:
            return 1.0, 0.0
        return (t_s - self.t0_s) / span, 1.0 / span

    @property
    def max_speed_m_s(self) -> float:
        delta = np.asarray(self.end_vertices_m) - np.asarray(self.start_vertices_m)
        return float(np.max(np.linalg.norm(delta, axis=1))) / (self.t1_s - self.t0_s)

    @property
    def end_s(self) -> float:
        return self.t1_s

    def region_at(self, t_s: float) -> PlanarRegion:
        w, _ = self._blend(t_s)
        a = np.asarray(self.start_vertices_m, dtype=float)
        b = np.asarray(self.end_vertices_m, dtype=float)
        return PlanarRegion((1.0 - w) * a + w * b)

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        """Velocity of points of F(t): the barycentric blend of the vertex velocities.

        Points are mapped to the nearest vertex velocity field by inverse-distance weights,
        which is exact at the vertices and bounded by the fastest vertex everywhere.
        """
        pts = np.atleast_2d(np.asarray(pts_m, dtype=float))
        _, rate = self._blend(t_s)
        if rate == 0.0:
            return np.zeros_like(pts)
        region = self.region_at(t_s)
        vert_vel = (np.asarray(self.end_vertices_m) - np.asarray(self.start_vertices_m)) * rate
        d = np.linalg.norm(pts[:, None, :] - region.vertices_m[None, :, :], axis=2)
        w = 1.0 / np.maximum(d, 1e-9) ** 2
        w /= w.sum(axis=1, keepdims=True)
        return np.asarray(w @ vert_vel)
