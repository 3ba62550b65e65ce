"""Boustrophedon cell decomposition and lane layout of a (non-convex) free region.

Everything here works in a *track frame* of a lane heading: x along the lanes, y across them.
`TrackFrame` maps mission ENU metres to and from it. The free region (field minus headland,
exclusions and inflated obstacles, possibly with holes or in pieces) is cut into cells at the
across-track coordinates of its vertices (slabs), and slabs are merged into boustrophedon
cells while the connectivity does not change (Choset's cell decomposition), so every
lane-parallel line meets a cell in one interval. Each cell then gets its own evenly spaced
lanes, at most one team swath apart, so slivers beside an exclusion get their own lanes.

`tally_lanes` counts those lanes and adds up their length without building the cells (a
sweep over the region's edges, ~10x cheaper), for scoring many headings; it says when it
cannot vouch for the answer `decompose` + `cell_lanes` would give.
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
#: a cell up to this much higher than k swaths still gets k lanes (spaced a hair over a swath):
#: round-off (a field given in latitude/longitude is off by ~0.1 mm) never adds a lane
WIDTH_TOL_M = 0.01
#: a lane's strip is measured this far inside its edges, so that ground of the cell that
#: only touches the strip's edge (an inner corner on it, or a boundary edge on it up to
#: round-off) does not stretch the lane; its neighbour's F sweeps that ground
STRIP_INSET_M = 1e-4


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


def _slab_ys(region: BaseGeometry) -> FloatArray:
    """Across-track cut lines of `decompose`: the region's vertex ys, rounded to 1e-9 m."""
    return np.unique(np.round(shapely.get_coordinates(region.boundary)[:, 1], 9))


def _slab_pieces(region: BaseGeometry, y_lo: float, y_hi: float) -> list[Polygon]:
    """The pieces of ``region`` between y_lo and y_hi (m), sorted along x."""
    x0, _, x1, _ = region.bounds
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
    return sorted(parts, key=lambda p: p.bounds[0])


def _joined(lower: Polygon, upper: Polygon) -> bool:
    """Whether two pieces of neighbouring slabs share more than 1e-6 m of their common line."""
    return bool(lower.intersection(upper).length > 1e-6)


def decompose(free_track: BaseGeometry) -> list[Cell]:
    """Boustrophedon cells of a track-frame region, sorted by across-track position."""
    polys = polygons_of(free_track)
    if not polys:
        return []
    region = unary_union(polys)
    ys = _slab_ys(region)
    slabs = [_slab_pieces(region, y_lo, y_hi) for y_lo, y_hi in itertools.pairwise(ys)]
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
                if _joined(pa, pb):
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


def lane_count(height_m: float, swath_m: float) -> int:
    """Lanes across a cell ``height_m`` high: ceil((height - WIDTH_TOL_M) / swath), at least 1;
    none for a cell thinner than WIDTH_TOL_M (a sliver of round-off between two cells, whose
    F sweeps it; the plan's coverage check patches it should they not)."""
    if height_m < WIDTH_TOL_M:
        return 0
    return max(1, math.ceil((height_m - WIDTH_TOL_M) / swath_m))


def cell_lanes(cell: Cell, swath_m: float, depth_m: float,
               reach_m: float = 0.0) -> list[FloatArray]:
    """Lanes of one cell in the track frame, each a (2, 2) [[x0, y], [x1, y]] segment.

    `lane_count` lanes evenly spaced so their swaths tile the cell's across-track extent
    (strips at most WIDTH_TOL_M wider than a swath). Each lane spans the cell's along-track
    extent over its own strip of the cell (not just its centre line), so where the cell's
    edge is slanted the lane runs on until the team's rectangle has swept the strip's far
    corner, but at most ``reach_m`` (m, inf: no limit) past the centre line's interval; it
    is then inset by half the along-track depth of F, so F's leading edge just reaches the
    strip's end. The strip's part of the cell is connected (each line across it meets the
    cell in one interval), so F sweeps all of it.
    """
    height = cell.y_max_m - cell.y_min_m
    count = lane_count(height, swath_m)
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
            inset = min(STRIP_INSET_M, height / count / 4.0)
            strip = cell.polygon.intersection(
                box(x_lo - 1.0, y_lo + inset, x_hi + 1.0, y_lo + height / count - inset))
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


