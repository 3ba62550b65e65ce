"""F(t) clipped to where the team may fly: the planner's rectangle minus keep-out ground.

Work in progress: not wired into the planner yet (see /work/notes/survey-clip-wip.patch).

The lane rectangle of `WaypointPath` is as wide as the team; at a slanted field edge, beside
an exclusion zone or an inflated obstacle it reaches over ground no vehicle may fly over.
`ClippedPath` intersects it, at every instant, with the allowed region (the field minus the
keep-out zones grown by a tracking margin), so every Voronoi cell, and hence every centroid
a vehicle is driven to, lies over allowed ground. The rectangle still moves as planned, so
lanes can run past a slanted edge (the rectangle's corner sweeps beyond the field) while the
vehicles are pressed against the edge and their footprints reach it.

Positions are mission-frame ENU metres at the survey altitude.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from gcs_swarm.coverage.motion import WaypointPath
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.survey.cells import polygons_of

FloatArray = NDArray[np.float64]

_SLIT_M = 0.02  # width of the cut that opens a hole (a keep-out inside F) to F's outline
_SIMPLIFY_M = 1e-4  # drop vertices closer than this to their neighbours' chord


def _without_holes(poly: Polygon) -> Polygon:
    """The polygon with every interior ring opened by a thin slit to the exterior.

    A `PlanarRegion` is one simple ring: a keep-out wholly inside F is cut open along the
    shortest way out, which loses a strip _SLIT_M wide (nothing a footprint misses).
    """
    for _ in range(len(poly.interiors)):
        if not poly.interiors:
            break
        hole = Polygon(poly.interiors[0])
        a, b = nearest_points(hole.exterior, poly.exterior)
        d = np.array(b.coords[0]) - np.array(a.coords[0])
        length = float(np.linalg.norm(d))
        tip = np.array(a.coords[0]) - d / max(length, 1e-9) * _SLIT_M
        end = np.array(b.coords[0]) + d / max(length, 1e-9) * _SLIT_M
        slit = LineString([tip, end]).buffer(_SLIT_M / 2.0, cap_style="flat")
        parts = polygons_of(poly.difference(slit))
        poly = max(parts, key=lambda p: p.area)
    return poly


@dataclass(frozen=True)
class ClippedPath:
    """A `WaypointPath` of F whose region at every instant is clipped to ``allowed`` (ENU).

    When the clip leaves F in pieces (a keep-out or a notch of the field across its width),
    F(t) is the piece holding the rectangle's centre, else the largest. The velocity
    g(t, r) is the rectangle's translation (the clip's edges are fixed on the ground; the
    translation is the feed-forward the cells move with).
    """

    base: WaypointPath
    allowed: BaseGeometry
    altitude_m: float
    _prepared: BaseGeometry = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shapely.prepare(self.allowed)
        object.__setattr__(self, "_prepared", self.allowed)

    @property
    def max_speed_m_s(self) -> float:
        return self.base.max_speed_m_s

    @property
    def end_s(self) -> float:
        return self.base.end_s

    @property
    def turn_times_s(self) -> FloatArray:
        return self.base.turn_times_s

    def outline_at(self, t_s: float) -> Polygon:
        """F(t) as a ground polygon (ENU, shapely, no holes)."""
        rect = Polygon(self.base.region_at(t_s).vertices_m[:, :2])
        if self.allowed.contains(rect):
            return rect
        parts = polygons_of(rect.intersection(self.allowed))
        if not parts:  # F wholly over keep-out ground (cannot happen on a planned path)
            return rect
        centre = rect.centroid
        holding = [p for p in parts if p.buffer(1e-6).contains(centre)]
        piece = _without_holes(holding[0] if holding else max(parts, key=lambda p: p.area))
        return piece.simplify(_SIMPLIFY_M)

    def region_at(self, t_s: float) -> PlanarRegion:
        ring = np.asarray(self.outline_at(t_s).exterior.coords)[:-1]
        return PlanarRegion(np.column_stack([ring, np.full(len(ring), self.altitude_m)]))

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        return self.base.velocity_of(t_s, pts_m)


__all__ = ["ClippedPath"]
