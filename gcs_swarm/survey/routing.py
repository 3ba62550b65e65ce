"""Shortest transit between two points inside a polygonal region (visibility graph).

Turns between lanes and transits between cells must not cut across an exclusion zone or
leave the field; the shortest such path bends only at the region's reflex vertices (where
the free ground turns away: a notch of the field, a corner of a hole), so Dijkstra on the
visibility graph of those vertices finds it. The graph is built as Dijkstra reaches a
vertex (what it sees, with shapely's prepared `covers`), never for all pairs at once: a
detailed boundary has thousands of vertices and most routes are a straight segment. Falls
back to the straight segment when the endpoints cannot be joined inside the region (e.g.
it is in disjoint pieces).
"""

from __future__ import annotations

import heapq

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Point
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points

from gcs_swarm.survey.cells import polygons_of

FloatArray = NDArray[np.float64]


def _reflex_vertices(region: BaseGeometry) -> FloatArray:
    """(k, 2) the vertices of ``region``'s rings where the free ground turns right (reflex
    for it: a notch of the outline, a corner of a hole), the only places a shortest path
    inside it bends."""
    out = []
    for poly in polygons_of(region):
        oriented = orient(poly, sign=1.0)  # shell counter-clockwise, holes clockwise
        for ring in [oriented.exterior, *oriented.interiors]:
            pts = np.asarray(ring.coords)[:-1]
            d_in = pts - np.roll(pts, 1, axis=0)
            d_out = np.roll(pts, -1, axis=0) - pts
            cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
            size = np.hypot(*d_in.T) * np.hypot(*d_out.T)
            out.append(pts[cross < -1e-12 * size])  # the free ground on the left: a right turn
    return np.vstack(out) if out else np.zeros((0, 2))


class Router:
    """Shortest paths inside ``region`` (ENU metres) between arbitrary points.

    Paths are remembered: a plan's candidate lane orders ask for the same transits again.
    """

    def __init__(self, region: BaseGeometry, tol_m: float = 1e-6) -> None:
        self._region = region
        self._inside = region.buffer(tol_m)
        shapely.prepare(self._inside)
        verts = _reflex_vertices(region)
        self._verts = np.unique(np.round(verts, 9), axis=0) if len(verts) else np.zeros((0, 2))
        self._adj: dict[int, list[tuple[int, float]]] = {}  # vertex -> those it sees, lazily
        self._paths: dict[bytes, FloatArray] = {}
        self._links: dict[bytes, list[tuple[int, float]]] = {}

    def _visible_many(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        """(m,) whether each segment a[k] -> b[k] ((m, 2) each) stays inside the region."""
        # points np.allclose(a, b) calls equal are joined by a step of (near) nothing
        out = np.all(np.abs(a - b) <= 1e-8 + 1e-5 * np.abs(b), axis=-1)
        far = np.flatnonzero(~out)
        if len(far):
            lines = shapely.linestrings(np.stack([a[far], b[far]], axis=1))
            out[far] = shapely.covers(self._inside, lines)
        return out

    def _neighbours(self, i: int) -> list[tuple[int, float]]:
        """(vertex, distance m) of every other vertex vertex i sees, vertices ascending."""
        if i not in self._adj:
            others = self._links_of(self._verts[i])
            self._adj[i] = [(j, d) for j, d in others if j != i]
        return self._adj[i]

    def _visible(self, a: FloatArray, b: FloatArray) -> bool:
        return bool(self._visible_many(a[None, :], b[None, :])[0])

    def path(self, start_m: FloatArray, goal_m: FloatArray) -> FloatArray:
        """(k, 2) polyline from start to goal inside the region (both ends included)."""
        start = np.asarray(start_m, dtype=float)
        goal = np.asarray(goal_m, dtype=float)
        key = start.tobytes() + goal.tobytes()
        if key not in self._paths:
            self._paths[key] = self._path(start, goal)
        return self._paths[key].copy()

    def _path(self, start: FloatArray, goal: FloatArray) -> FloatArray:
        if self._visible(start, goal):
            return np.array([start, goal])
        # an end just outside the region (a lane run past a slanted edge) joins the route at
        # its nearest point inside
        s_in, g_in = self._nearest_inside(start), self._nearest_inside(goal)
        if not (np.array_equal(s_in, start) and np.array_equal(g_in, goal)):
            inner = self._route(s_in, g_in)
            return np.vstack([start[None], inner, goal[None]])
        return self._route(start, goal)

    def _nearest_inside(self, pt: FloatArray) -> FloatArray:
        if shapely.contains(self._inside, Point(pt)) or self._region.is_empty:
            return pt
        near, _ = nearest_points(self._region, Point(pt))
        return np.asarray(near.coords[0], dtype=float)

    def _links_of(self, pt: FloatArray) -> list[tuple[int, float]]:
        """(vertex, distance m) of every region vertex seen from pt, vertices ascending."""
        key = pt.tobytes()
        if key not in self._links:
            seen = self._visible_many(np.broadcast_to(pt, self._verts.shape), self._verts)
            self._links[key] = [(i, float(np.linalg.norm(self._verts[i] - pt)))
                                for i in np.flatnonzero(seen).tolist()]
        return self._links[key]

    def _route(self, start: FloatArray, goal: FloatArray) -> FloatArray:
        """Dijkstra on the visibility graph between two points inside the region."""
        if self._visible(start, goal):
            return np.array([start, goal])
        n = len(self._verts)
        s_idx, g_idx = n, n + 1
        pts = np.vstack([self._verts, start, goal]) if n else np.array([start, goal])
        links: dict[int, list[tuple[int, float]]] = {
            s_idx: self._links_of(pts[s_idx]), g_idx: self._links_of(pts[g_idx])}
        goal_links = dict(links[g_idx])
        dist = {s_idx: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, s_idx)]
        while heap:
            d, node = heapq.heappop(heap)
            if node == g_idx:
                break
            if d > dist.get(node, np.inf):
                continue
            out = links[s_idx] if node == s_idx else self._neighbours(node)
            nbrs = list(out)
            if node in goal_links:
                nbrs.append((g_idx, goal_links[node]))
            for nxt, step in nbrs:
                nd = d + step
                if nd < dist.get(nxt, np.inf):
                    dist[nxt] = nd
                    prev[nxt] = node
                    heapq.heappush(heap, (nd, nxt))
        if g_idx not in prev:
            return np.array([start, goal])
        chain = [g_idx]
        while chain[-1] != s_idx:
            chain.append(prev[chain[-1]])
        return np.asarray(pts[chain[::-1]])
