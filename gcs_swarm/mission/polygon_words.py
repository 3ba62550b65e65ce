"""Why a ground polygon (x, y metres) is not a usable field outline, in plain words.

shapely's ``explain_validity`` names a coordinate ("Self-intersection[3.2 7.1]"); an agronomist
needs to know which edges of the outline they drew cross. Vertices are numbered from 1, in the
order they were given, and edge "2-3" joins vertex 2 to vertex 3.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray

_REPEAT_TOL_M = 0.01  # two vertices closer than 1 cm are one vertex given twice
_MIN_AREA_M2 = 0.01


def polygon_problem(points_m: NDArray[np.float64]) -> str | None:
    """The first reason ``points_m`` (k, 2) is not a simple polygon with an area, or None."""
    count = len(points_m)
    if count < 3:
        return f"a polygon needs at least 3 vertices, got {count}"
    if not np.all(np.isfinite(points_m)):
        return "the vertices must be finite numbers"
    for b in range(1, count):
        gaps = np.hypot(*(points_m[:b] - points_m[b]).T)
        a = int(np.argmin(gaps))
        if gaps[a] < _REPEAT_TOL_M:
            return f"vertex {b + 1} repeats vertex {a + 1}"
    x, y = points_m[:, 0], points_m[:, 1]
    area_m2 = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
    extent_m = float(np.ptp(points_m, axis=0).max())
    if area_m2 < max(_MIN_AREA_M2, 1e-9 * extent_m**2):
        return f"the vertices lie on one line: the outline has no area ({area_m2:.3g} m^2)"
    if shapely.Polygon(points_m).is_valid:
        return None
    return _crossing(points_m) or "the outline touches itself"


def _edge_name(i: int, count: int) -> str:
    return f"{i + 1}-{(i + 1) % count + 1}"


def _crossing(points_m: NDArray[np.float64]) -> str | None:
    """Name the first two edges that cross or overlap (only run on invalid outlines)."""
    count = len(points_m)
    edges = [shapely.LineString([points_m[i], points_m[(i + 1) % count]]) for i in range(count)]
    for i in range(count):
        for j in range(i + 1, count):
            adjacent = j == i + 1 or (i == 0 and j == count - 1)
            meet = edges[i].intersection(edges[j])
            if adjacent:
                if meet.length > 0:  # a spike: the outline doubles back on itself
                    shared = j + 1 if j == i + 1 else 1
                    return (f"the outline doubles back on itself at vertex {shared} "
                            f"(edges {_edge_name(i, count)} and {_edge_name(j, count)} overlap)")
                continue
            if not meet.is_empty:
                return (f"edges {_edge_name(i, count)} and {_edge_name(j, count)} cross: the "
                        "boundary must not cross itself (are the vertices in order around it?)")
    return None
