"""Why a ground polygon (x, y metres) is not a usable field outline, in plain words.

shapely's ``explain_validity`` names a coordinate ("Self-intersection[3.2 7.1]"); an agronomist
needs to know which edges of the outline they drew cross. Vertices are numbered from 1, in the
order they were given, and edge "2-3" joins vertex 2 to vertex 3.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray

from gcs_swarm.geometry.region import first_repeat

_REPEAT_TOL_M = 0.01  # two vertices closer than 1 cm are one vertex given twice
_MIN_AREA_M2 = 0.01


def polygon_problem(points_m: NDArray[np.float64]) -> str | None:
    """The first reason ``points_m`` (k, 2) is not a simple polygon with an area, or None."""
    count = len(points_m)
    if count < 3:
        return f"a polygon needs at least 3 vertices, got {count}"
    if not np.all(np.isfinite(points_m)):
        return "the vertices must be finite numbers"
    repeat = first_repeat(points_m, _REPEAT_TOL_M * (1.0 - 1e-12), by_later=True)
    if repeat is not None:  # (closer than 1 cm: the tree's "at most", a hair inside)
        a, b = repeat
        return f"vertex {b + 1} repeats vertex {a + 1}"
    centred_m = points_m - points_m.mean(axis=0)
    extent_m = float(np.ptp(points_m, axis=0).max())
    # Distance of the vertices from their best-fit line (not the signed area: a bow-tie's
    # two lobes cancel to zero area without being collinear).
    thickness_m = float(np.linalg.svd(centred_m, compute_uv=False)[-1]) / np.sqrt(count)
    if thickness_m < max(1e-3, 1e-9 * extent_m):
        return "the vertices lie on one line: the outline has no area"
    if not shapely.Polygon(points_m).is_valid:
        return _crossing(points_m) or "the outline touches itself"
    x, y = points_m[:, 0], points_m[:, 1]
    area_m2 = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))
    if area_m2 < _MIN_AREA_M2:
        return f"the outline has almost no area ({area_m2:.3g} m^2)"
    return None


def _edge_name(i: int, count: int) -> str:
    return f"{i + 1}-{(i + 1) % count + 1}"


def _crossing(points_m: NDArray[np.float64]) -> str | None:
    """Name the first two edges that cross or overlap (only run on invalid outlines)."""
    count = len(points_m)
    edges = shapely.linestrings(np.stack([points_m, np.roll(points_m, -1, axis=0)], axis=1))
    for i in range(count):  # spikes first: the clearer message for a doubled-back vertex
        j = (i + 1) % count
        back = points_m[i] - points_m[j]
        ahead = points_m[(j + 1) % count] - points_m[j]
        cos_angle = float(back @ ahead) / float(np.linalg.norm(back) * np.linalg.norm(ahead))
        if cos_angle > 1 - 1e-6:  # the edges leave the vertex in the same direction
            return (f"the outline doubles back on itself at vertex {j + 1} "
                    f"(edges {_edge_name(i, count)} and {_edge_name(j, count)} overlap)")
    # every pair of edges whose boxes meet, from a spatial index (O(n log n) for an outline
    # of thousands of vertices), then the first pair (in edge order) that really meets
    tree = shapely.STRtree(edges)
    first, second = tree.query(edges, predicate="intersects")
    apart = (second >= first + 2) & ~((first == 0) & (second == count - 1))
    hits = sorted(zip(first[apart].tolist(), second[apart].tolist(), strict=True))
    if not hits:
        return None
    i, j = hits[0]
    return (f"edges {_edge_name(i, count)} and {_edge_name(j, count)} cross: the "
            "boundary must not cross itself (are the vertices in order around it?)")