# --- lane tally by a sweep over the edges (what `best_heading_deg` scores ~200 headings by) --
#
# `decompose` pays a shapely intersection and buffers per slab. The same slabs, the same joins
# between them and the lanes' intervals follow from the region's edges alone, except where
# float noise decides: a slab holding a valley vertex a hair past its rounded cut line (a neck
# `_slab_pieces` opens and grows back, whose joins then hang on the last bits) or a sliver is
# taken from `_slab_pieces` itself; a lane line, a join or a cell height within float noise of
# its test makes the tally unsure.

_NEAR_M = 1e-6  # this close to a vertex or a threshold, the sweep does not vouch


@dataclass(frozen=True)
class LaneTally:
    """Lanes `cell_lanes` (reach 0) lays over `decompose`: how many and their summed length.

    ``swath_m`` (m) agrees with the shapely sum within ``tol_m`` (m) when ``sure``; a tally
    that is not sure met float noise it cannot model, and its numbers mean nothing.
    """

    count: int
    swath_m: float
    tol_m: float
    sure: bool
    #: each lane's length (m) swept to its strip's ends and, per turn between neighbouring
    #: lanes of a cell, their across-track spacing (m): a lower bound of the flight time
    lane_lengths_m: tuple[float, ...] = ()
    turn_spacings_m: tuple[float, ...] = ()


class _Unsure(Exception):
    """The sweep cannot vouch for what shapely would do here."""


def tally_lanes(free_track: BaseGeometry, swath_m: float, depth_m: float) -> LaneTally:
    """Count and summed length (m) of ``cell_lanes(c, swath_m, depth_m)`` over ``decompose``.

    Works on the edges: a slab's pieces are the intervals between the edges crossing its
    middle; neighbours join where they share more than 1e-6 m of their common line (as in
    `decompose`); a lane's interval is its piece's edges at the lane's y, widened as
    `Cell.interval_at`'s buffer widens them (eps / sin of the edge's slope, less eps).
    """
    polys = polygons_of(free_track)
    if not polys:
        return LaneTally(0, 0.0, 0.0, True)
    try:
        return _Sweep(unary_union(polys)).tally(swath_m, depth_m)
    except (_Unsure, shapely.errors.GEOSException):
        return LaneTally(0, 0.0, math.inf, False)


def _ring_edges(region: BaseGeometry) -> tuple[FloatArray, FloatArray, NDArray[np.int8]]:
    """(E, 2) starts and ends of the region's ring edges, and each start's neck side: where
    slabs split or merge, +1 at a reflex peak (two pieces below it, a neck when the vertex
    is in a slab's upper half), -1 at a reflex valley (the mirror), 2 at the end of a flat
    run (either half), else 0."""
    polys = polygons_of(region)
    rings = shapely.get_rings(np.asarray(polys, dtype=object))
    hole = np.concatenate([[False] + [True] * len(p.interiors) for p in polys])
    pts, ring_of = shapely.get_coordinates(rings, return_index=True)
    same = ring_of[1:] == ring_of[:-1]
    a, b, ring_id = pts[:-1][same], pts[1:][same], ring_of[:-1][same]
    d = b - a
    starts = np.flatnonzero(np.r_[True, ring_id[1:] != ring_id[:-1]])
    prev = np.arange(len(d)) - 1  # the edge arriving at each edge's start
    prev[starts] = np.r_[starts[1:], len(d)] - 1
    d_in = d[prev]
    # the region lies left of a counter-clockwise shell and of a clockwise hole
    left = np.where(shapely.is_ccw(rings) != hole, 1.0, -1.0)[ring_id]
    convex = left * (d_in[:, 0] * d[:, 1] - d_in[:, 1] * d[:, 0]) > 0.0
    side = np.zeros(len(d), dtype=np.int8)
    side[~convex & (d_in[:, 1] > 0.0) & (d[:, 1] < 0.0)] = 1
    side[~convex & (d_in[:, 1] < 0.0) & (d[:, 1] > 0.0)] = -1
    side[(d_in[:, 1] == 0.0) | (d[:, 1] == 0.0)] = 2
    return a, b, side


