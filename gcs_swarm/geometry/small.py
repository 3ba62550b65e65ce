"""Cell masses and first moments for a small swarm, all pairs at once (phi = 1).

Same boundary integration as `moments`, written on dense arrays so that a swarm of a dozen
vehicles costs a few dozen numpy calls and no Delaunay triangulation:

- the Voronoi edge of (i, j) is the part of their bisector q = m_ij + s t_ij
  (t_ij = rot90(p_j - p_i), unnormalised) that satisfies every constraint k (closer to i than
  to k); its in-region length is a signed sum over the bisector's crossings with the region
  outline (+1 where it enters, -1 where it leaves, each clipped to the edge's extent), so
  non-convex regions need no sorting;
- the part of region edge e that belongs to cell i is the interval of u in [0, 1] where
  R_e + u (R_e+1 - R_e) is closer to i than to every j (one interval: a line meets a convex
  Voronoi cell once).

Both kinds of interval are "x den <= num for every constraint", so they are cut by one pair of
reductions over one stacked array. Speed: at n ~ 10 the cost is numpy's per-call overhead
(about 1 us a call, several times more for broadcast or strided operands), so the kernel is
~60 calls on contiguous arrays, and reductions run over the leading axis (several times faster
than over a trailing one). Products come from two matmuls:

- [blk, k, i, j]: 2 b = (p_i - p_k) . (p_j - p_k) and a = cross(p_i - p_k, p_j - p_k), the
  Voronoi constraint 2 s a <= 2 b of pair (i, j) by generator k (exact zeros for k = i, j);
- [v, b, c]: (R_v - m_bc) . d_bc and (R_v - m_bc) . t_bc, the offsets of outline vertex v from
  the bisector of (b, c) (from the differences d and midpoints m, so that near-coincident
  generators keep their relative precision). Vertices R_v and R_v+1 are both rows, so a
  vertex's side of a bisector is one number for both of its edges (crossings pair up); the
  outline-edge constraints read the pair (i, j) at [j, e, i], moved to a leading j axis.

Ties: a point exactly on the bisector of (i, j) belongs to the lower index (a subnormal shift
of the offsets), so a bisector that runs along an outline edge is counted once. Unused interval
ends are a large finite number (not inf) so that empty intervals add exact zeros without
masks. Exact for any input with distinct generators, including two vehicles and collinear ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_BIG = 1e200  # "no bound"; finite so that 0 * (hi + lo) stays 0
_TRIU: dict[int, tuple[NDArray[np.intp], NDArray[np.intp]]] = {}
_PER_N: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
_TINY = 5e-324  # smallest subnormal: moves exact zeros off a bisector, changes nothing else


class SmallRegion:
    """Per-outline constants of the small path (depend only on the {B} outline, so a
    translated region shares them). poly_b: (l, 2) counter-clockwise outline, metres."""

    def __init__(self, poly_b: FloatArray) -> None:
        l = len(poly_b)
        r0 = np.array(poly_b, dtype=np.float64, order="C")  # own writable copy (see `jit`)
        r1 = np.roll(r0, -1, axis=0)
        seg = r1 - r0
        self.l = l
        self.poly_b = r0
        # rows of the vertex-offset product: [R_v; R_v+1] . d - m . d, then . t - m . t, against
        # the columns (dx, dy, -dy, dx, 2 m . d, 2 m . t) of every pair
        r01 = np.concatenate([r0, r1])
        rows = np.zeros((4 * l, 6))
        rows[: 2 * l, 0:2] = r01
        rows[: 2 * l, 4] = -0.5
        rows[2 * l :, 2:4] = r01
        rows[2 * l :, 5] = -0.5
        self.rows = rows
        # cross(R_e - p, seg_e) = cross(R_e, seg_e) - p . perp(seg_e)
        self.cross_r_seg = (r0[:, 0] * seg[:, 1] - r0[:, 1] * seg[:, 0])[:, None]  # (l, 1)
        self.seg_perp = np.ascontiguousarray(np.column_stack([seg[:, 1], -seg[:, 0]]))  # (l, 2)
        self.r2_seg = np.concatenate([2.0 * r0, seg])  # (2 l, 2)
        self._caps: dict[int, tuple[FloatArray, FloatArray]] = {}

    def caps(self, n: int) -> tuple[FloatArray, FloatArray]:
        """(lower, upper) caps of the stacked intervals (n + l, 1): +-_BIG for the Voronoi
        rows, [0, 1] for the outline rows."""
        caps = self._caps.get(n)
        if caps is None:
            lo = np.concatenate([np.full(n, -_BIG), np.zeros(self.l)])[:, None]
            hi = np.concatenate([np.full(n, _BIG), np.ones(self.l)])[:, None]
            caps = self._caps[n] = (lo, hi)
        return caps


def upper_pairs(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(flat indices i n + j (K,), pairs (K, 2)) of the K = n (n - 1) / 2 pairs i < j of an
    (n, n) array (cached per n)."""
    got = _TRIU.get(n)
    if got is None:
        i, j = np.triu_indices(n, k=1)
        got = _TRIU[n] = (i * n + j, np.column_stack([i, j]))
    return got


