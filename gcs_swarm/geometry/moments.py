"""Mass and first moment of every bounded Voronoi cell by boundary integration (phi = 1).

The shoelace sums of eq. 14 are sums over the directed boundary edges of a cell, so the cells
never need to be built as rings. The boundary of cell i within the region Q consists of
(a) the parts of its Voronoi edges that lie inside Q and (b) the parts of Q's outline that are
closer to i than to any other generator. For (a), each bisector line is cut by Q's outline
(crossings pair up into entry/exit intervals, also for non-convex Q), the intervals are clipped
to the Voronoi edge's extent, and each piece is added to i and, reversed, to j, so these terms
cancel exactly in the sum over cells. For (b), Q's outline is split at the crossing points
that lie on Voronoi edges, and every sub-segment goes to the nearest generator among those of
the crossings at its two ends (all of the crossings at one point: at a Voronoi vertex on the
outline several edges cross at once). The cell masses therefore sum to Q's shoelace area up to
rounding, for any n, and a cell cut by a non-convex Q into several pieces is handled like any
other.

Ties (as in `small`): a point exactly on the bisector of (i, j) belongs to the lower index.
Both (a) and (b) decide sides from one antisymmetric number per (point, pair), the offset
(q - m_ij) . (p_j - p_i), evaluated the same way for the crossing test, the crossing position
and the owner of an outline piece, so a bisector that runs along an outline edge (a regular
grid in a U) is counted once, as that edge of one cell.

Cost: a fixed number of numpy calls over arrays of E x l (E ~ 3 n candidate pairs, l region
vertices) and S x K x K (S outline pieces, K candidate owners, 4 unless crossings coincide);
no per-cell Python loop.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.geometry.pairs import EdgeSet

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

_GROUP_TOL_U = 1e-9  # crossings closer than this (in edge parameter) are one point


def _cross2(a: FloatArray, b: FloatArray) -> FloatArray:
    out: FloatArray = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _offset(rx: FloatArray, ry: FloatArray, xa: FloatArray, ya: FloatArray,
            xb: FloatArray, yb: FloatArray) -> FloatArray:
    """(r - m_ab) . (p_b - p_a) (m^2), elementwise with broadcasting: < 0 on a's side.
    Exactly antisymmetric in (a, b), and the same bits wherever it is evaluated, so every
    side decision about one pair agrees."""
    dx = xb - xa
    dy = yb - ya
    out: FloatArray = (rx - 0.5 * (xa + xb)) * dx + (ry - 0.5 * (ya + yb)) * dy
    return out


def _on_b_side(off: FloatArray, a: IntArray, b: IntArray) -> NDArray[np.bool_]:
    """Whether a point with offset `off` from the bisector of (a, b) belongs to b's side
    (a point on the bisector belongs to the lower index)."""
    out: NDArray[np.bool_] = (off > 0.0) | ((off == 0.0) & (b < a))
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
    mid, tan = edges.mid, edges.tan
    ei, ej = edges.i, edges.j
    px, py = pts_b[:, 0], pts_b[:, 1]

    # (a) crossings of each bisector with each region edge; sides by the tie rule
    d0 = _offset(r0[None, :, 0], r0[None, :, 1], px[ei, None], py[ei, None],
                 px[ej, None], py[ej, None])  # (E, l)
    side = _on_b_side(d0, ei[:, None], ej[:, None])
    d1 = d0[:, nxt]
    crosses = side != side[:, nxt]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(crosses, np.clip(d0 / (d0 - d1), 0.0, 1.0), 0.0)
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
    idx = np.concatenate([ei, ej])
    rel = mid[None, :, :] - np.stack([pts_b[ei], pts_b[ej]])  # (2, E, 2)
    k_mt = _cross2(rel, tan[None, :, :]) * np.array([1.0, -1.0])[:, None]  # j's pieces reversed
    area2_e = k_mt * length
    mom_e = k_mt[:, :, None] * (2.0 * rel * length[:, None] + tan * quad[:, None])
    area2 = np.bincount(idx, area2_e.reshape(-1), minlength=n)
    mom_x = np.bincount(idx, mom_e[:, :, 0].reshape(-1), minlength=n)
    mom_y = np.bincount(idx, mom_e[:, :, 1].reshape(-1), minlength=n)

    # (b) the region outline, split where Voronoi edges meet it (a crossing a rounding error
    # past an edge's end is kept: an extra split point only adds candidates)
    tol_s = 1e-9 * float(np.ptp(poly_b, axis=0).max())
    on_edge = crosses & (s >= edges.s_lo[:, None] - tol_s) & (s <= edges.s_hi[:, None] + tol_s)
    e_idx, k_idx = np.nonzero(on_edge)
    u_c = u[e_idx, k_idx]
    n_c = len(e_idx)
    # outline points: vertices (edge k, u = 0), then crossings; a crossing at u = 1 is the
    # start of the next edge
    at_end = u_c >= 1.0
    k_c = np.where(at_end, (k_idx + 1) % l, k_idx)
    u_c = np.where(at_end, 0.0, u_c)
    pt_edge = np.concatenate([np.arange(l), k_c])
    pt_u = np.concatenate([np.zeros(l), u_c])
    order = np.lexsort((pt_u, pt_edge))  # stable: a vertex before a crossing at the same place
    pt_edge, pt_u = pt_edge[order], pt_u[order]
    q = np.concatenate([r0, r0[k_c] + u_c[:, None] * seg[k_c]])[order]
    q_next = np.concatenate([q[1:], q[:1]])
    if n_c == 0:
        probe = 0.5 * (r0[0] + r1[0])
        owner = np.full(len(q), int(np.argmin(np.sum((pts_b - probe) ** 2, axis=1))))
    else:
        owner = _outline_owners(r0, r1, pts_b, ei[e_idx], ej[e_idx], order, pt_edge, pt_u, l)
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


def _outline_owners(
    r0: FloatArray, r1: FloatArray, pts_b: FloatArray, ci: IntArray, cj: IntArray,
    order: IntArray, pt_edge: IntArray, pt_u: FloatArray, l: int,
) -> IntArray:
    """Owner of each outline piece q[s] -> q[s + 1] (S = l + C pieces, sorted outline order).

    ci, cj: (C,) the pairs of the crossings; order: sorted position -> point (vertices first,
    then crossings); pt_edge, pt_u: (S,) the sorted points' edge and parameter. Candidates are
    the generators of every crossing at the piece's start and end point. The owner is the
    nearest candidate to the piece's midpoint; where the nearest two are within rounding of a
    tie, it is the one that beats every other candidate by the sign of the offset interpolated
    between the edge's end vertices (the numbers the crossing test used)."""
    n_pts = len(order)
    is_c = order >= l
    c_sorted = order[is_c] - l  # crossings in outline order
    n_c = len(c_sorted)
    # group coincident crossings (cyclically: one at the end may be the point of the first)
    gpos = pt_edge[is_c] + pt_u[is_c]
    gap = np.diff(gpos, prepend=gpos[-1] - l)
    new = gap > _GROUP_TOL_U
    if new.all():  # the usual case: no two crossings at one point
        gid = np.arange(n_c)
        group_gens = np.column_stack([ci[c_sorted], cj[c_sorted]])
    else:
        gid, group_gens = _crossing_groups(new, c_sorted, ci, cj)
    c_pos = np.cumsum(is_c) - 1  # last crossing at or before each outline point
    prev_g = gid[c_pos % n_c]
    next_g = gid[(c_pos + 1) % n_c]
    cand = np.sort(np.concatenate([group_gens[prev_g], group_gens[next_g]], axis=1), axis=1)
    # piece s lies on edge pt_edge[s] from pt_u[s] to the next point's parameter (1 at a vertex)
    nxt = np.roll(np.arange(n_pts), -1)
    u_m = 0.5 * (pt_u + np.where(pt_edge[nxt] == pt_edge, pt_u[nxt], 1.0))
    k = pt_edge
    seg = r1[k] - r0[k]
    probe = r0[k] + u_m[:, None] * seg
    dist2 = np.sum((pts_b[cand] - probe[:, None, :]) ** 2, axis=2)  # (S, K)
    best = np.argmin(dist2, axis=1)  # ties: the lower index (cand is sorted)
    rows = np.arange(n_pts)
    owner: IntArray = cand[rows, best]
    # near-ties (a piece along a bisector): decide by the offsets, as the crossing test did;
    # the offsets' scale bounds their rounding, far below the 1e-9 margin
    d_min = dist2[rows, best]
    d_other = np.where(cand == owner[:, None], np.inf, dist2).min(axis=1)
    scale2 = (np.sqrt(np.sum(seg * seg, axis=1)) + 2.0 * np.sqrt(d_other)) ** 2
    near = np.nonzero(d_other - d_min <= 1e-9 * scale2)[0]
    if len(near):
        owner[near] = _owners_by_offsets(r0, r1, pts_b, cand[near], k[near], u_m[near])
    return owner


