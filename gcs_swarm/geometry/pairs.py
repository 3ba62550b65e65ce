"""Candidate Voronoi neighbour pairs of 2D generators, and the extent of each Voronoi edge.

A pair (i, j) comes with "constraint" generators k: the Voronoi edge of (i, j) is the part of
their bisector closer to i than to every k. The pair list must contain every pair of Voronoi
neighbours of the unbounded diagram (extra pairs are harmless: their edge comes out empty).

- n <= SMALL_N: all pairs, every generator a constraint (exact for any input, also collinear).
- otherwise: Delaunay edges (scipy/Qhull); constraints are the two opposite vertices, so the
  edge ends at the two circumcentres (paper Remark 2). Given a `DelaunayCache` (the
  coordinator's, tick after tick) the last triangulation is repaired (the compiled
  `repair_kernel`: hull triangles dropped or added where points moved on or off the hull,
  then edge flips) when it still triangulates the moved generators; Qhull runs only when it
  does not. The same Delaunay triangulation wherever it is unique, so the same pairs in the
  same canonical order.
- collinear input (Qhull refuses it): pairs of generators up to 3 apart along the line, with
  the generators up to 4 further on each side as constraints.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay, QhullError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

SMALL_N = 12

PairsFn = Callable[[NDArray[np.intc], NDArray[np.intc]], tuple[IntArray, IntArray, IntArray]]
EdgeArrays = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
ArraysFn = Callable[[FloatArray, IntArray, IntArray, IntArray], EdgeArrays]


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


def delaunay(pts: FloatArray) -> Delaunay | None:
    """Qhull's triangulation of pts (N > 2, 2), or None for collinear input (Qhull refuses
    it)."""
    try:
        return Delaunay(pts)
    except QhullError:
        return None


def delaunay_pairs(
    simplices: NDArray[np.intc], neighbors: NDArray[np.intc]
) -> tuple[IntArray, IntArray, IntArray]:
    """Delaunay edges (i, j) (E,), each once, with their constraints (E, 2): the vertex
    opposite in the triangle that lists the edge and the one opposite in its neighbour (i,
    meaning "none", on the hull). Order: i < j, sorted by (i, j)."""
    simp, nb = simplices, neighbors
    ntri = len(simp)
    ei = np.concatenate([simp[:, 1], simp[:, 2], simp[:, 0]])
    ej = np.concatenate([simp[:, 2], simp[:, 0], simp[:, 1]])
    opp = simp.T.reshape(-1)
    nbr = nb.T.reshape(-1)
    keep = (nbr < 0) | (np.tile(np.arange(ntri), 3) < nbr)
    ei, ej, opp, nbr = ei[keep], ej[keep], opp[keep], nbr[keep]
    opp2 = np.where(nbr >= 0, simp[nbr].sum(axis=1) - ei - ej, ei)  # ei = "no constraint"
    cand: IntArray = np.column_stack([opp, opp2]).astype(np.intp)
    # canonical order (i < j, sorted by (i, j)): the pairs of a triangulation do not depend
    # on how its triangles happen to be listed (Qhull's output or a repaired one)
    lo = np.minimum(ei, ej).astype(np.intp)
    hi = np.maximum(ei, ej).astype(np.intp)
    order = np.argsort(lo * (int(hi.max(initial=0)) + 1) + hi, kind="stable")
    return lo[order], hi[order], cand[order]


#: repair(pts (N, 2), simplices, neighbors (>= 2 N, 3), triangles) -> (flips or -1,
#: triangles): see `_general_nb._repair_py` (arrays changed in place)
RepairFn = Callable[[FloatArray, NDArray[np.intc], NDArray[np.intc], int], tuple[int, int]]


class DelaunayCache:
    """The last Delaunay triangulation of a sequence of generator sets (a control loop's,
    tick after tick), for `candidates` to repair instead of triangulating afresh.

    Holds Qhull's simplices (counter-clockwise) and neighbours of the last call, as repaired
    since (in buffers of 2 N rows: a repair may add hull triangles); kept only when Qhull
    dropped no point. Counters: ``repaired`` (calls served by the repair), ``rebuilt`` (Qhull
    ran), ``flips`` (edge flips of the repairs).
    """

    def __init__(self) -> None:
        self._simp = np.empty((0, 3), dtype=np.intc)
        self._nbr = np.empty((0, 3), dtype=np.intc)
        self._ntri = 0
        self._n = 0
        self.repaired = 0
        self.rebuilt = 0
        self.flips = 0

    def triangulate(self, pts: FloatArray, repair: RepairFn | None
                    ) -> tuple[NDArray[np.intc], NDArray[np.intc], bool] | None:
        """(simplices, neighbors, Qhull dropped coincident points) of a Delaunay
        triangulation of pts (N > 2, 2), or None for collinear input. ``repair``: the
        repair kernel (None: Qhull every time). The arrays returned are views of the cache's
        own, read-only to the caller until the next call."""
        if repair is not None and self._ntri and self._n == len(pts):
            flips, ntri = repair(pts, self._simp, self._nbr, self._ntri)
            if flips >= 0:
                self.repaired += 1
                self.flips += flips
                self._ntri = ntri
                return self._simp[:ntri], self._nbr[:ntri], False
        self.rebuilt += 1
        self._ntri = 0
        tri = delaunay(pts)
        if tri is None:
            return None
        simp = np.array(tri.simplices, dtype=np.intc, order="C")
        nbr = np.array(tri.neighbors, dtype=np.intc, order="C")
        degenerate = len(tri.coplanar) > 0
        p = pts[simp]
        cw = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
              - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])) < 0.0
        if cw.any():  # scipy lists 2-D triangles counter-clockwise; the repair relies on it
            simp[cw] = simp[cw][:, [0, 2, 1]]
            nbr[cw] = nbr[cw][:, [0, 2, 1]]
        if not degenerate:
            ntri, n = len(simp), len(pts)
            if len(self._simp) < 2 * n:
                self._simp = np.empty((2 * n, 3), dtype=np.intc)
                self._nbr = np.empty((2 * n, 3), dtype=np.intc)
            self._simp[:ntri], self._nbr[:ntri] = simp, nbr
            self._ntri, self._n = ntri, n
        return simp, nbr, degenerate


#: `triangulation_points`' grid step, as a power of two times the points' spread (~1e-12)
SNAP_BITS = 40


def triangulation_points(pts: FloatArray) -> FloatArray:
    """pts (N, 2) rounded to a grid of 2^-40 of their spread (a power of two: exact), for
    the triangulation only (the edges and moments use pts as they are). A row of vehicles
    straight to the last bit in the mission frame is bent by ~1e-15 m in rotating to {B}
    (a formation, the benchmark's grid); rounded, it is straight again, and the repair
    (`DelaunayCache`) keeps Qhull's flat triangles along it instead of failing every other
    tick. A triangulation of points moved by 1e-12 of their spread is a Delaunay one of pts
    to that rounding: it can differ only in pairs whose Voronoi edge has no length."""
    spread = float(np.ptp(pts, axis=0).max()) if len(pts) else 0.0
    if not np.isfinite(spread) or spread <= 0.0:
        return pts
    step = 2.0 ** (np.floor(np.log2(spread)) - SNAP_BITS)
    out: FloatArray = np.round(pts / step) * step
    return out


def candidates(
    pts: FloatArray, pairs_fn: PairsFn = delaunay_pairs, cache: DelaunayCache | None = None,
    repair: RepairFn | None = None,
) -> tuple[IntArray, IntArray, IntArray, bool]:
    """Candidate pairs (i, j) (E,), their constraint generators (E, K) and whether Qhull
    dropped coincident points (see the module docstring for the three cases); pairs_fn turns
    Qhull's simplices and neighbours into pairs (`delaunay_pairs` or its compiled twin);
    ``cache`` with ``repair``: start from the last triangulation (`DelaunayCache`)."""
    n = len(pts)
    if n <= SMALL_N:
        i, j = np.triu_indices(n, k=1)
        return i, j, np.broadcast_to(np.arange(n), (len(i), n)), False
    tri_pts = triangulation_points(pts)
    if cache is not None:
        got = cache.triangulate(tri_pts, repair)
        if got is None:
            return _collinear_candidates(pts)
        simp, nbr, degenerate = got
        ei, ej, cand = pairs_fn(simp, nbr)
        return ei, ej, cand, degenerate
    tri = delaunay(tri_pts)
    if tri is None:
        return _collinear_candidates(pts)
    ei, ej, cand = pairs_fn(tri.simplices, tri.neighbors)
    return ei, ej, cand, len(tri.coplanar) > 0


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


def voronoi_edges(
    pts_b: FloatArray, pairs_fn: PairsFn = delaunay_pairs, arrays_fn: ArraysFn | None = None,
    cache: DelaunayCache | None = None, repair: RepairFn | None = None,
) -> EdgeSet:
    """Candidate pairs of generators pts_b (N >= 2, 2) and their Voronoi edge extents.
    pairs_fn, arrays_fn: `delaunay_pairs` and `edge_arrays` or their compiled twins; cache,
    repair: see `candidates`."""
    i, j, cand, degenerate = candidates(pts_b, pairs_fn, cache, repair)
    mid, nrm, tan, s_lo, s_hi, sep = (arrays_fn or edge_arrays)(pts_b, i, j, cand)
    return EdgeSet(i, j, mid, nrm, tan, s_lo, s_hi, sep, degenerate)


def edge_arrays(pts_b: FloatArray, i: IntArray, j: IntArray, cand: IntArray) -> EdgeArrays:
    """(mid, nrm, tan, s_lo, s_hi, sep) of `EdgeSet` for pairs (i, j) (E,) with constraint
    generators cand (E, K)."""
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
    return mid, nrm, tan, s_lo, s_hi, sep
