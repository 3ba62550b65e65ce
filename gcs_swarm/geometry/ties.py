"""Deterministic tie-breaking of coincident projections (Assumption 5 violated).

Rule: generators closer than `tie_tol_m(region)` = 1e-6 x the region's size (its largest
bounding-box side in {B}) are grouped (transitively). In each group, sorted by index, member k
(k = 0, 1, ...) is placed at x + 2 k tol d, where x is the lowest-index member's position and d
is a unit direction into the region at x: the first of 16 fixed directions (angle
0.1 + 2 pi q / 16) whose probe point at distance 2 m tol from x lies in the region, or, if x is
far outside, the direction to the region's nearest point. The members end up on a short
segment pointing into the region, so each one in the region keeps a non-empty cell.
The rule depends only on the group (positions and indices), so a vehicle that sees the whole
group computes the same offsets as the coordinator.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from gcs_swarm.geometry.region import PlanarRegion

FloatArray = NDArray[np.float64]

TIE_TOL_REL = 1e-6
_PROBE_ANGLES_RAD = 0.1 + 2.0 * np.pi * np.arange(16) / 16.0


def tie_tol_m(region: PlanarRegion) -> float:
    """Distance (m) below which two projections count as coincident."""
    return TIE_TOL_REL * region.scale_m


def _inward_direction(region: PlanarRegion, x_b: FloatArray, reach_m: float) -> FloatArray:
    dirs = np.column_stack([np.cos(_PROBE_ANGLES_RAD), np.sin(_PROBE_ANGLES_RAD)])
    ok = region.contains_b(x_b + reach_m * dirs) & region.contains_b(x_b + 0.5 * reach_m * dirs)
    if ok.any():
        return dirs[int(np.argmax(ok))]
    to_region = region.nearest_point_b(x_b[None, :])[0] - x_b
    norm = float(np.linalg.norm(to_region))
    return to_region / norm if norm > 0.0 else dirs[0]


def break_ties(
    region: PlanarRegion, pts_b: FloatArray, max_rounds: int = 4
) -> tuple[FloatArray, bool]:
    """Return (generators with coincident groups spread out (N, 2), whether anything moved)."""
    tol = tie_tol_m(region)
    pts = np.array(pts_b, dtype=np.float64)
    moved = False
    for _ in range(max_rounds):
        pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
        if len(pairs) == 0:
            break
        moved = True
        n = len(pts)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, label = connected_components(graph, directed=False)
        counts = np.bincount(label)
        for lab in np.nonzero(counts > 1)[0]:
            members = np.nonzero(label == lab)[0]  # ascending index order
            x = pts[members[0]].copy()
            d = _inward_direction(region, x, 2.0 * tol * len(members))
            pts[members] = x + (2.0 * tol * np.arange(len(members)))[:, None] * d
    return pts, moved
