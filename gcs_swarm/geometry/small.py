"""Cell masses and first moments for a small swarm, all pairs at once (phi = 1).

Same boundary integration as `moments`, written on dense (N, N, ...) arrays so that a swarm of
a dozen vehicles costs a few dozen numpy calls and no Delaunay triangulation:

- the Voronoi edge of (i, j) is the part of their bisector q = m_ij + s t_ij
  (t_ij = perp(p_j - p_i), unnormalised) that satisfies every constraint k (closer to i than
  to k); its in-region parts come from the sorted crossings with the region outline;
- the part of region edge k that belongs to cell i is the interval of u in [0, 1] where
  R_k + u (R_k+1 - R_k) is closer to i than to every j (one interval: a line meets a convex
  Voronoi cell once).

Speed (n ~ 10: ~50 numpy calls, ~25 us on an idle core): the constraint products a, b come
from one batched matmul laid out [k, i, j]; the offsets n_ij . (R - m_ij) and t_ij . (R - m_ij)
of all outline vertices from all bisectors from one (4 l, 2) @ (2, N N) product (the outline
matrix is per region, `SmallRegion`, cached on the region and shared by translated copies),
laid out [vertex slot, pair] so that every reduction runs over a leading axis (several times
faster in numpy than over a short trailing one). The offsets are taken relative to the
midpoint m_ij, so near-coincident generators keep their relative precision. Unused interval
ends are a large finite number (not inf) so that empty intervals add exact zeros without masks.

Exact for any input with distinct generators, including two vehicles and collinear ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_BIG = 1e200  # "no bound"; finite so that 0 * (hi + lo) stays 0 (and _BIG * |p_j - p_i|^2 too)
_PERP = np.array([1.0, -1.0])  # (y, x) * _PERP = (y, -x): cross(v, w) = v . perp(w)
_TRIU: dict[int, NDArray[np.bool_]] = {}
_EYE: dict[int, FloatArray] = {}
_DIAG_INF: dict[int, FloatArray] = {}


class SmallRegion:
    """Per-outline constants of the small path (depend only on the {B} outline, so a
    translated region shares them). poly_b: (l, 2) counter-clockwise outline, metres."""

    def __init__(self, poly_b: FloatArray) -> None:
        l = len(poly_b)
        nxt = np.roll(np.arange(l), -1)
        r0, r1 = poly_b, poly_b[nxt]
        self.l = l
        self.half = l // 2
        self.poly_b = poly_b
        self.seg = r1 - r0  # (l, 2)
        # d @ offsets = (n_ij . R_k, t_ij . R_k) for d = p_j - p_i (t = perp(d), unnormalised)
        self.offsets = np.concatenate([r0.T, np.stack([r0[:, 1], -r0[:, 0]])], axis=1)
        # ... taken at R_k and R_k+1 from the same products, so that a vertex's side of a
        # bisector is one number for both of its edges (crossings pair up)
        cols = np.concatenate([np.arange(l), nxt, l + np.arange(l), l + nxt])
        self.offsets_t = np.ascontiguousarray(self.offsets[:, cols].T)  # (4 l, 2)
        # cross(R_k - p, seg_k) = cross(R_k, seg_k) - p @ seg_perp
        self.cross_r_seg = r0[:, 0] * self.seg[:, 1] - r0[:, 1] * self.seg[:, 0]
        self.seg_perp = np.stack([self.seg[:, 1], -self.seg[:, 0]])  # (2, l)


def upper_mask(n: int) -> NDArray[np.bool_]:
    """(n, n) bool, True strictly above the diagonal (cached per n)."""
    mask = _TRIU.get(n)
    if mask is None:
        mask = _TRIU[n] = np.triu(np.ones((n, n), dtype=bool), k=1)
    return mask


def _eye(n: int) -> FloatArray:
    eye = _EYE.get(n)
    if eye is None:
        eye = _EYE[n] = np.eye(n)
    return eye


def _diag_inf(n: int) -> FloatArray:
    diag = _DIAG_INF.get(n)
    if diag is None:
        diag = _DIAG_INF[n] = np.diag(np.full(n, np.inf))
    return diag


def small_cell_moments(
    reg: SmallRegion, pts_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Return (mass (N,) m^2, first moment about each generator (N, 2) m^3, Voronoi edge length
    inside the region (N, N) m, smallest squared generator separation m^2) for generators
    pts_b (N, 2). The first three are valid only if the generators are distinct (separation
    > 0); the caller spreads ties apart and calls again otherwise."""
    n = len(pts_b)
    l = reg.l
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d = pts_b[None, :, :] - pts_b[:, None, :]  # d[i, j] = p_j - p_i
        dx, dy = d[:, :, 0], d[:, :, 1]
        nn = dx * dx + dy * dy
        min_sep2 = float((nn + _diag_inf(n)).min())
        # Voronoi edge extent: s a_ijk <= b_ijk for every k, as [k, i, j] arrays from one
        # batched product (a = cross(p_i - p_k, p_j - p_k), 2 b = (p_i - p_k) . (p_j - p_k));
        # reductions run over the first axis (fast in numpy)
        d_perp = d[:, :, ::-1] * _PERP
        ab = d @ np.concatenate([d.transpose(0, 2, 1), d_perp.transpose(0, 2, 1)], axis=2)
        a = ab[:, :, n:] + 0.0  # + 0.0 turns -0.0 into +0.0, so b / a = -inf if a == 0 > b
        ratio = ab[:, :, :n] / a  # 2 b / a; nan for k = i, j (a = b = 0): fmin / fmax skip it
        # a == 0 (k on the line i j) blocks if b < 0 (k between i and j): ratio is then -inf
        s_hi = 0.5 * np.fmin.reduce(np.where(a >= 0.0, ratio, _BIG), axis=0, initial=_BIG)
        s_lo = 0.5 * np.fmax.reduce(np.where(a < 0.0, ratio, -_BIG), axis=0, initial=-_BIG)
        # offsets of the outline vertices from each bisector: n_ij . (R - m_ij), t_ij . (R - m_ij)
        sx = pts_b[None, :, 0] + pts_b[:, None, 0]  # 2 m_ij
        sy = pts_b[None, :, 1] + pts_b[:, None, 1]
        # rows: vertex slots, columns: pairs p = i n + j (contiguous rows, fast first-axis
        # reductions)
        prod = reg.offsets_t @ d.reshape(n * n, 2).T  # (4 l, N N)
        off_n = prod[: 2 * l] - (0.5 * (dx * sx + dy * sy)).reshape(-1)  # [R_k; R_k+1]
        off_t = prod[2 * l :] - (0.5 * (dx * sy - dy * sx)).reshape(-1)
        d0, d1 = off_n[:l], off_n[l:]
        e0, e1 = off_t[:l], off_t[l:]
        side = off_n >= 0.0
        crosses = side[:l] != side[l:]
        den = d0 - d1
        u = d0 / den
        s = e0 + u * (e1 - e0)  # = s nn along the unnormalised tangent
        s_sorted = np.sort(np.where(crosses, s, _BIG), axis=0)
        nn_s = nn + _eye(n)
        lo = np.maximum(s_sorted[0 : 2 * reg.half : 2], np.minimum(s_lo * nn_s, _BIG).reshape(-1))
        hi = np.minimum(s_sorted[1 : 2 * reg.half : 2],
                        np.maximum(s_hi * nn_s, -_BIG).reshape(-1))
        diff = np.maximum(hi - lo, 0.0)
        length = np.add.reduce(diff, axis=0).reshape(n, n) / nn_s
        quad = np.add.reduce(diff * (hi + lo), axis=0).reshape(n, n) / (nn_s * nn_s)
        length = 0.5 * (length + length.T)  # the same segment seen from i and from j
        wl = (0.5 * nn) * length
        wq = (0.5 * nn) * quad
        area2 = wl.sum(axis=1)
        # sum_j wl_ij n_ij + wq_ij t_ij with n_ij = d[i, j], t_ij = perp(d[i, j])
        mom = (wl[:, :, None] * d).sum(axis=1)
        mq = (wq[:, :, None] * d).sum(axis=1)
        mom[:, 0] -= mq[:, 1]
        mom[:, 1] += mq[:, 0]
        # region outline pieces: u in [u_lo, u_hi] on edge k is closer to i than to all j
        # (n_ij . seg_k = -den_ij; den == 0: edge parallel to the bisector, j closer if
        # d0 > 0). Pair (i, j) is read at [k, j, i] (d0, den change sign, u does not) so that
        # the reductions over j run over a leading axis. Results are (l, N).
        den3, u3 = den.reshape(l, n, n), u.reshape(l, n, n)
        u_hi = np.minimum(np.minimum.reduce(np.where(den3 > 0.0, u3, 1.0), axis=1), 1.0)
        u_lo = np.maximum(np.maximum.reduce(np.where(den3 < 0.0, u3, 0.0), axis=1), 0.0)
        blocked = np.logical_or.reduce((den3 == 0.0) & (d0.reshape(l, n, n) < 0.0), axis=1)
    du = np.where(blocked, 0.0, np.maximum(u_hi - u_lo, 0.0))  # (l, N)
    cr = du * (reg.cross_r_seg[:, None] - reg.seg_perp.T @ pts_b.T)
    cr_sum = cr.sum(axis=0)
    area2 += cr_sum
    us = np.where(du > 0.0, u_lo + u_hi, 0.0)
    mom += 2.0 * (cr.T @ reg.poly_b - cr_sum[:, None] * pts_b) + (cr * us).T @ reg.seg
    mass: FloatArray = 0.5 * area2
    moment: FloatArray = mom / 6.0
    return mass, moment, length * np.sqrt(nn), min_sep2
