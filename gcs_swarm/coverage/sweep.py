"""Sweep volumes S and their moving cross-section F(t) = {q in S : q[axis] = s(t)}.

The paper's sweep cases (section 6.1): S = S1 ∪ S2 ∪ S3, F(0) = {(x, y, z) in S : x = 10},
moving along +x at g0 (eq. 27). Cross-sections are computed in the plane's (u, v)
coordinates (axis x: (y, z); axis y: (z, x); axis z: (x, y)) with shapely and cached per set
of active pieces, since the section only changes where a piece starts or ends.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon, box

from gcs_swarm.errors import GeometryError
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.mission.domain import Box, ExtrudedPolygon, SweepTask

FloatArray = NDArray[np.float64]

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
# (u, v) world components of each cross-section plane, a right-handed cycle with the axis.
UV_INDEX = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}


def piece_extent(piece: Box | ExtrudedPolygon, axis: str) -> tuple[float, float]:
    """(lo, hi) of a volume piece along the sweep axis."""
    if isinstance(piece, Box):
        k = AXIS_INDEX[axis]
        return float(piece.min_m[k]), float(piece.max_m[k])
    return min(piece.start_m, piece.end_m), max(piece.start_m, piece.end_m)


def piece_section(piece: Box | ExtrudedPolygon, axis: str) -> Polygon:
    """The piece's (constant) cross-section polygon in (u, v) coordinates."""
    if isinstance(piece, Box):
        iu, iv = UV_INDEX[axis]
        return box(piece.min_m[iu], piece.min_m[iv], piece.max_m[iu], piece.max_m[iv])
    return Polygon(piece.outline_m)


def volume_extent(task: SweepTask) -> tuple[float, float]:
    """(lo, hi) of the whole volume along the sweep axis."""
    spans = [piece_extent(p, task.axis) for p in task.volume]
    return min(s[0] for s in spans), max(s[1] for s in spans)


def section_at(task: SweepTask, s_m: float) -> Polygon:
    """The (u, v) cross-section of S at axis coordinate s_m (empty polygon if none)."""
    parts = [
        piece_section(p, task.axis)
        for p in task.volume
        if piece_extent(p, task.axis)[0] - 1e-9 <= s_m <= piece_extent(p, task.axis)[1] + 1e-9
    ]
    if not parts:
        return Polygon()
    merged = shapely.union_all(parts)
    # Pieces that only touch along a line still merge: snap tiny slivers away.
    merged = merged.buffer(0)
    return cast(Polygon, merged)


def uv_to_world(uv: ArrayLike, axis: str, s_m: float) -> FloatArray:
    """(k, 2) cross-section coordinates -> (k, 3) world points on the plane axis = s_m."""
    uv = np.asarray(uv, dtype=float)
    pts = np.empty((len(uv), 3))
    iu, iv = UV_INDEX[axis]
    pts[:, AXIS_INDEX[axis]] = s_m
    pts[:, iu] = uv[:, 0]
    pts[:, iv] = uv[:, 1]
    return pts


def section_region(task: SweepTask, s_m: float) -> PlanarRegion:
    """F at axis coordinate s_m as a PlanarRegion; raises GeometryError if it is not one polygon."""
    section = section_at(task, s_m)
    if section.is_empty:
        raise GeometryError(f"the sweep volume has no cross-section at {task.axis} = {s_m:g} m")
    if section.geom_type != "Polygon":
        raise GeometryError(
            f"the sweep volume's cross-section at {task.axis} = {s_m:g} m is split into "
            f"{len(getattr(section, 'geoms', []))} parts; a sweep region must be one polygon"
        )
    if len(section.interiors) > 0:
        raise GeometryError(
            f"the sweep volume's cross-section at {task.axis} = {s_m:g} m has holes"
        )
    outline = np.asarray(section.exterior.coords)[:-1]
    return PlanarRegion(uv_to_world(outline, task.axis, s_m))


@dataclass(frozen=True)
class SweepMotion:
    """F(t) of a sweep task: the cross-section at s(t) = start + direction * g0 * t (eq. 27)."""

    task: SweepTask
    _cache: dict[tuple[bool, ...], PlanarRegion] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def max_speed_m_s(self) -> float:
        return self.task.speed_m_s

    @property
    def end_s(self) -> float:
        return abs(self.task.end_m - self.task.start_m) / self.task.speed_m_s

    def position_at(self, t_s: float) -> float:
        """s(t): the sweep plane's coordinate along the axis, m."""
        travelled = min(max(t_s, 0.0), self.end_s) * self.task.speed_m_s
        return self.task.start_m + self.task.direction * travelled

    def region_at(self, t_s: float) -> PlanarRegion:
        s = self.position_at(t_s)
        active = tuple(
            lo - 1e-9 <= s <= hi + 1e-9
            for lo, hi in (piece_extent(p, self.task.axis) for p in self.task.volume)
        )
        cached = self._cache.get(active)
        if cached is None:
            cached = section_region(self.task, s)
            self._cache[active] = cached
        k = AXIS_INDEX[self.task.axis]
        offset = np.zeros(3)
        offset[k] = s - cached.vertices_m[0, k]
        return cached.translated(offset) if offset[k] != 0.0 else cached

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        n = len(np.atleast_2d(np.asarray(pts_m, dtype=float)))
        vel = np.zeros((n, 3))
        if 0.0 <= t_s < self.end_s:
            vel[:, AXIS_INDEX[self.task.axis]] = self.task.direction * self.task.speed_m_s
        return vel

    def sample_volume(self, spacing_m: float) -> FloatArray:
        """Grid points (K, 3) filling S at the given spacing (cell centres), for coverage."""
        lo, hi = volume_extent(self.task)
        k = AXIS_INDEX[self.task.axis]
        iu, iv = UV_INDEX[self.task.axis]
        chunks = []
        for s in np.arange(lo + spacing_m / 2, hi, spacing_m):
            section = section_at(self.task, float(s))
            if section.is_empty:
                continue
            u0, v0, u1, v1 = section.bounds
            uu, vv = np.meshgrid(
                np.arange(u0 + spacing_m / 2, u1, spacing_m),
                np.arange(v0 + spacing_m / 2, v1, spacing_m),
            )
            uv = np.column_stack([uu.ravel(), vv.ravel()])
            inside = shapely.contains_xy(section, uv[:, 0], uv[:, 1])
            pts = np.empty((int(inside.sum()), 3))
            pts[:, k] = s
            pts[:, iu] = uv[inside, 0]
            pts[:, iv] = uv[inside, 1]
            chunks.append(pts)
        return np.concatenate(chunks) if chunks else np.zeros((0, 3))