def _crossing_groups(
    new: NDArray[np.bool_], c_sorted: IntArray, ci: IntArray, cj: IntArray
) -> tuple[IntArray, IntArray]:
    """(group of each sorted crossing (C,), generators of each group's crossings (G, 2 W),
    padded with the first member's) for coincident crossings; new marks a group's start."""
    n_c = len(c_sorted)
    if not new.any():
        new = new.copy()
        new[0] = True
    n_g = int(new.sum())
    gid = (np.cumsum(new) - 1) % n_g  # leading members join the last group
    counts = np.bincount(gid, minlength=n_g)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    by_group = np.argsort(gid, kind="stable")
    rank = np.arange(n_c) - starts[gid[by_group]]
    members = np.empty((n_g, int(counts.max())), dtype=np.intp)
    members[:, :] = c_sorted[by_group][starts][:, None]
    members[gid[by_group], rank] = c_sorted[by_group]
    return gid, np.concatenate([ci[members], cj[members]], axis=1)


def _owners_by_offsets(
    r0: FloatArray, r1: FloatArray, pts_b: FloatArray, cand: IntArray, k: IntArray,
    u_m: FloatArray,
) -> IntArray:
    """For pieces on edges k at parameter u_m: the candidate (S, K) that beats every other by
    the interpolated offset and the tie rule (or, failing that, the most others)."""
    xa, ya = pts_b[cand, 0][:, :, None], pts_b[cand, 1][:, :, None]  # (S, K, 1)
    xb, yb = pts_b[cand, 0][:, None, :], pts_b[cand, 1][:, None, :]  # (S, 1, K)
    a, b = cand[:, :, None], cand[:, None, :]
    off0 = _offset(r0[k, 0, None, None], r0[k, 1, None, None], xa, ya, xb, yb)
    off1 = _offset(r1[k, 0, None, None], r1[k, 1, None, None], xa, ya, xb, yb)
    um = u_m[:, None, None]
    off_m = (1.0 - um) * off0 + um * off1
    beats = ~_on_b_side(off_m, a, b) | (a == b)  # a wins against b (or they are one generator)
    wins = beats.all(axis=2)
    best = np.where(wins.any(axis=1), np.argmax(wins, axis=1), np.argmax(beats.sum(axis=2), 1))
    owner: IntArray = cand[np.arange(len(cand)), best]
    return owner
