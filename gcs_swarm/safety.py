"""The safety layer every velocity command passes through (pure numpy, mission ENU frame).

One model for `fly` and `simulate`: the coordinator's control tick (`coordinator.loop`) and
the kinematic simulation (`sim.kinematic`) both build the layer of a mission with
`mission_safety`, so the two fly the same limits with the same parameters.

Order of `SafetyLayer.apply`: minimum-separation guard, geofence, keep-outs, then the speed
clamp to u_max last, so the final command never exceeds u_max whatever the other stages did.
(The fences come after the guard and may turn a velocity back towards a neighbour; they act
only near a wall or a keep-out.)

- Separation: for each pair closer than the guard distance, each vehicle's velocity component
  *towards* the other is cut to what the pair can still stop from before ``stop_distance_m``,
  given a reaction delay and a braking deceleration (moving apart is never limited), and a
  vehicle is never made faster than it was commanded.
- Geofence (box or cylinder): the velocity component towards a wall is limited to
  ``gain_1_s * distance_to_wall``, so a vehicle brakes smoothly to the wall and one outside it
  is pushed back in.
- Keep-outs (a survey's exclusion zones and the inflated outlines of obstacles it does not fly
  over): the horizontal component towards the nearest keep-out point is limited the same
  way, so a vehicle lagging its centroid slides round a keep-out instead of cutting across
  it, and one inside is pushed out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from shapely.geometry.base import BaseGeometry

from gcs_swarm.coverage.control import clamp_speed, scatter_add
from gcs_swarm.coverage.motion import RegionMotion
from gcs_swarm.mission.domain import Mission, SurveyTask
from gcs_swarm.survey.keep_outs import keep_out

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


@dataclass(frozen=True)
class KeepOutFence:
    """Ground no vehicle may fly over, at any altitude: ``zones`` (shapely, ENU x, y m)."""

    zones: BaseGeometry

    def __post_init__(self) -> None:
        shapely.prepare(self.zones)

    def limit_velocity(self, pos_m: FloatArray, vel_m_s: FloatArray, gain_1_s: float
                       ) -> FloatArray:
        """Each velocity (N, 3) m/s with its horizontal component towards the nearest
        keep-out point at most ``gain_1_s`` x the distance to it (a vehicle inside must
        leave at least that fast towards the nearest edge)."""
        out = np.array(vel_m_s, dtype=float)
        if self.zones.is_empty or len(out) == 0:
            return out
        xy = np.asarray(pos_m, dtype=float)[:, :2]
        pts = shapely.points(xy)
        inside = shapely.contains_xy(self.zones, xy[:, 0], xy[:, 1])
        edge = np.where(inside, shapely.shortest_line(self.zones.boundary, pts),
                        shapely.shortest_line(self.zones, pts))
        # shortest_line runs from the keep-out (its first point) to the vehicle
        nearest = shapely.get_coordinates(shapely.get_point(edge, 0))
        away = xy - nearest
        dist = np.linalg.norm(away, axis=1)
        ok = dist > 0.0  # on the edge itself: no direction; the next tick has one
        into = np.zeros_like(away)  # unit, pointing into the keep-out at the nearest point
        into[ok] = np.where(inside[ok, None], away[ok], -away[ok]) / dist[ok, None]
        signed = np.where(inside, -dist, dist)
        excess = np.einsum("ij,ij->i", out[:, :2], into) - gain_1_s * signed
        out[:, :2] -= np.maximum(excess, 0.0)[:, None] * into
        return out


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


def hold_pair_limits(
    pos_m: FloatArray, guarded_m_s: FloatArray, commanded_m_s: FloatArray,
    rows: NDArray[np.int64], stop_distance_m: float, guard_distance_m: float,
    accel_m_s2: float = BRAKE_ACCEL_M_S2, react_s: float = REACT_S,
) -> FloatArray:
    """`separation_guard`'s velocities with each of ``rows`` (the vehicles it limited) scaled
    down, m/s, until every pair's limit holds at once and no vehicle is faster than it was
    commanded.

    The guard cuts each pair's approach on its own and sums the cuts: in a crowd a vehicle's
    cut away from one neighbour can carry it towards another faster than that pair allows
    (a 300-vehicle start box closed pairs to 5 mm so), and cuts along nearly the same
    direction add up past what each asked, speeding the vehicle up. Scaling a velocity by
    s in [0, 1] keeps every limit it already meets (each pair's allowed approach speed is
    >= 0), so one scale per vehicle, the smallest its pairs ask, meets them all; and a law's
    bound (eq. 18) still holds after the layer.
    """
    if len(rows) == 0:
        return guarded_m_s
    out = guarded_m_s.copy()
    was = np.linalg.norm(commanded_m_s[rows], axis=1)
    now = np.linalg.norm(out[rows], axis=1)
    scale = np.ones(len(out))
    scale[rows] = np.divide(was, now, out=np.ones_like(now), where=now > was)
    pairs = cKDTree(pos_m).query_pairs(guard_distance_m, output_type="ndarray")
    if len(pairs):
        limited = np.zeros(len(out), dtype=bool)
        limited[rows] = True
        pairs = pairs[limited[pairs[:, 0]] | limited[pairs[:, 1]]]
        i, j = pairs[:, 0], pairs[:, 1]
        diff = pos_m[j] - pos_m[i]
        d = np.linalg.norm(diff, axis=1)
        keep = d > 0.0  # coincident vehicles have no direction to brake along
        i, j, diff, d = i[keep], j[keep], diff[keep], d[keep]
        u = diff / d[:, None]
        allowed = 0.5 * stoppable_speed_m_s(d - stop_distance_m, accel_m_s2, react_s)
        for k, direction in ((i, u), (j, -u)):
            approach = np.einsum("ij,ij->i", out[k], direction)
            over = approach > allowed
            if over.any():  # approach > allowed >= 0: the ratio is in [0, 1)
                np.minimum.at(scale, k[over], allowed[over] / approach[over])
    out[rows] *= scale[rows, None]
    return out


@dataclass(frozen=True)
class SafetyReport:
    """What the safety layer changed on one tick (indices into the rows it was given)."""

    separation_limited: NDArray[np.int64]
    fenced: NDArray[np.int64]  # by the geofence or a keep-out
    speed_clamped: NDArray[np.int64]


@dataclass(frozen=True)
class SafetyLayer:
    """u_max, geofence and separation limits of one mission.

    ``fence`` None: no geofence; ``keep_out`` None: no keep-outs; ``stop_distance_m`` None:
    no separation guard (the speed clamp to ``max_speed_m_s`` is always on).
    """

    max_speed_m_s: float
    fence: Geofence | None = None
    keep_out: KeepOutFence | None = None
    stop_distance_m: float | None = 0.5
    fence_gain_1_s: float = 1.0
    _eps: float = field(default=1e-9, repr=False)

    @property
    def guard_distance_m(self) -> float:
        """Pairs closer than this are checked (`guard_distance_m`), m (0 without a guard)."""
        if self.stop_distance_m is None:
            return 0.0
        return guard_distance_m(self.stop_distance_m, self.max_speed_m_s)

    def apply(self, pos_m: ArrayLike, vel_m_s: ArrayLike) -> tuple[FloatArray, SafetyReport]:
        """Limit velocity commands (N, 3) m/s for vehicles at pos_m (N, 3) m."""
        pos = np.asarray(pos_m, dtype=float).reshape(-1, 3)
        vel = np.asarray(vel_m_s, dtype=float).reshape(-1, 3)
        sep = _NONE
        if self.stop_distance_m is not None:
            guarded, sep = separation_guard(pos, vel, self.stop_distance_m,
                                            self.guard_distance_m)
            vel = hold_pair_limits(pos, guarded, vel, sep, self.stop_distance_m,
                                   self.guard_distance_m)
        before = vel
        for fence in (self.fence, self.keep_out):
            if fence is not None:
                vel = fence.limit_velocity(pos, vel, self.fence_gain_1_s)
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


#: How far the mission's geofence box reaches beyond everything the mission visits, m.
FENCE_MARGIN_M = 10.0
#: The safety layer stops a pair closing in at this multiple of d_c: a margin for what its
#: braking model (`separation_guard`) does not capture.
SEPARATION_STOP_FACTOR = 1.5


def mission_fence(mission: Mission, motion: RegionMotion, margin_m: float = FENCE_MARGIN_M,
                  samples: int = 50) -> BoxFence:
    """A box around everything the mission should visit: F(t) over the task (sampled), the
    field, and the start positions, grown by ``margin_m``."""
    end = motion.end_s if motion.end_s is not None else mission.duration_s
    times = np.linspace(0.0, max(float(end), 0.0), samples)
    pts = [motion.region_at(float(t)).vertices_m for t in times]
    pts.append(np.asarray(mission.vehicles.initial_positions_m, dtype=float))
    field = getattr(mission.task, "field_m", None)
    if field is not None:  # a ground outline: (k, 3) for a path task, (k, 2) x, y for a survey
        field = np.asarray(field, dtype=float)
        pts.append(field if field.shape[1] == 3 else np.column_stack([field, np.zeros(len(field))]))
    allpts = np.vstack(pts)
    return BoxFence(allpts.min(axis=0) - margin_m, allpts.max(axis=0) + margin_m)


def mission_safety(mission: Mission, motion: RegionMotion) -> SafetyLayer:
    """The safety layer of a mission whose F(t) is ``motion`` (task clock), as `fly` and
    `simulate` both use it: u_max = vehicles.max_speed, the `mission_fence` box, a survey's
    keep-outs (`survey.keep_outs.keep_out`: exclusions and the inflated obstacles it does
    not fly over), and a separation guard stopping pairs at SEPARATION_STOP_FACTOR x d_c
    (eq. 37's repulsion distance, control.repulsion.distance, default 0.5 m)."""
    task = mission.task
    zones = keep_out(task) if isinstance(task, SurveyTask) else None
    return SafetyLayer(
        max_speed_m_s=mission.vehicles.max_speed_m_s,
        fence=mission_fence(mission, motion),
        keep_out=None if zones is None or zones.is_empty else KeepOutFence(zones),
        stop_distance_m=SEPARATION_STOP_FACTOR * mission.control.repulsion_distance_m,
    )
