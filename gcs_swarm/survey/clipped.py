"""F(t) clipped to where the team may fly: the planner's rectangle minus keep-out ground.

The lane rectangle of `WaypointPath` is as wide as the team; at a slanted field edge, beside
an exclusion zone or an inflated obstacle it reaches over ground no vehicle may fly over.
`ClippedPath` clips it at every instant: each keep-out (exclusion or inflated obstacle,
grown by a tracking margin) is cut off along the straight line tangent to it nearest F's
centre, so F stays convex, every Voronoi cell is convex and every centroid a vehicle is
driven to lies over allowed ground (a notched F has C-shaped cells whose centroids can fall
into the notch); the field's own outline is then intersected exactly (a notch of the field
may leave a centroid a little outside it, never over a keep-out). The rectangle still moves
as planned, so lanes can run past a slanted edge (its corner sweeps beyond the field) while
the vehicles are pressed against the edge and their footprints reach it.

Positions are mission-frame ENU metres at the survey altitude.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from gcs_swarm.coverage.motion import WaypointPath
from gcs_swarm.errors import GeometryError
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


def _despiked(poly: Polygon) -> Polygon:
    """The polygon without zero-width spikes (a vertex whose two edges run back on each
    other), which overlays leave where outlines share an edge; a PlanarRegion rejects them."""
    ring = [np.asarray(c) for c in poly.exterior.coords[:-1]]
    changed = True
    while changed and len(ring) > 3:
        changed = False
        for i in range(len(ring)):
            a, b, c = ring[i - 1], ring[i], ring[(i + 1) % len(ring)]
            u, v = a - b, c - b
            lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
            if lu < _SIMPLIFY_M or lv < _SIMPLIFY_M or (
                abs(float(u[0] * v[1] - u[1] * v[0])) <= 1e-3 * lu * lv
                and float(np.dot(u, v)) > 0.0
            ):
                del ring[i]
                changed = True
                break
    return Polygon(ring)


def _half_plane_beyond(bad: Polygon, centre_m: FloatArray, rect: Polygon) -> Polygon | None:
    """The part of ``rect`` beyond the supporting line of ``bad``'s hull nearest the centre.

    Cutting F along that line instead of around ``bad`` keeps F convex, so every Voronoi
    cell is convex and every centroid lies in F: a notched F has C-shaped cells whose
    centroids can fall in the notch, over the very ground F was clipped to avoid. None when
    the centre is over the hull (then F is notched).
    """
    hull = bad.convex_hull
    if hull.buffer(1e-9).contains(Point(centre_m)):
        return None
    near, _ = nearest_points(hull, Point(centre_m))
    q = np.asarray(near.coords[0])
    normal = centre_m - q
    normal /= np.linalg.norm(normal)
    span = 4.0 * (rect.length + 1.0)  # beyond any corner of F
    side = np.array([-normal[1], normal[0]]) * span
    beyond = Polygon([q + side, q - side, q - side - normal * span, q + side - normal * span])
    return beyond.intersection(rect)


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
    keep_out: BaseGeometry | None = None  # the keep-out part of what `allowed` leaves out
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
        centre = np.asarray(rect.centroid.coords[0])
        keep = rect
        notched: list[Polygon] = []
        if self.keep_out is not None:  # keep-outs cut straight; the field's outline notches
            keep = keep.intersection(self.allowed.union(self.keep_out))
            if keep.is_empty or not polygons_of(keep):
                return rect
            keep = max(polygons_of(keep), key=lambda p: p.area)
        bad_ground = rect.difference(self.allowed) if self.keep_out is None else \
            rect.intersection(self.keep_out)
        for bad in polygons_of(bad_ground):
            cut = _half_plane_beyond(bad, centre, rect)
            if cut is None:
                notched.append(bad)
            else:
                keep = keep.difference(cut)
        for bad in notched:
            keep = keep.difference(bad)
        parts = polygons_of(keep)
        if not parts:  # F wholly over keep-out ground (cannot happen on a planned path)
            return rect
        holding = [p for p in parts if p.buffer(1e-6).contains(rect.centroid)]
        piece = _without_holes(holding[0] if holding else max(parts, key=lambda p: p.area))
        return _despiked(piece.simplify(_SIMPLIFY_M))

    def region_at(self, t_s: float) -> PlanarRegion:
        outline = self.outline_at(t_s)
        for shrink_m in (0.0, 0.005, 0.02):
            # an overlay's near-touching edges can fail PlanarRegion's simplicity check in
            # its own frame: a few millimetres of opening separates them
            if shrink_m > 0.0:
                parts = polygons_of(outline.buffer(-shrink_m, join_style="mitre"))
                if not parts:
                    break
                outline = _despiked(max(parts, key=lambda p: p.area).simplify(_SIMPLIFY_M))
            ring = np.asarray(outline.exterior.coords)[:-1]
            try:
                return PlanarRegion(np.column_stack([ring, np.full(len(ring), self.altitude_m)]))
            except GeometryError:
                continue
        return self.base.region_at(t_s)  # last resort: the unclipped rectangle

    def velocity_of(self, t_s: float, pts_m: ArrayLike) -> FloatArray:
        return self.base.velocity_of(t_s, pts_m)


__all__ = ["ClippedPath"]
