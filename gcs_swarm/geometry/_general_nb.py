"""The general path (n > SMALL_N) of `pairs` and `moments` as scalar loops, compiled by numba
(imported lazily by `jit`; importing this module imports numba and may compile or load the
kernels).

Three kernels, each the same arithmetic as its numpy reference (which stays the reference
they are tested against), in the same order wherever a discrete decision reads the result,
and `repair_kernel` (no numpy twin: without numba Qhull runs every tick), which turns the
last tick's Delaunay triangulation into this tick's (tested against Qhull's):

- `pairs_kernel` = `pairs.delaunay_pairs`: Delaunay edges and their two constraints;
- `edges_kernel` = the arrays of `pairs.edge_set`: bisector midpoint, normal, tangent,
  Voronoi edge extent (s_lo, s_hi) and separation;
- `moments_kernel` = `moments.cell_moments`: (a) each bisector's crossings with the outline
  (sides by the offset (q - m_ij) . (p_j - p_i) and the lower-index tie rule), sorted along
  the bisector and paired into in-region intervals clipped to the Voronoi edge; (b) the
  outline split at the crossings that lie on Voronoi edges, sorted by (edge, parameter) with a
  vertex before a crossing at the same place, each piece owned by the nearest generator among
  those of the crossing groups at its ends, near-ties decided by the interpolated offsets.

numpy's vectorised version allocates E x l and S x K x K arrays and costs ~40 numpy calls
(~0.4 ms at n = 100); here one pass per edge and one over the outline, no temporaries beyond
O(E + l + crossings).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.geometry._nb_cache import njit_cached

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

_GROUP_TOL_U = 1e-9  # as `moments._GROUP_TOL_U`: crossings closer than this are one point


def _pairs_py(
    simp: NDArray[np.intc], nb: NDArray[np.intc]
) -> tuple[IntArray, IntArray, IntArray]:
    """`pairs.delaunay_pairs`: (i (E,), j (E,), constraints (E, 2)) of Qhull's simplices and
    neighbors (T, 3)."""
    ntri = simp.shape[0]
    ne = 0
    for side in range(3):
        for t in range(ntri):
            if nb[t, side] < 0 or t < nb[t, side]:
                ne += 1
    ei = np.empty(ne, dtype=np.intp)
    ej = np.empty(ne, dtype=np.intp)
    cand = np.empty((ne, 2), dtype=np.intp)
    e = 0
    for side in range(3):
        for t in range(ntri):
            other = nb[t, side]
            if other >= 0 and t >= other:
                continue
            a = simp[t, (side + 1) % 3]
            b = simp[t, (side + 2) % 3]
            ei[e] = a
            ej[e] = b
            cand[e, 0] = simp[t, side]
            if other >= 0:
                cand[e, 1] = simp[other, 0] + simp[other, 1] + simp[other, 2] - a - b
            else:
                cand[e, 1] = a  # "no constraint"
            e += 1
    # canonical order (i < j, sorted by (i, j)): the pairs of a triangulation do not depend
    # on how its triangles happen to be listed (Qhull's output or a repaired one)
    top = 0
    for e in range(ne):
        if ei[e] > ej[e]:
            a = ei[e]
            ei[e] = ej[e]
            ej[e] = a
        top = max(top, ej[e])
    key = np.empty(ne, dtype=np.intp)
    for e in range(ne):
        key[e] = ei[e] * (top + 1) + ej[e]
    order = np.argsort(key)
    si = np.empty(ne, dtype=np.intp)
    sj = np.empty(ne, dtype=np.intp)
    sc = np.empty((ne, 2), dtype=np.intp)
    for e in range(ne):
        o = order[e]
        si[e] = ei[o]
        sj[e] = ej[o]
        sc[e, 0] = cand[o, 0]
        sc[e, 1] = cand[o, 1]
    return si, sj, sc


def _edges_py(
    pts: FloatArray, ei: IntArray, ej: IntArray, cand: IntArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """`pairs.edge_set`'s arrays: (mid (E, 2), nrm (E, 2), tan (E, 2), s_lo (E,), s_hi (E,),
    sep (E,)) of pairs (ei, ej) with constraint generators cand (E, K)."""
    ne = ei.shape[0]
    kc = cand.shape[1]
    mid = np.empty((ne, 2))
    nrm = np.empty((ne, 2))
    tan = np.empty((ne, 2))
    s_lo = np.empty(ne)
    s_hi = np.empty(ne)
    sep = np.empty(ne)
    for e in range(ne):
        i = ei[e]
        j = ej[e]
        xi = pts[i, 0]
        yi = pts[i, 1]
        xj = pts[j, 0]
        yj = pts[j, 1]
        dx = xj - xi
        dy = yj - yi
        d = np.hypot(dx, dy)
        inv = 1.0 / (d if d > 0.0 else 1.0)
        nx = dx * inv
        ny = dy * inv
        mid[e, 0] = 0.5 * (xi + xj)
        mid[e, 1] = 0.5 * (yi + yj)
        nrm[e, 0] = nx
        nrm[e, 1] = ny
        tan[e, 0] = -ny
        tan[e, 1] = nx
        sep[e] = d
        lo = -np.inf
        hi = np.inf
        blocked = d == 0.0
        for c in range(kc):
            k = cand[e, c]
            if k in (i, j):
                continue  # i, j (or "none") constrain nothing
            xk = pts[k, 0]
            yk = pts[k, 1]
            wx = xk - xi
            wy = yk - yi
            a = wy * nx - wx * ny
            b = 0.5 * ((xk - xj) * wx + (yk - yj) * wy)
            if a > 0.0:
                hi = min(hi, b / a)
            elif a < 0.0:
                lo = max(lo, b / a)
            elif b < 0.0:
                blocked = True
        if blocked:
            lo = np.inf
            hi = -np.inf
        s_lo[e] = lo
        s_hi[e] = hi
    return mid, nrm, tan, s_lo, s_hi, sep


def _moments_py(
    poly: FloatArray, pts: FloatArray, ei: IntArray, ej: IntArray, mid: FloatArray,
    tan: FloatArray, s_lo: FloatArray, s_hi: FloatArray, min_edge_len_m: float,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """`moments.cell_moments`: (mass (N,) m^2, first moment about each generator (N, 2) m^3,
    bounded-neighbour mask (E,)). poly: (l, 2) CCW outline; pts: (N, 2) distinct generators;
    the pairs' bisector data as in `pairs.EdgeSet`."""
    n = pts.shape[0]
    l = poly.shape[0]
    ne = ei.shape[0]
    area2 = np.zeros(n)
    mom_x = np.zeros(n)
    mom_y = np.zeros(n)
    length_e = np.zeros(ne)
    seg_x = np.empty(l)
    seg_y = np.empty(l)
    for v in range(l):
        w = v + 1 if v + 1 < l else 0
        seg_x[v] = poly[w, 0] - poly[v, 0]
        seg_y[v] = poly[w, 1] - poly[v, 1]
    lo_x = hi_x = poly[0, 0]
    lo_y = hi_y = poly[0, 1]
    for v in range(l):
        lo_x = min(lo_x, poly[v, 0])
        hi_x = max(hi_x, poly[v, 0])
        lo_y = min(lo_y, poly[v, 1])
        hi_y = max(hi_y, poly[v, 1])
    tol_s = 1e-9 * max(hi_x - lo_x, hi_y - lo_y)
    d0 = np.empty(l)
    side = np.empty(l, dtype=np.bool_)
    s_buf = np.empty(l)
    # crossings on Voronoi edges, in (pair, outline edge) order: outline edge, u, generators
    cap = 2 * l + ne
    c_kij = np.empty((cap, 3), dtype=np.intp)  # outline edge, i, j
    c_u = np.empty(cap)
    n_c = 0

    # (a) each bisector's pieces inside the region, clipped to its Voronoi edge
    for e in range(ne):
        i = ei[e]
        j = ej[e]
        xa = pts[i, 0]
        ya = pts[i, 1]
        xb = pts[j, 0]
        yb = pts[j, 1]
        dx = xb - xa
        dy = yb - ya
        hx = 0.5 * (xa + xb)
        hy = 0.5 * (ya + yb)
        mx = mid[e, 0]
        my = mid[e, 1]
        tx = tan[e, 0]
        ty = tan[e, 1]
        mt = mx * tx + my * ty
        lo_e = s_lo[e]
        hi_e = s_hi[e]
        for v in range(l):
            d = (poly[v, 0] - hx) * dx + (poly[v, 1] - hy) * dy
            d0[v] = d
            side[v] = d > 0.0 or (d == 0.0 and j < i)
        nx_s = 0
        for v in range(l):
            w = v + 1 if v + 1 < l else 0
            if side[v] == side[w]:
                continue
            u = min(max(d0[v] / (d0[v] - d0[w]), 0.0), 1.0)
            s = (tx * poly[v, 0] + ty * poly[v, 1]) + u * (tx * seg_x[v] + ty * seg_y[v]) - mt
            # insertion into the sorted crossings along the bisector
            p = nx_s
            while p > 0 and s_buf[p - 1] > s:
                s_buf[p] = s_buf[p - 1]
                p -= 1
            s_buf[p] = s
            nx_s += 1
            if lo_e - tol_s <= s <= hi_e + tol_s:
                if n_c == cap:  # grow (inline: a helper costs a compile)
                    cap *= 2
                    kij_new = np.empty((cap, 3), dtype=np.intp)
                    u_new = np.empty(cap)
                    for c in range(n_c):
                        kij_new[c, 0] = c_kij[c, 0]
                        kij_new[c, 1] = c_kij[c, 1]
                        kij_new[c, 2] = c_kij[c, 2]
                        u_new[c] = c_u[c]
                    c_kij = kij_new
                    c_u = u_new
                c_kij[n_c, 0] = v
                c_kij[n_c, 1] = i
                c_kij[n_c, 2] = j
                c_u[n_c] = u
                n_c += 1
        length = 0.0
        quad = 0.0
        for m in range(nx_s // 2):
            lo = max(s_buf[2 * m], lo_e)
            hi = min(s_buf[2 * m + 1], hi_e)
            if hi > lo:
                length += hi - lo
                quad += hi * hi - lo * lo
        length_e[e] = length
        if length == 0.0:
            continue
        # sums about each cell's own generator; j traverses the piece reversed
        rx = mx - xa
        ry = my - ya
        k_mt = rx * ty - ry * tx
        area2[i] += k_mt * length
        mom_x[i] += k_mt * (2.0 * rx * length + tx * quad)
        mom_y[i] += k_mt * (2.0 * ry * length + ty * quad)
        rx = mx - xb
        ry = my - yb
        k_mt = -(rx * ty - ry * tx)
        area2[j] += k_mt * length
        mom_x[j] += k_mt * (2.0 * rx * length + tx * quad)
        mom_y[j] += k_mt * (2.0 * ry * length + ty * quad)

    # (b) the outline, split at those crossings; a crossing at u = 1 starts the next edge
    for c in range(n_c):
        if c_u[c] >= 1.0:
            c_kij[c, 0] = c_kij[c, 0] + 1 if c_kij[c, 0] + 1 < l else 0
            c_u[c] = 0.0
    n_pts = l + n_c
    # points sorted by (edge, u), a vertex first, crossings stable in their order above
    per_edge = np.zeros(l + 1, dtype=np.intp)
    for c in range(n_c):
        per_edge[c_kij[c, 0] + 1] += 1
    start = np.empty(l, dtype=np.intp)
    acc = 0
    for k in range(l):
        start[k] = acc + k  # the vertex's slot
        acc += per_edge[k + 1]
    pt_edge = np.empty(n_pts, dtype=np.intp)
    pt_u = np.empty(n_pts)
    pt_c = np.empty(n_pts, dtype=np.intp)  # crossing at the point, -1 for a vertex
    for p in range(n_pts):
        pt_c[p] = -1
    fill = np.empty(l, dtype=np.intp)
    for k in range(l):
        for p in range(start[k], start[k] + 1 + per_edge[k + 1]):
            pt_edge[p] = k
        pt_u[start[k]] = 0.0
        fill[k] = start[k] + 1
    for c in range(n_c):
        k = c_kij[c, 0]
        p = fill[k]
        fill[k] += 1
        while p > start[k] + 1 and pt_u[p - 1] > c_u[c]:  # stable insertion by u
            pt_u[p] = pt_u[p - 1]
            pt_c[p] = pt_c[p - 1]
            p -= 1
        pt_u[p] = c_u[c]
        pt_c[p] = c
    q_x = np.empty(n_pts)
    q_y = np.empty(n_pts)
    for p in range(n_pts):
        k = pt_edge[p]
        if pt_c[p] < 0:
            q_x[p] = poly[k, 0]
            q_y[p] = poly[k, 1]
        else:
            q_x[p] = poly[k, 0] + pt_u[p] * seg_x[k]
            q_y[p] = poly[k, 1] + pt_u[p] * seg_y[k]
    owner = np.empty(n_pts, dtype=np.intp)
    if n_c == 0:
        px = 0.5 * (poly[0, 0] + poly[1 % l, 0])
        py = 0.5 * (poly[0, 1] + poly[1 % l, 1])
        best = 0
        best_d = np.inf
        for g in range(n):
            dd = (pts[g, 0] - px) * (pts[g, 0] - px) + (pts[g, 1] - py) * (pts[g, 1] - py)
            if dd < best_d:
                best_d = dd
                best = g
        for p in range(n_pts):
            owner[p] = best
    else:
        _outline_owners(poly, seg_x, seg_y, pts, c_kij, pt_edge, pt_u, pt_c, owner)
    for p in range(n_pts):
        nxt = p + 1 if p + 1 < n_pts else 0
        g = owner[p]
        ax = q_x[p] - pts[g, 0]
        ay = q_y[p] - pts[g, 1]
        bx = q_x[nxt] - pts[g, 0]
        by = q_y[nxt] - pts[g, 1]
        cr = ax * by - ay * bx
        area2[g] += cr
        mom_x[g] += (ax + bx) * cr
        mom_y[g] += (ay + by) * cr
    # (loops, not array expressions: they compile much faster)
    mass = np.empty(n)
    moment = np.empty((n, 2))
    for g in range(n):
        mass[g] = 0.5 * area2[g]
        moment[g, 0] = mom_x[g] / 6.0
        moment[g, 1] = mom_y[g] / 6.0
    shared = np.empty(ne, dtype=np.bool_)
    for e in range(ne):
        shared[e] = length_e[e] > min_edge_len_m
    return mass, moment, shared


def _outline_owners(
    poly: FloatArray, seg_x: FloatArray, seg_y: FloatArray, pts: FloatArray, c_kij: IntArray,
    pt_edge: IntArray, pt_u: FloatArray, pt_c: IntArray, owner: IntArray,
) -> None:
    """`moments._outline_owners` into owner (S,): candidates are the generators of the crossing
    groups before and after each piece (coincident crossings, cyclically, are one group), the
    owner the nearest to the piece's midpoint, near-ties by the interpolated offsets."""
    l = poly.shape[0]
    n_pts = pt_edge.shape[0]
    n_c = n_pts - l
    c_sorted = np.empty(n_c, dtype=np.intp)
    m = 0
    for p in range(n_pts):
        if pt_c[p] >= 0:
            c_sorted[m] = pt_c[p]
            m += 1
    # groups: a new one where the outline position jumps by more than the tolerance
    gpos = np.empty(n_c)
    m = 0
    for p in range(n_pts):
        if pt_c[p] >= 0:
            gpos[m] = pt_edge[p] + pt_u[p]
            m += 1
    new = np.empty(n_c, dtype=np.bool_)
    n_g = 0
    for m in range(n_c):
        prev = gpos[m - 1] if m > 0 else gpos[n_c - 1] - l
        new[m] = gpos[m] - prev > _GROUP_TOL_U
        if new[m]:
            n_g += 1
    if n_g == 0:
        new[0] = True
        n_g = 1
    gid = np.empty(n_c, dtype=np.intp)
    run = -1
    for m in range(n_c):
        if new[m]:
            run += 1
        gid[m] = run if run >= 0 else n_g - 1  # leading members join the last group
    counts = np.zeros(n_g, dtype=np.intp)
    for m in range(n_c):
        counts[gid[m]] += 1
    width = 0
    for g in range(n_g):
        width = max(width, counts[g])
    # members of each group in outline order (the last group's leading members first, as
    # numpy's stable argsort by group puts them), padded with the group's first member
    members = np.empty((n_g, width), dtype=np.intp)
    filled = np.zeros(n_g, dtype=np.intp)
    for m in range(n_c):
        g = gid[m]
        members[g, filled[g]] = c_sorted[m]
        filled[g] += 1
    for g in range(n_g):
        for r in range(filled[g], width):
            members[g, r] = members[g, 0]
    kk = 4 * width
    cand = np.empty(kk, dtype=np.intp)
    dist2 = np.empty(kk)
    c_pos = -1
    for p in range(n_pts):
        if pt_c[p] >= 0:
            c_pos += 1
        prev_g = gid[c_pos if c_pos >= 0 else n_c - 1]
        next_g = gid[c_pos + 1 if c_pos + 1 < n_c else 0]
        for r in range(width):
            cand[r] = c_kij[members[prev_g, r], 1]
            cand[width + r] = c_kij[members[prev_g, r], 2]
            cand[2 * width + r] = c_kij[members[next_g, r], 1]
            cand[3 * width + r] = c_kij[members[next_g, r], 2]
        for r in range(1, kk):  # insertion sort (K is 4 unless crossings coincide)
            g = cand[r]
            t = r
            while t > 0 and cand[t - 1] > g:
                cand[t] = cand[t - 1]
                t -= 1
            cand[t] = g
        nxt = p + 1 if p + 1 < n_pts else 0
        k = pt_edge[p]
        u_m = 0.5 * (pt_u[p] + (pt_u[nxt] if pt_edge[nxt] == k else 1.0))
        sx = seg_x[k]
        sy = seg_y[k]
        probe_x = poly[k, 0] + u_m * sx
        probe_y = poly[k, 1] + u_m * sy
        best = 0
        for r in range(kk):
            g = cand[r]
            ex = pts[g, 0] - probe_x
            ey = pts[g, 1] - probe_y
            dist2[r] = ex * ex + ey * ey
            if dist2[r] < dist2[best]:
                best = r
        win = cand[best]
        d_min = dist2[best]
        d_other = np.inf
        for r in range(kk):
            if cand[r] != win and dist2[r] < d_other:
                d_other = dist2[r]
        scale = np.sqrt(sx * sx + sy * sy) + 2.0 * np.sqrt(d_other)
        scale2 = scale * scale
        if d_other - d_min <= 1e-9 * scale2:  # a piece along a bisector: offsets decide
            w = k + 1 if k + 1 < l else 0
            win = _owner_by_offsets(poly[k, 0], poly[k, 1], poly[w, 0], poly[w, 1], u_m, pts,
                                    cand)
        owner[p] = win


def _owner_by_offsets(
    r0x: float, r0y: float, r1x: float, r1y: float, u_m: float, pts: FloatArray,
    cand: IntArray,
) -> int:
    """`moments._owners_by_offsets` for one piece: the candidate that beats every other by the
    offset interpolated at u_m and the tie rule, or failing that the one that beats most."""
    kk = cand.shape[0]
    best_count = -1
    best = 0
    for p in range(kk):
        a = cand[p]
        xa = pts[a, 0]
        ya = pts[a, 1]
        count = 0
        for r in range(kk):
            b = cand[r]
            if a == b:
                count += 1
                continue
            xb = pts[b, 0]
            yb = pts[b, 1]
            dx = xb - xa
            dy = yb - ya
            hx = 0.5 * (xa + xb)
            hy = 0.5 * (ya + yb)
            off0 = (r0x - hx) * dx + (r0y - hy) * dy
            off1 = (r1x - hx) * dx + (r1y - hy) * dy
            off_m = (1.0 - u_m) * off0 + u_m * off1
            if not (off_m > 0.0 or (off_m == 0.0 and b < a)):
                count += 1
        if count == kk:
            return a
        if count > best_count:
            best_count = count
            best = p
    return cand[best]


#: relative error bounds of the floating-point orientation and incircle determinants
#: (Shewchuk's ccwerrboundA and iccerrboundA, rounded up): a determinant smaller than this
#: times its permanent has no certain sign
_ORIENT_BOUND = 4e-16
_INCIRCLE_BOUND = 1.2e-15


def _ccw(pts: FloatArray, a: int, b: int, c: int) -> bool:
    """Triangle (a, b, c) turns counter-clockwise, beyond rounding."""
    acx = pts[a, 0] - pts[c, 0]
    bcx = pts[b, 0] - pts[c, 0]
    acy = pts[a, 1] - pts[c, 1]
    bcy = pts[b, 1] - pts[c, 1]
    left = acx * bcy
    right = acy * bcx
    return left - right > _ORIENT_BOUND * (abs(left) + abs(right))


def _straight(pts: FloatArray, a: int, b: int, c: int, dot: float) -> bool:
    """a, b, c lie on one line exactly (their orientation determinant is zero in floating
    point, as on a row of generators with one coordinate in common), b between a and c."""
    acx = pts[a, 0] - pts[c, 0]
    bcx = pts[b, 0] - pts[c, 0]
    acy = pts[a, 1] - pts[c, 1]
    bcy = pts[b, 1] - pts[c, 1]
    return acx * bcy - acy * bcx == 0.0 and dot > 0.0


def _in_circle(pts: FloatArray, a: int, b: int, c: int, d: int) -> bool:
    """d lies inside the circumcircle of the counter-clockwise triangle (a, b, c), beyond
    rounding."""
    adx = pts[a, 0] - pts[d, 0]
    ady = pts[a, 1] - pts[d, 1]
    bdx = pts[b, 0] - pts[d, 0]
    bdy = pts[b, 1] - pts[d, 1]
    cdx = pts[c, 0] - pts[d, 0]
    cdy = pts[c, 1] - pts[d, 1]
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    det = (alift * (bdx * cdy - cdx * bdy) + blift * (cdx * ady - adx * cdy)
           + clift * (adx * bdy - bdx * ady))
    perm = (alift * (abs(bdx * cdy) + abs(cdx * bdy)) + blift * (abs(cdx * ady) + abs(adx * cdy))
            + clift * (abs(adx * bdy) + abs(bdx * ady)))
    return det > _INCIRCLE_BOUND * perm


def _drop_triangle(simp: NDArray[np.intc], nb: NDArray[np.intc], ntri: int, t: int,
                   he_t: IntArray) -> int:
    """Remove triangle t (no neighbour refers to it any more) by moving the last one into
    its slot; ``he_t`` (hull edge -> triangle) follows the move. Returns the new count."""
    last = ntri - 1
    if t != last:
        for r in range(3):
            simp[t, r] = simp[last, r]
            nb[t, r] = nb[last, r]
        for r in range(3):
            u = nb[t, r]
            if u >= 0:
                for q in range(3):
                    if nb[u, q] == last:
                        nb[u, q] = t
            else:
                he_t[simp[t, (r + 1) % 3]] = t
    return last


def _repair_py(pts: FloatArray, simp: NDArray[np.intc], nb: NDArray[np.intc],
               ntri: int) -> tuple[int, int]:
    """Make the triangulation (simp, nb)[:ntri] of an earlier position of the generators pts
    (N, 2) a Delaunay triangulation of pts, in place: (edge flips it took, triangles now), or
    (-1, 0) when it cannot (then simp and nb are garbage and Qhull must triangulate afresh).
    simp and nb have room for 2 N triangles (a triangulation of N points has fewer).

    simp: counter-clockwise triangles; nb[t, k]: the triangle across the side opposite
    simp[t, k] (-1: on the hull), as Qhull gives them. First the hull follows the points: a
    hull triangle whose apex has crossed its hull edge is dropped (the apex joins the hull),
    and a hull vertex that has fallen inside the line of its neighbours gets the triangle
    that closes the gap (it leaves the hull). The triangulation is then still valid if every
    triangle is counter-clockwise and its boundary a convex polygon turning once, each
    beyond rounding (a boundary vertex exactly on the line of its neighbours, between them,
    counts as convex: Qhull keeps it on the hull too). Then it covers the convex hull exactly
    once: a map of a disk whose triangles all keep their orientation and whose boundary winds
    once around each inside point covers that point once. Lawson's flips then turn any
    triangulation of the points into a Delaunay one: an edge whose far vertex lies inside
    the circumcircle of the near triangle is replaced by the other diagonal of the (then
    convex) quadrilateral, and the four edges around it are checked again. A near-cocircular
    quadrilateral (sign of the incircle test within rounding) keeps its diagonal: both are
    Delaunay there, the Voronoi edge between them has no length.
    """
    n = pts.shape[0]
    cap = simp.shape[0]
    # the hull: next_v[a] = b for each boundary side a -> b (its triangle he_t[a] on the
    # left, the side opposite simp[he_t[a], he_k[a]]); -1 off the hull
    next_v = np.full(n, -1, dtype=np.intp)
    prev_v = np.full(n, -1, dtype=np.intp)
    he_t = np.full(n, -1, dtype=np.intp)
    n_hull = 0
    for t in range(ntri):
        for k in range(3):
            if nb[t, k] < 0:
                a = simp[t, (k + 1) % 3]
                b = simp[t, (k + 2) % 3]
                if next_v[a] >= 0 or prev_v[b] >= 0:
                    return -1, 0
                next_v[a] = b
                prev_v[b] = a
                he_t[a] = t
                n_hull += 1
    start = -1
    for v in range(n):
        if next_v[v] >= 0:
            start = v
            break
    if start < 0:
        return -1, 0
    # the hull follows the points (each fix is local; a bounded number of passes)
    for _ in range(n):
        changed = False
        a = start
        for _ in range(n_hull):
            b = next_v[a]
            t = he_t[a]
            k = 0
            while k < 3 and not (nb[t, k] < 0 and simp[t, (k + 1) % 3] == a):
                k += 1
            if k == 3:
                return -1, 0
            d = simp[t, k]
            if next_v[d] < 0 and _ccw(pts, a, d, b):
                # d crossed the hull edge a -> b: drop t, the hull runs a -> d -> b
                x_da = nb[t, (k + 2) % 3]
                y_bd = nb[t, (k + 1) % 3]
                if x_da < 0 or y_bd < 0:
                    return -1, 0
                for q in range(3):
                    if nb[x_da, q] == t:
                        nb[x_da, q] = -1
                    if nb[y_bd, q] == t:
                        nb[y_bd, q] = -1
                next_v[a] = d
                prev_v[d] = a
                next_v[d] = b
                prev_v[b] = d
                he_t[a] = x_da
                he_t[d] = y_bd
                ntri = _drop_triangle(simp, nb, ntri, t, he_t)
                n_hull += 1
                changed = True
                break
            c = next_v[b]
            if _ccw(pts, a, c, b):
                # b fell inside the line a -> c: the triangle (a, c, b) closes the gap
                if ntri == cap or n_hull <= 3:
                    return -1, 0
                t_bc = he_t[b]
                u = ntri
                ntri += 1
                simp[u, 0] = a
                simp[u, 1] = c
                simp[u, 2] = b
                nb[u, 0] = t_bc
                nb[u, 1] = t
                nb[u, 2] = -1
                for q in range(3):
                    if nb[t, q] < 0 and simp[t, (q + 1) % 3] == a:
                        nb[t, q] = u
                    if nb[t_bc, q] < 0 and simp[t_bc, (q + 1) % 3] == b:
                        nb[t_bc, q] = u
                next_v[a] = c
                prev_v[c] = a
                next_v[b] = -1
                prev_v[b] = -1
                he_t[a] = u
                he_t[b] = -1
                if start == b:
                    start = a
                n_hull -= 1
                changed = True
                break
            a = b
        if not changed:
            break
    for t in range(ntri):
        if not _ccw(pts, simp[t, 0], simp[t, 1], simp[t, 2]):
            return -1, 0
    turning = 0.0
    a = start
    b = next_v[a]
    for _ in range(n_hull):
        c = next_v[b]
        if c < 0:
            return -1, 0
        ux = pts[b, 0] - pts[a, 0]
        uy = pts[b, 1] - pts[a, 1]
        vx = pts[c, 0] - pts[b, 0]
        vy = pts[c, 1] - pts[b, 1]
        if not _ccw(pts, a, b, c) and not _straight(pts, a, b, c, ux * vx + uy * vy):
            return -1, 0
        turning += np.arctan2(ux * vy - uy * vx, ux * vx + uy * vy)
        a = b
        b = c
    if a != start or turning > 3.0 * np.pi:  # not one cycle, or wound more than once
        return -1, 0
    # Lawson's flips; stack of (triangle, side) to check
    max_flips = 4 * ntri + 16
    cap_st = 3 * ntri + 4 * max_flips
    st_t = np.empty(cap_st, dtype=np.intp)
    st_k = np.empty(cap_st, dtype=np.intp)
    top = 0
    for t in range(ntri):
        for k in range(3):
            if nb[t, k] > t:
                st_t[top] = t
                st_k[top] = k
                top += 1
    flips = 0
    while top > 0:
        top -= 1
        t = st_t[top]
        k = st_k[top]
        u = nb[t, k]
        if u < 0:
            continue
        c = simp[t, k]
        a = simp[t, (k + 1) % 3]
        b = simp[t, (k + 2) % 3]
        m = 0
        while m < 3 and nb[u, m] != t:
            m += 1
        if m == 3:
            return -1, 0
        d = simp[u, m]
        if not _in_circle(pts, c, a, b, d):
            continue
        if flips == max_flips or not (_ccw(pts, c, a, d) and _ccw(pts, d, b, c)):
            return -1, 0
        x_bc = nb[t, (k + 1) % 3]
        x_ca = nb[t, (k + 2) % 3]
        y_ad = nb[u, (m + 1) % 3]
        y_db = nb[u, (m + 2) % 3]
        # t = (c, a, d), u = (d, b, c)
        simp[t, 0] = c
        simp[t, 1] = a
        simp[t, 2] = d
        nb[t, 0] = y_ad
        nb[t, 1] = u
        nb[t, 2] = x_ca
        simp[u, 0] = d
        simp[u, 1] = b
        simp[u, 2] = c
        nb[u, 0] = x_bc
        nb[u, 1] = t
        nb[u, 2] = y_db
        if y_ad >= 0:
            for r in range(3):
                if nb[y_ad, r] == u:
                    nb[y_ad, r] = t
        if x_bc >= 0:
            for r in range(3):
                if nb[x_bc, r] == t:
                    nb[x_bc, r] = u
        flips += 1
        st_t[top] = t
        st_k[top] = 0
        st_t[top + 1] = t
        st_k[top + 1] = 2
        st_t[top + 2] = u
        st_k[top + 2] = 0
        st_t[top + 3] = u
        st_k[top + 3] = 2
        top += 4
    return flips, ntri

pairs_kernel = njit_cached(_pairs_py)
edges_kernel = njit_cached(_edges_py)
_owner_by_offsets = njit_cached(_owner_by_offsets)
_outline_owners = njit_cached(_outline_owners)
moments_kernel = njit_cached(_moments_py)
_ccw = njit_cached(_ccw)
_straight = njit_cached(_straight)
_in_circle = njit_cached(_in_circle)
_drop_triangle = njit_cached(_drop_triangle)
repair_kernel = njit_cached(_repair_py)
