"""Boustrophedon cell decomposition and lane layout of a (non-convex) free region.

Everything here works in a *track frame* of a lane heading: x along the lanes, y across them.
`TrackFrame` maps mission ENU metres to and from it. The free region (field minus headland,
exclusions and inflated obstacles, possibly with holes or in pieces) is cut into cells at the
across-track coordinates of its vertices (slabs), and slabs are merged into boustrophedon
cells while the connectivity does not change (Choset's cell decomposition), so every
lane-parallel line meets a cell in one interval. Each cell then gets its own evenly spaced
lanes, at most one team swath apart, so slivers beside an exclusion get their own lanes.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from shapely.affinity import affine_transform
from shapely.geometry import LineString, MultiPolygon, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

FloatArray = NDArray[np.float64]

_EPS_M = 1e-7  # geometric tolerance: far below any field feature, above float noise


@dataclass(frozen=True)
class TrackFrame:
    """Axes of a compass lane heading: ``along`` = (sin h, cos h), ``across`` its right side."""

    heading_deg: float

    @property
    def along(self) -> FloatArray:
        h = math.radians(self.heading_deg)
        return np.array([math.sin(h), math.cos(h)])

    @property
    def across(self) -> FloatArray:
        h = math.radians(self.heading_deg)
        return np.array([math.cos(h), -math.sin(h)])

    def to_track(self, geom: BaseGeometry) -> BaseGeometry:
        """ENU geometry -> track frame (x along, y across)."""
        u, v = self.along, self.across
        return affine_transform(geom, [u[0], u[1], v[0], v[1], 0.0, 0.0])

    def to_enu_pts(self, pts_track: ArrayLike) -> FloatArray:
        """(N, 2) track-frame points -> (N, 2) ENU metres."""
        pts = np.atleast_2d(np.asarray(pts_track, dtype=float))
        return np.asarray(pts[:, :1] * self.along + pts[:, 1:2] * self.across)


def polygons_of(geom: BaseGeometry) -> list[Polygon]:
    """The non-degenerate polygons of any shapely geometry (drops lines, points, slivers)."""
    if isinstance(geom, Polygon):
        parts = [geom]
    elif hasattr(geom, "geoms"):
        parts = [p for g in geom.geoms for p in polygons_of(g)]
    else:
        parts = []
    return [p for p in parts if not p.is_empty and p.area > _EPS_M]


@dataclass(frozen=True)
class Cell:
    """A boustrophedon cell in the track frame: each line y = const meets it in one interval."""

    polygon: Polygon
    y_min_m: float
    y_max_m: float

    def interval_at(self, y_m: float) -> tuple[float, float] | None:
        """Along-track extent (x0, x1) of the cell on the line y = y_m, or None if missed."""
        x0, _, x1, _ = self.polygon.bounds
        cut = self.polygon.buffer(_EPS_M).intersection(
            LineString([(x0 - 1.0, y_m), (x1 + 1.0, y_m)])
        )
        if cut.is_empty:
            return None
        cx0, _, cx1, _ = cut.bounds
        return cx0 + _EPS_M, cx1 - _EPS_M


def decompose(free_track: BaseGeometry) -> list[Cell]:
    """Boustrophedon cells of a track-frame region, sorted by across-track position."""
    polys = polygons_of(free_track)
    if not polys:
        return []
    region = unary_union(polys)
    ys = np.unique(np.round(shapely.get_coordinates(region.boundary)[:, 1], 9))
    x0, _, x1, _ = region.bounds
    slabs: list[list[Polygon]] = []
    for y_lo, y_hi in itertools.pairwise(ys):
        piece = region.intersection(box(x0 - 1.0, y_lo, x1 + 1.0, y_hi))
        # the rounded slab edge can sit a hair past a valley vertex and join two pieces by a
        # neck of float width: open such necks before splitting the slab into pieces
        parts: list[Polygon] = []
        for poly in polygons_of(piece):
            opened = polygons_of(poly.buffer(-_EPS_M, join_style="mitre"))
            if len(opened) > 1:
                parts.extend(p.buffer(_EPS_M, join_style="mitre") for p in opened)
            else:  # one piece (or a slab too thin to open): as it is
                parts.append(poly)
        slabs.append(sorted(parts, key=lambda p: p.bounds[0]))
    # union-find over (slab, index); merge one-to-one vertical neighbours
    parent: dict[tuple[int, int], tuple[int, int]] = {}

    def find(key: tuple[int, int]) -> tuple[int, int]:
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    for i in range(len(slabs) - 1):
        ups: dict[int, list[int]] = {}
        downs: dict[int, list[int]] = {}
        for a, pa in enumerate(slabs[i]):
            for b, pb in enumerate(slabs[i + 1]):
                if pa.intersection(pb).length > 1e-6:
                    ups.setdefault(a, []).append(b)
                    downs.setdefault(b, []).append(a)
        for a, bs in ups.items():
            if len(bs) == 1 and len(downs[bs[0]]) == 1:
                parent[find((i + 1, bs[0]))] = find((i, a))
    groups: dict[tuple[int, int], list[Polygon]] = {}
    for i, slab in enumerate(slabs):
        for j, piece in enumerate(slab):
            groups.setdefault(find((i, j)), []).append(piece)
    cells = []
    for pieces in groups.values():
        poly = unary_union(pieces)
        if not isinstance(poly, Polygon):  # merge artefact: keep its hull-free union as is
            poly = unary_union([p.buffer(_EPS_M) for p in pieces]).buffer(-_EPS_M)
        if not isinstance(poly, Polygon) or poly.area <= _EPS_M:
            continue
        _, y_lo, _, y_hi = poly.bounds
        cells.append(Cell(poly, y_lo, y_hi))
    return sorted(cells, key=lambda c: (c.y_min_m, c.polygon.bounds[0]))


def cell_lanes(cell: Cell, swath_m: float, depth_m: float,
               reach_m: float = 0.0) -> list[FloatArray]:
    """Lanes of one cell in the track frame, each a (2, 2) [[x0, y], [x1, y]] segment.

    ceil(height / swath) lanes evenly spaced so their swaths tile the cell's across-track
    extent exactly. Each lane spans the cell's along-track extent over its own strip of the
    cell (not just its centre line), so where the cell's edge is slanted the lane runs on
    until the team's rectangle has swept the strip's far corner, but at most ``reach_m``
    (m) past the centre line's interval; it is then inset by half the along-track depth of
    F, so F's leading edge just reaches the strip's end.
    """
    height = cell.y_max_m - cell.y_min_m
    count = max(1, math.ceil(height / swath_m - 1e-9))
    x_lo, _, x_hi, _ = cell.polygon.bounds
    lanes = []
    for k in range(count):
        y_lo = cell.y_min_m + k * height / count
        y = y_lo + 0.5 * height / count
        span = cell.interval_at(y)
        if span is None:
            continue
        a, b = span
        if reach_m > 0.0:
            strip = cell.polygon.intersection(
                box(x_lo - 1.0, y_lo, x_hi + 1.0, y_lo + height / count))
            if not strip.is_empty:
                sa, _, sb, _ = strip.bounds
                a, b = max(min(a, sa), a - reach_m), min(max(b, sb), b + reach_m)
        if b - a > depth_m:
            a, b = a + depth_m / 2.0, b - depth_m / 2.0
        else:  # shorter than F: visit its middle
            a = b = 0.5 * (a + b)
        lanes.append(np.array([[a, y], [b, y]]))
    return lanes


def region_of(geom: BaseGeometry) -> Polygon | MultiPolygon:
    """Normalise a geometry to its polygonal part."""
    polys = polygons_of(geom)
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)
