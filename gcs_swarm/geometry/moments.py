"""Mass and first moment of every bounded Voronoi cell by boundary integration (phi = 1).

The shoelace sums of eq. 14 are sums over the directed boundary edges of a cell, so the cells
never need to be built as rings. The boundary of cell i within the region Q consists of
(a) the parts of its Voronoi edges that lie inside Q and (b) the parts of Q's outline that are
closer to i than to any other generator. For (a), each bisector line is cut by Q's outline
(crossing rule: a region vertex on the line counts as on its + side, so crossings pair up into
entry/exit intervals even for non-convex Q), the intervals are clipped to the Voronoi edge's
extent, and each piece is added to i and, reversed, to j, so these terms cancel exactly in the
sum over cells. For (b), Q's outline is split at the crossing points that lie on Voronoi edges,
and every sub-segment goes to the nearest of the (at most 4) generators of the crossings that
bound it. The cell masses therefore sum to Q's shoelace area up to rounding, for any n, and a
cell cut by a non-convex Q into several pieces is handled like any other.

Cost: a fixed number of numpy calls over arrays of E x l (E ~ 3 n candidate pairs, l region
vertices); no per-cell Python loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.geometry.pairs import EdgeSet

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def _cross2(a: FloatArray, b: FloatArray) -> FloatArray:
    out: FloatArray = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def cell_moments(
    poly_b: FloatArray, pts_b: FloatArray, edges: EdgeSet, min_edge_len_m: float
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Return (mass (N,) m^2, first moment about each generator (N, 2) m^3, and the
    bounded-neighbour mask (E,)); the centroid is pts_b + moment / mass.

    poly_b: (l, 2) counter-clockwise region outline; pts_b: (N, 2) distinct generators; the
    mask marks pairs whose cells share a boundary piece longer than min_edge_len_m inside Q.
    """
    n = len(pts_b)
    l = len(poly_b)
    r0 = poly_b
    nxt = np.concatenate([np.arange(1, l), [0]])
    r1 = poly_b[nxt]
    seg = r1 - r0
    mid, nrm, tan = edges.mid, edges.nrm, edges.tan

    # (a) crossings of each bisector with each region edge
    d0 = nrm @ r0.T - (mid[:, 0] * nrm[:, 0] + mid[:, 1] * nrm[:, 1])[:, None]  # (E, l)
    side = d0 >= 0.0
    d1 = d0[:, nxt]
    crosses = side != side[:, nxt]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(crosses, d0 / (d0 - d1), 0.0)
    s = tan @ r0.T + u * (tan @ seg.T) - (mid[:, 0] * tan[:, 0] + mid[:, 1] * tan[:, 1])[:, None]
    s_sorted = np.sort(np.where(crosses, s, np.inf), axis=1)
    half = l // 2
    lo = np.maximum(s_sorted[:, 0 : 2 * half : 2], edges.s_lo[:, None])
    hi = np.minimum(s_sorted[:, 1 : 2 * half : 2], edges.s_hi[:, None])
    inside = hi > lo
    lo = np.where(inside, lo, 0.0)
    hi = np.where(inside, hi, 0.0)
    length = (hi - lo).sum(axis=1)
    quad = (hi * hi - lo * lo).sum(axis=1)
    # each cell's sums are taken about its own generator (better conditioned for small cells);
    # for a piece A -> B of the bisector, cross(A - o, B - o) = (hi - lo) cross(mid - o, tan)
    idx = np.concatenate([edges.i, edges.j])
    rel = mid[None, :, :] - np.stack([pts_b[edges.i], pts_b[edges.j]])  # (2, E, 2)
    k_mt = _cross2(rel, tan[None, :, :]) * np.array([1.0, -1.0])[:, None]  # j's pieces reversed
    area2_e = k_mt * length
    mom_e = k_mt[:, :, None] * (2.0 * rel * length[:, None] + tan * quad[:, None])
    area2 = np.bincount(idx, area2_e.reshape(-1), minlength=n)
    mom_x = np.bincount(idx, mom_e[:, :, 0].reshape(-1), minlength=n)
    mom_y = np.bincount(idx, mom_e[:, :, 1].reshape(-1), minlength=n)

    # (b) the region outline, split where Voronoi edges meet it
    on_edge = crosses & (s >= edges.s_lo[:, None]) & (s <= edges.s_hi[:, None])
    e_idx, k_idx = np.nonzero(on_edge)
    u_c = u[e_idx, k_idx]
    pts_c = r0[k_idx] + u_c[:, None] * seg[k_idx]
    n_c = len(e_idx)
    g = np.concatenate([np.arange(l, dtype=np.float64), k_idx + u_c])
    order = np.argsort(g, kind="stable")
    q = np.concatenate([r0, pts_c])[order]
    q_next = np.concatenate([q[1:], q[:1]])
    if n_c == 0:
        owner = np.full(len(q), int(np.argmin(np.sum((pts_b - r0[0]) ** 2, axis=1))))
    else:
        is_c = order >= l
        c_pos = np.cumsum(is_c) - 1  # last crossing at or before each outline point
        pair_c = np.column_stack([edges.i[e_idx], edges.j[e_idx]])[order[is_c] - l]
        prev_c = pair_c[c_pos % n_c]
        next_c = pair_c[(c_pos + 1) % n_c]
        cand = np.concatenate([prev_c, next_c], axis=1)  # (S, 4)
        probe = 0.5 * (q + q_next)
        dist2 = np.sum((pts_b[cand] - probe[:, None, :]) ** 2, axis=2)
        owner = cand[np.arange(len(q)), np.argmin(dist2, axis=1)]
    q_rel = q - pts_b[owner]
    q_next_rel = q_next - pts_b[owner]
    c = _cross2(q_rel, q_next_rel)
    area2 += np.bincount(owner, c, minlength=n)
    mom_x += np.bincount(owner, (q_rel[:, 0] + q_next_rel[:, 0]) * c, minlength=n)
    mom_y += np.bincount(owner, (q_rel[:, 1] + q_next_rel[:, 1]) * c, minlength=n)
    mass: FloatArray = np.asarray(0.5 * area2, dtype=np.float64)
    first_moment: FloatArray = np.column_stack([mom_x, mom_y]) / 6.0
    shared: NDArray[np.bool_] = length > min_edge_len_m
    return mass, first_moment, shared