def _per_n(n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(eye, inf on the diagonal, tie shift) for n generators (cached per n)."""
    got = _PER_N.get(n)
    if got is None:
        idx = np.arange(n)
        shift = _TINY * np.sign(idx[:, None] - idx[None, :]).astype(np.float64)
        got = _PER_N[n] = (np.eye(n), np.diag(np.full(n, np.inf)), shift)
    return got


def small_cell_moments(
    reg: SmallRegion, pts_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Return (mass (N,) m^2, first moment about each generator (N, 2) m^3, Voronoi edge length
    inside the region (N, N) m, smallest squared generator separation m^2) for generators
    pts_b (N, 2). The first three are valid only if the generators are distinct (separation
    > 0); the caller spreads ties apart and calls again otherwise."""
    n = len(pts_b)
    l = reg.l
    eye, diag_inf, tie_shift = _per_n(n)
    cap_lo, cap_hi = reg.caps(n)
    px, py = pts_b.T.copy()
    s = np.empty((6, n, n))  # per pair (b, c): dx, dy, -dy, dx, 2 m . d, 2 m . t
    dx = np.subtract(px[None, :], px[:, None], out=s[0])  # d[b, c] = p_c - p_b
    dy = np.subtract(py[None, :], py[:, None], out=s[1])
    np.negative(dy, out=s[2])
    s[3] = dx
    sx = px[None, :] + px[:, None]  # 2 m
    sy = py[None, :] + py[:, None]
    np.add(sx * dx, sy * dy, out=s[4])
    np.subtract(sy * dx, sx * dy, out=s[5])  # t = rot90(d) = (-dy, dx)
    nn = dx * dx + dy * dy
    min_sep2 = float((nn + diag_inf).min())
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # Voronoi constraints [k, i, j]: 2 b = (p_i - p_k) . (p_j - p_k), a = cross(...)
        # rows [b, blk, c] = (dx, dy) and (-dy, dx) of pair (b, c), contiguous (a strided matmul
        # is several times slower); the same array sums the bisector moments below
        d_rows = np.ascontiguousarray(s[:4].reshape(2, 2, n, n).transpose(2, 0, 3, 1))
        d_cols = np.ascontiguousarray(s[:2].transpose(1, 0, 2))  # [k, (dx, dy), j]
        ext = np.matmul(d_rows.transpose(1, 0, 2, 3), d_cols)
        den_e = ext[1]
        den_e += 0.0  # -0.0 -> +0.0, so num / den = -inf if den == 0 > num (blocks)
        ratio_e = ext[0] / den_e  # nan for k = i, j (0 / 0): fmin / fmax skip it
        # vertex offsets [v, b, c] from the bisector of (b, c) along n = d_bc and t = rot90(d_bc)
        off = (reg.rows @ s.reshape(6, n * n)).reshape(4 * l, n, n)
        off_n, off_t = off[: 2 * l], off[2 * l :]
        # a point exactly on the bisector of (b, c) belongs to the lower index (b < c: offset
        # - tiny, b > c: + tiny; antisymmetric like the offsets), so that a bisector along an
        # outline edge is counted once: as that edge of the lower index's cell
        off_n += tie_shift
        side = off_n >= 0.0
        g0 = off_n[:l]
        den_v = g0 - off_n[l:]
        den_v += 0.0
        u = g0 / den_v
        # stacked "x den <= num" constraints, reduced over the leading axis:
        # [k, i, j] Voronoi edge extent (x = 2 s) and [j, e, i] region edge e for owner i
        # (u (g0 - g1) <= g0 for g = off_n of the pair (j, i): R(u) not on j's side)
        ratio = np.concatenate([ratio_e, u.transpose(1, 0, 2)], axis=1)
        upper = np.concatenate([den_e, den_v.transpose(1, 0, 2)], axis=1) >= 0.0
        hi = np.fmin.reduce(np.where(upper, ratio, _BIG), axis=0, initial=_BIG)
        lo = np.fmax.reduce(np.where(upper, -_BIG, ratio), axis=0, initial=-_BIG)
        lo = np.maximum(lo, cap_lo)
        hi = np.maximum(np.minimum(hi, cap_hi), lo)  # finite, hi >= lo: empty -> width 0
        # in-region part of each Voronoi edge, in r = |d|^2 s: the line enters the region at
        # crossings with sign +1 and leaves at -1, so its length in [lo, hi] is
        # sum sign (hi - clip(r, lo, hi)) (no sorting); bounds clamped to the region's reach
        e0 = off_t[:l]
        r = e0 + u * (off_t[l:] - e0)  # nan / inf where there is no crossing (sign 0)
        sign = np.subtract(side[l:], side[:l], dtype=np.float64)
        half_nn = 0.5 * nn
        # every crossing lies between the tangent offsets of its edge's ends: none beyond reach
        reach = np.fmax.reduce(np.abs(off_t), axis=0)
        r_lo = np.maximum(lo[:n] * half_nn, -reach)
        r_hi = np.minimum(hi[:n] * half_nn, reach)
        c = np.fmin(np.fmax(r, r_lo), r_hi)
        ws = sign * (r_hi - c)
        len_r = np.add.reduce(ws, axis=0)  # (N, N): |d|^2 (length in s)
        quad_r = np.add.reduce(ws * (r_hi + c), axis=0)
        wq = quad_r / (nn + eye)
        edge_len = len_r / (np.sqrt(nn) + eye)
    # bisector pieces of cell i about p_i: sum_j 0.5 (len_r d_ij + quad_r / nn t_ij)
    area2 = np.add.reduce(len_r, axis=1)
    mom_vor = np.matmul(np.concatenate([len_r, wq], axis=1)[:, None, :],
                        d_rows.reshape(n, 2 * n, 2))[:, 0, :]
    # region outline pieces of cell i: u in [u_lo, u_hi] on edge e
    du = hi[n:] - lo[n:]  # (l, N)
    cr = du * (reg.cross_r_seg - reg.seg_perp @ pts_b.T)  # du cross(R_e - p_i, seg_e)
    cr_sum = np.add.reduce(cr, axis=0)
    z = np.concatenate([cr, cr * (hi[n:] + lo[n:])])  # (2 l, N)
    mom6 = z.T @ reg.r2_seg + 0.5 * mom_vor - (2.0 * cr_sum)[:, None] * pts_b
    mass: FloatArray = 0.25 * area2 + 0.5 * cr_sum
    moment: FloatArray = mom6 / 6.0
    return mass, moment, edge_len, min_sep2