class _Sweep:
    """The slabs of `decompose` and their joins, from the edges (see `tally_lanes`)."""

    def __init__(self, region: BaseGeometry) -> None:
        self._region = region
        ys = self.ys = _slab_ys(region)
        a, b, neck = _ring_edges(region)
        if len(ys) < 2:
            raise _Unsure
        mids = 0.5 * (ys[:-1] + ys[1:])
        n_slabs = len(mids)
        up = a[:, 1] < b[:, 1]
        lo, hi = np.where(up[:, None], a, b), np.where(up[:, None], b, a)
        keep = hi[:, 1] > lo[:, 1]
        self.x_lo, self.y_lo, self.y_hi = lo[keep, 0], lo[keep, 1], hi[keep, 1]
        # how far the vertices rounded onto each cut line lie off it
        vy = shapely.get_coordinates(region.boundary)[:, 1]
        self.off = np.zeros(len(ys))
        rounded = np.round(vy, 9)
        np.maximum.at(self.off, np.searchsorted(ys, rounded), np.abs(vy - rounded))
        d = hi[keep] - lo[keep]
        self.slope = d[:, 0] / d[:, 1]
        self.widen = _EPS_M * np.hypot(d[:, 0], d[:, 1]) / d[:, 1]  # a buffer's shift along x
        edge, slab = np.nonzero((self.y_lo[:, None] < mids) & (hi[keep, 1][:, None] > mids))
        order = np.lexsort((self._x(edge, mids[slab]), slab))
        edge, slab = edge[order], slab[order]
        if len(edge) % 2 or np.any(slab[0::2] != slab[1::2]):
            raise _Unsure  # not an even-odd region
        left, right, slab = edge[0::2], edge[1::2], slab[0::2]
        y0, y1 = ys[slab], ys[slab + 1]
        lo_w = self._x(right, y0) - self._x(left, y0)
        hi_w = self._x(right, y1) - self._x(left, y1)
        # slabs where shapely's pieces are not the sweep's trapezoids up to float noise
        noisy = np.zeros(n_slabs, dtype=bool)
        noisy[slab[0.5 * (lo_w + hi_w) * (y1 - y0) < 100.0 * _EPS_M]] = True  # slivers
        pair = slab[1:] == slab[:-1]  # two pieces touching at a cut line
        gap = np.minimum(self._x(left[1:], y0[1:]) - self._x(right[:-1], y0[1:]),
                         self._x(left[1:], y1[1:]) - self._x(right[:-1], y1[1:]))
        noisy[slab[1:][pair & (gap < 1e-9)]] = True
        v, side = a[neck != 0, 1], neck[neck != 0]  # a neck vertex off its rounded cut,
        k = np.searchsorted(ys, v, side="right") - 1  # inside a slab, on the neck's side
        inside = (k >= 0) & (k < n_slabs)
        k, v, side = k[inside], v[inside], side[inside]
        upper = v > mids[k]
        neck_side = (side == 2) | ((side == 1) & upper) | ((side == -1) & ~upper)
        noisy[k[(v > ys[k]) & neck_side]] = True
        self.noisy = noisy
        # the pieces, bottom up then along x: the sweep's, or shapely's in noisy slabs
        self.polys: dict[int, list[Polygon]] = {
            int(s): _slab_pieces(region, ys[s], ys[s + 1]) for s in np.flatnonzero(noisy)}
        counts = np.bincount(slab, minlength=n_slabs)
        for s, got in self.polys.items():
            counts[s] = len(got)
        self.first = np.r_[0, np.cumsum(counts)]
        clean = ~noisy[slab]
        at = self.first[slab[clean]] + (np.flatnonzero(clean)
                                        - np.searchsorted(slab, slab[clean]))
        self.slab = np.repeat(np.arange(n_slabs), counts)
        self.left = np.full(len(self.slab), -1)
        self.right = np.full(len(self.slab), -1)
        self.left[at], self.right[at] = left[clean], right[clean]
        li, ri = np.maximum(self.left, 0), np.maximum(self.right, 0)
        y0, y1 = ys[self.slab], ys[self.slab + 1]
        self.lo_l, self.lo_r = self._x(li, y0), self._x(ri, y0)
        self.hi_l, self.hi_r = self._x(li, y1), self._x(ri, y1)

    def _x(self, edge: NDArray[np.intp], y_m: FloatArray | float) -> FloatArray:
        return np.asarray(self.x_lo[edge] + (y_m - self.y_lo[edge]) * self.slope[edge])

    def _poly(self, p: int) -> Polygon:
        """Piece p as a polygon: shapely's own in a noisy slab, else the sweep's trapezoid."""
        k = int(self.slab[p])
        if k in self.polys:
            return self.polys[k][p - self.first[k]]
        y0, y1 = self.ys[k], self.ys[k + 1]
        lo = (self.lo_l[p], self.lo_r[p]) if self.lo_r[p] > self.lo_l[p] else (
            0.5 * (self.lo_l[p] + self.lo_r[p]),) * 2  # a tip: no bow tie of float width
        hi = (self.hi_l[p], self.hi_r[p]) if self.hi_r[p] > self.hi_l[p] else (
            0.5 * (self.hi_l[p] + self.hi_r[p]),) * 2
        return Polygon([(lo[0], y0), (lo[1], y0), (hi[1], y1), (hi[0], y1)])

    def _joins(self, k: int) -> NDArray[np.bool_]:
        """(n_k, n_k+1) which pieces of slab k join which of slab k + 1 (as `decompose`)."""
        a = np.arange(self.first[k], self.first[k + 1])
        b = np.arange(self.first[k + 1], self.first[k + 2])
        if self.noisy[k] or self.noisy[k + 1]:
            lower, upper = [self._poly(int(p)) for p in a], [self._poly(int(q)) for q in b]
            box_lo = shapely.bounds(np.asarray(lower, dtype=object)).reshape(-1, 4)
            box_up = shapely.bounds(np.asarray(upper, dtype=object)).reshape(-1, 4)
            length = np.zeros((len(a), len(b)))
            # pieces whose boxes are apart share nothing: skip their intersection
            near = ((box_lo[:, None, 0] <= box_up[None, :, 2] + 1e-6)
                    & (box_up[None, :, 0] <= box_lo[:, None, 2] + 1e-6))
            for i, j in zip(*np.nonzero(near), strict=True):
                length[i, j] = lower[i].intersection(upper[j]).length
            if not (self.noisy[k] and self.noisy[k + 1]) and np.any(
                    np.abs(length - 1e-6) < 0.5e-6):
                raise _Unsure  # a trapezoid of ours decides the "more than 1e-6 m" test
            return np.asarray(length > 1e-6)
        overlap = (np.minimum(self.hi_r[a][:, None], self.lo_r[b][None, :])
                   - np.maximum(self.hi_l[a][:, None], self.lo_l[b][None, :]))
        if np.any(np.abs(overlap - 1e-6) < 0.9e-6):
            raise _Unsure  # near the "more than 1e-6 m" test, or touching
        return np.asarray(overlap > 1e-6)

    def cells(self) -> NDArray[np.intp]:
        """Each piece's cell: the lowest piece of its chain of one-to-one joins."""
        n_slabs = len(self.first) - 1
        below = np.arange(len(self.slab))  # the piece each piece merges down into (or itself)
        if n_slabs < 2:
            return below
        counts = np.diff(self.first)
        # most boundaries hold no vertex event: piece i joins piece i above, and only it
        plain = (counts[:-1] == counts[1:]) & (counts[:-1] > 0)
        plain &= ~self.noisy[:-1] & ~self.noisy[1:]
        p = np.flatnonzero(plain[np.minimum(self.slab, n_slabs - 2)]
                           & (self.slab < n_slabs - 1))
        q = p + counts[self.slab[p]]
        diag = np.minimum(self.hi_r[p], self.lo_r[q]) - np.maximum(self.hi_l[p], self.lo_l[q])
        nb = self.slab[p[1:]] == self.slab[p[:-1]]  # p with a right neighbour in its slab
        pn, qn = p[:-1][nb], q[:-1][nb]
        cross = np.maximum(
            np.minimum(self.hi_r[pn], self.lo_r[qn + 1]) - np.maximum(self.hi_l[pn],
                                                                      self.lo_l[qn + 1]),
            np.minimum(self.hi_r[pn + 1], self.lo_r[qn]) - np.maximum(self.hi_l[pn + 1],
                                                                      self.lo_l[qn]))
        plain[self.slab[p[diag < 1.9e-6]]] = False
        plain[self.slab[pn[cross > 1e-7]]] = False
        take = plain[self.slab[p]]
        below[q[take]] = p[take]
        for k in np.flatnonzero(~plain):
            joined = self._joins(int(k))
            for i in range(joined.shape[0]):
                js = np.flatnonzero(joined[i])
                if len(js) == 1 and np.count_nonzero(joined[:, js[0]]) == 1:
                    below[self.first[k + 1] + js[0]] = self.first[k] + i
        while True:  # pointer jumping down each chain
            root = below[below]
            if np.array_equal(root, below):
                return root
            below = root

    def tally(self, swath_m: float, depth_m: float) -> LaneTally:
        """Lane count and summed length (m), as `cell_lanes` over `decompose` gives them."""
        ys = self.ys
        root = self.cells()
        order = np.lexsort((self.slab, root))  # pieces by cell, bottom up (one per slab)
        roots, start = np.unique(root[order], return_index=True)
        k0, k1 = self.slab[roots], self.slab[order[np.r_[start[1:], len(order)] - 1]]
        height = ys[k1 + 1] - ys[k0]  # decompose's: its bounds, off these by self.off
        ratio = (height - WIDTH_TOL_M) / swath_m  # as `lane_count`
        slack = (2.0 * (self.off[k0] + self.off[k1 + 1]) + 1e-12 * (1.0 + height)) / swath_m
        if np.any(np.abs(ratio - np.round(ratio)) <= slack) or np.any(
                np.abs(height - WIDTH_TOL_M) <= slack * swath_m):
            raise _Unsure  # the lane count hangs on the cell's exact height
        n = np.where(height < WIDTH_TOL_M, 0, np.maximum(1, np.ceil(ratio))).astype(np.intp)
        cell = np.repeat(np.arange(len(roots)), n)
        j = np.arange(len(cell)) - np.repeat(np.cumsum(n) - n, n)
        h, c = height[cell], n[cell]
        y = (ys[k0][cell] + j * h / c) + 0.5 * h / c  # as cell_lanes rounds them
        k = np.searchsorted(ys, y, side="right") - 1
        piece = order[start[cell] + k - k0[cell]]
        li, ri = self.left[piece], self.right[piece]
        # the buffer's rounded corners reach the lane line: at a bend of its piece's edges, a
        # cut line that is the cell's end, or one beside a slab of shapely's pieces
        noisy = np.r_[False, self.noisy, False]  # noisy[k + 1]: slab k's
        below = (y - ys[k] < _NEAR_M) & ((k == k0[cell]) | noisy[k] | noisy[k + 1])
        above = (ys[k + 1] - y < _NEAR_M) & ((k == k1[cell]) | noisy[k + 1] | noisy[k + 2])
        ends = np.column_stack([self.y_lo[li], self.y_hi[li], self.y_lo[ri], self.y_hi[ri]])
        bend = np.any(np.abs(ends - y[:, None]) < _NEAR_M, axis=1) & (li >= 0)
        if np.any(below | above | bend):
            raise _Unsure
        a = self._x(li, y) - self.widen[li] + _EPS_M
        b = self._x(ri, y) + self.widen[ri] - _EPS_M
        tol = 1e-8 * (1.0 + np.abs(a) + np.abs(b) + np.abs(self.slope[li])
                      + np.abs(self.slope[ri]))
        for i in np.flatnonzero(self.noisy[k]):  # shapely's own pieces: their own outline
            poly = self._poly(int(piece[i]))
            x0, _, x1, _ = poly.bounds
            cut = poly.buffer(_EPS_M).intersection(
                LineString([(x0 - 1.0, y[i]), (x1 + 1.0, y[i])]))
            if cut.is_empty:
                raise _Unsure
            cx0, _, cx1, _ = cut.bounds
            a[i], b[i], tol[i] = cx0 + _EPS_M, cx1 - _EPS_M, 1e-8 * (1.0 + x1 - x0)
        length = np.where(b - a > depth_m, b - a - depth_m, 0.0)
        # tol: float noise of shapely's intersections and of the cells' rounded bounds
        spacing = height / np.maximum(n, 1)
        turns = np.repeat(spacing, np.maximum(n - 1, 0))
        sa, sb = self._strip_extents(ys[k0][cell] + j * h / c, h / c, cell, (k0, k1), start,
                                     order)
        lo, hi = np.minimum(a, sa), np.maximum(b, sb)
        reach = np.where(hi - lo > depth_m, hi - lo - depth_m, 0.0)
        return LaneTally(len(y), float(length.sum()), float(tol.sum()), True,
                         tuple(reach.tolist()), tuple(turns.tolist()))

    def _strip_extents(self, y0: FloatArray, height: FloatArray, cell: NDArray[np.intp],
                       k01: tuple[NDArray[np.intp], NDArray[np.intp]], start: NDArray[np.intp],
                       order: NDArray[np.intp]) -> tuple[FloatArray, FloatArray]:
        """(lanes,) along-track extent of each lane's strip [y0, y0 + height] of its cell
        (what a lane swept to its strip's ends spans), less 1e-6 m for round-off."""
        ys = self.ys
        k0, k1 = k01
        lo = np.full(len(y0), np.inf)
        hi = np.full(len(y0), -np.inf)
        for i in range(len(y0)):
            inset = min(STRIP_INSET_M, height[i] / 4.0)  # as `cell_lanes`
            a, b = y0[i] + inset, y0[i] + height[i] - inset
            ka = max(int(np.searchsorted(ys, a, side="right")) - 1, int(k0[cell[i]]))
            kb = min(int(np.searchsorted(ys, b, side="left")) - 1, int(k1[cell[i]]))
            for k in range(ka, max(kb, ka) + 1):
                p = int(order[start[cell[i]] + k - k0[cell[i]]])
                if k in self.polys:
                    x_a, _, x_b, _ = self._poly(p).bounds
                else:
                    ya, yb = max(a, ys[k]), min(b, ys[k + 1])
                    x_a = float(np.min(self._x(np.array([self.left[p]] * 2), np.array([ya, yb]))))
                    x_b = float(np.max(self._x(np.array([self.right[p]] * 2),
                                               np.array([ya, yb]))))
                lo[i], hi[i] = min(lo[i], x_a), max(hi[i], x_b)
        return lo + 1e-6, hi - 1e-6
