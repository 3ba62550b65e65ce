"""Shortest transit between two points inside a polygonal region (visibility graph).

Turns between lanes and transits between cells must not cut across an exclusion zone or
leave the field; the shortest such path bends only at the region's vertices, so Dijkstra on
the visibility graph of the region's vertices finds it. Falls back to the straight segment
when the endpoints cannot be joined inside the region (e.g. it is in disjoint pieces).
"""

from __future__ import annotations

import heapq

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import LineString, Point
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points
from shapely.prepared import PreparedGeometry, prep

FloatArray = NDArray[np.float64]


class Router:
    """Shortest paths inside ``region`` (ENU metres) between arbitrary points."""

    def __init__(self, region: BaseGeometry, tol_m: float = 1e-6) -> None:
        self._region = region
        self._inside: PreparedGeometry = prep(region.buffer(tol_m))
        verts = shapely.get_coordinates(region.boundary)
        self._verts = np.unique(np.round(verts, 9), axis=0) if len(verts) else np.zeros((0, 2))
        n = len(self._verts)
        self._adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                if self._visible(self._verts[i], self._verts[j]):
                    d = float(np.linalg.norm(self._verts[j] - self._verts[i]))
                    self._adj[i].append((j, d))
                    self._adj[j].append((i, d))

    def _visible(self, a: FloatArray, b: FloatArray) -> bool:
        if np.allclose(a, b):
            return True
        return bool(self._inside.covers(LineString([a, b])))

    def path(self, start_m: FloatArray, goal_m: FloatArray) -> FloatArray:
        """(k, 2) polyline from start to goal inside the region (both ends included)."""
        start = np.asarray(start_m, dtype=float)
        goal = np.asarray(goal_m, dtype=float)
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
        if self._inside.contains(Point(pt)) or self._region.is_empty:
            return pt
        near, _ = nearest_points(self._region, Point(pt))
        return np.asarray(near.coords[0], dtype=float)

    def _route(self, start: FloatArray, goal: FloatArray) -> FloatArray:
        """Dijkstra on the visibility graph between two points inside the region."""
        if self._visible(start, goal):
            return np.array([start, goal])
        n = len(self._verts)
        s_idx, g_idx = n, n + 1
        pts = np.vstack([self._verts, start, goal]) if n else np.array([start, goal])
        links: dict[int, list[tuple[int, float]]] = {s_idx: [], g_idx: []}
        for k in (s_idx, g_idx):
            for i in range(n):
                if self._visible(pts[k], self._verts[i]):
                    d = float(np.linalg.norm(self._verts[i] - pts[k]))
                    links[k].append((i, d))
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
            out = links[s_idx] if node == s_idx else self._adj[node]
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
