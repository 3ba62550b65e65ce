"""Candidate Voronoi neighbour pairs of 2D generators, and the extent of each Voronoi edge.

A pair (i, j) comes with "constraint" generators k: the Voronoi edge of (i, j) is the part of
their bisector closer to i than to every k. The pair list must contain every pair of Voronoi
neighbours of the unbounded diagram (extra pairs are harmless: their edge comes out empty).

- n <= SMALL_N: all pairs, every generator a constraint (exact for any input, also collinear).
- otherwise: Delaunay edges (scipy/Qhull); constraints are the two opposite vertices, so the
  edge ends at the two circumcentres (paper Remark 2).
- collinear input (Qhull refuses it): pairs of generators up to 3 apart along the line, with
  the generators up to 4 further on each side as constraints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay, QhullError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

SMALL_N = 12


@dataclass(frozen=True)
class EdgeSet:
    """Bisector data of candidate pairs. Shapes: E pairs; all {B} metres.

    i, j: (E,) generator indices; mid: (E, 2) midpoint; nrm: (E, 2) unit normal from i to j;
    tan: (E, 2) unit tangent, i on its left; s_lo, s_hi: (E,) extent of the Voronoi edge
    along tan from mid (may be infinite); sep: (E,) |p_j - p_i|; degenerate: Qhull dropped
    points as coplanar (they coincide with others).
    """

    i: IntArray
    j: IntArray
    mid: FloatArray
    nrm: FloatArray
    tan: FloatArray
    s_lo: FloatArray
    s_hi: FloatArray
    sep: FloatArray
    degenerate: bool


def _candidates(pts: FloatArray) -> tuple[IntArray, IntArray, IntArray, bool]:
    n = len(pts)
    if n <= SMALL_N:
        i, j = np.triu_indices(n, k=1)
        return i, j, np.broadcast_to(np.arange(n), (len(i), n)), False
    try:
        tri = Delaunay(pts)
    except QhullError:
        return _collinear_candidates(pts)
    simp, nb = tri.simplices, tri.neighbors
    ntri = len(simp)
    ei = np.concatenate([simp[:, 1], simp[:, 2], simp[:, 0]])
    ej = np.concatenate([simp[:, 2], simp[:, 0], simp[:, 1]])
    opp = simp.T.reshape(-1)
    nbr = nb.T.reshape(-1)
    keep = (nbr < 0) | (np.tile(np.arange(ntri), 3) < nbr)
    ei, ej, opp, nbr = ei[keep], ej[keep], opp[keep], nbr[keep]
    opp2 = np.where(nbr >= 0, simp[nbr].sum(axis=1) - ei - ej, ei)  # ei = "no constraint"
    return ei, ej, np.column_stack([opp, opp2]), len(tri.coplanar) > 0


def _collinear_candidates(pts: FloatArray) -> tuple[IntArray, IntArray, IntArray, bool]:
    n = len(pts)
    centred = pts - pts.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    order = np.argsort(centred @ vt[0], kind="stable")
    rank = np.arange(n)
    ii, jj, cc = [], [], []
    for w in (1, 2, 3):
        r = rank[: n - w]
        ii.append(order[r])
        jj.append(order[r + w])
        win = np.clip(r[:, None] + np.arange(-4, w + 5)[None, :], 0, n - 1)
        cc.append(order[win])
    width = max(c.shape[1] for c in cc)
    cc = [np.pad(c, ((0, 0), (0, width - c.shape[1])), mode="edge") for c in cc]
    return np.concatenate(ii), np.concatenate(jj), np.concatenate(cc), False


def voronoi_edges(pts_b: FloatArray) -> EdgeSet:
    """Candidate pairs of generators pts_b (N >= 2, 2) and their Voronoi edge extents."""
    i, j, cand, degenerate = _candidates(pts_b)
    x, y = pts_b[:, 0], pts_b[:, 1]
    xi, yi, xj, yj = x[i], y[i], x[j], y[j]
    dx, dy = xj - xi, yj - yi
    sep = np.hypot(dx, dy)
    inv = 1.0 / np.where(sep > 0.0, sep, 1.0)
    nx, ny = dx * inv, dy * inv
    mid = np.column_stack([0.5 * (xi + xj), 0.5 * (yi + yj)])
    nrm = np.column_stack([nx, ny])
    tan = np.column_stack([-ny, nx])
    # constraint from k: (mid + s tan - (p_i + p_k)/2) . (p_k - p_i) <= 0  <=>  a s <= b
    xk, yk = x[cand], y[cand]
    wx, wy = xk - xi[:, None], yk - yi[:, None]
    a = wy * nx[:, None] - wx * ny[:, None]
    b = 0.5 * ((xk - xj[:, None]) * wx + (yk - yj[:, None]) * wy)
    self_pair = (cand == i[:, None]) | (cand == j[:, None])  # i, j (or "none") constrain nothing
    a[self_pair] = 0.0
    b[self_pair] = 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = b / a
    s_hi = np.where(a > 0.0, ratio, np.inf).min(axis=1)
    s_lo = np.where(a < 0.0, ratio, -np.inf).max(axis=1)
    blocked = ((a == 0.0) & (b < 0.0)).any(axis=1) | (sep == 0.0)
    s_lo[blocked] = np.inf
    s_hi[blocked] = -np.inf
    return EdgeSet(i, j, mid, nrm, tan, s_lo, s_hi, sep, degenerate)
