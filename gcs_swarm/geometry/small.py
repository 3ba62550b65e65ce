"""Cell masses and first moments for a small swarm, all pairs at once (phi = 1).

Same boundary integration as `moments`, written on dense (N, N, ...) arrays so that a swarm of
a dozen vehicles costs a few dozen numpy calls and no Delaunay triangulation:

- the Voronoi edge of (i, j) is the part of their bisector q = m_ij + s t_ij
  (t_ij = perp(p_j - p_i), unnormalised) that satisfies every constraint k (closer to i than
  to k); its in-region parts come from the sorted crossings with the region outline;
- the part of region edge k that belongs to cell i is the interval of u in [0, 1] where
  R_k + u (R_k+1 - R_k) is closer to i than to every j (one interval: a line meets a convex
  Voronoi cell once).

Exact for any input with distinct generators, including two vehicles and collinear ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def small_cell_moments(
    poly_b: FloatArray, nxt: NDArray[np.intp], pts_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Return (mass (N,) m^2, first moment about each generator (N, 2) m^3, Voronoi edge length
    inside the region (N, N) m) for distinct generators pts_b (N, 2) and the counter-clockwise
    region outline poly_b (l, 2); nxt[k] = (k + 1) % l."""
    x, y = pts_b[:, 0], pts_b[:, 1]
    dx = x[None, :] - x[:, None]  # dx[i, j] = x_j - x_i
    dy = y[None, :] - y[:, None]
    nn = dx * dx + dy * dy
    with np.errstate(divide="ignore", invalid="ignore"):
        # Voronoi edge extent: s a_ijk <= b_ijk for every k
        a = dx[:, :, None] * dy[:, None, :] - dy[:, :, None] * dx[:, None, :]
        b = 0.5 * (dx[None, :, :] * dx[:, None, :] + dy[None, :, :] * dy[:, None, :])
        ratio = b / a
        s_hi = np.where(a > 0.0, ratio, np.inf).min(axis=2)
        s_lo = np.where(a < 0.0, ratio, -np.inf).max(axis=2)
        # a == 0 (k on the line i j; also -0.0, hence no sign tricks): blocks if k is between
        s_hi[((a == 0.0) & (b < 0.0)).any(axis=2)] = -np.inf
        # crossings of each bisector with the outline
        nvec = np.stack([dx, dy], axis=2)
        tvec = np.stack([-dy, dx], axis=2)
        sq = x * x + y * y
        c = 0.5 * (sq[None, :] - sq[:, None])  # m_ij . n_ij
        seg = poly_b[nxt] - poly_b
        d0 = nvec @ poly_b.T - c[:, :, None]  # (N, N, l) signed offsets of the vertices
        d1 = d0[:, :, nxt]
        side = d0 >= 0.0
        crosses = side != side[:, :, nxt]
        u = d0 / (d0 - d1)
        mt = 0.5 * (  # m_ij . t_ij
            (x[None, :] + x[:, None]) * -dy + (y[None, :] + y[:, None]) * dx
        )
        s = (tvec @ poly_b.T - mt[:, :, None] + u * (tvec @ seg.T)) / nn[:, :, None]
        s_sorted = np.sort(np.where(crosses, s, np.inf), axis=2)
        half = len(poly_b) // 2
        lo = np.maximum(s_sorted[:, :, 0 : 2 * half : 2], s_lo[:, :, None])
        hi = np.minimum(s_sorted[:, :, 1 : 2 * half : 2], s_hi[:, :, None])
        inside = hi > lo
        lo = np.where(inside, lo, 0.0)
        hi = np.where(inside, hi, 0.0)
        length = (hi - lo).sum(axis=2)
        quad = (hi * hi - lo * lo).sum(axis=2)
        length = 0.5 * (length + length.T)  # the same segment seen from i and from j
        w = 0.5 * nn
        area2 = (w * length).sum(axis=1)
        mom_x = (w * (dx * length - dy * quad)).sum(axis=1)
        mom_y = (w * (dy * length + dx * quad)).sum(axis=1)
        # region outline pieces: u in [u_lo, u_hi] on edge k is closer to i than to all j
        alpha = nvec @ seg.T  # (N, N, l)
        beta = -d0
        ratio_u = beta / alpha
        u_hi = np.where(alpha > 0.0, ratio_u, 1.0).min(axis=1, initial=1.0)
        u_lo = np.where(alpha < 0.0, ratio_u, 0.0).max(axis=1, initial=0.0)
        u_hi[((alpha == 0.0) & (beta < 0.0)).any(axis=1)] = -1.0  # edge parallel, j closer
    du = np.maximum(u_hi - u_lo, 0.0)  # (N, l)
    rel = poly_b[None, :, :] - pts_b[:, None, :]  # (N, l, 2)
    cr = du * (rel[:, :, 0] * seg[:, 1] - rel[:, :, 1] * seg[:, 0])
    us = np.where(du > 0.0, u_lo + u_hi, 0.0)
    area2 = area2 + cr.sum(axis=1)
    mom_x = mom_x + (cr * (2.0 * rel[:, :, 0] + us * seg[:, 0])).sum(axis=1)
    mom_y = mom_y + (cr * (2.0 * rel[:, :, 1] + us * seg[:, 1])).sum(axis=1)
    mass: FloatArray = 0.5 * area2
    moment: FloatArray = np.column_stack([mom_x, mom_y]) / 6.0
    return mass, moment, length * np.sqrt(nn)
