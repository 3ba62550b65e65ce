"""The small-swarm kernel of `small` as scalar loops, compiled by numba (imported lazily by
`jit`; importing this module imports numba and may compile or load the kernel).

Same quantities and the same tie rule as `small.small_cell_moments` (which stays the
reference it is tested against), computed per unordered pair (a < b) from one antisymmetric
number per (outline vertex, pair): the offset h = (R_v - m_ab) . (p_b - p_a), shifted by the
smallest subnormal towards a so that a vertex exactly on the bisector belongs to the lower
index. The crossing test and the crossing position of the bisector, and the owner of every
piece of the outline, all read these numbers, so the pieces of every cell close up exactly.

Bisector of (a, b): q(s) = m + s t, t = rot90(p_b - p_a) (a on its left). Its Voronoi edge is
the s interval allowed by every other generator k (2 s cross(p_a - p_k, p_b - p_k) <=
(p_a - p_k) . (p_b - p_k)); its part inside the region is a signed sum over the line's
crossings with the outline (+1 entering, -1 leaving), each clipped to that interval, in
r = |d|^2 s. Outline edge e: R(u) = R_e + u seg_e belongs to i on the u interval where the
interpolated offset says "i's side" against every j.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gcs_swarm.geometry._nb_cache import njit_cached

_BIG = 1e200  # "no bound", finite
_TINY = 5e-324  # smallest subnormal: moves an exact zero off a bisector, changes nothing else


def _kernel_py(
    poly: NDArray[np.float64], pts: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """(mass (N,) m^2, first moment about each generator (N, 2) m^3, Voronoi edge length
    inside the region (N, N) m, smallest squared separation m^2). poly: (l, 2) CCW outline,
    pts: (N, 2) generators, both C-contiguous float64."""
    n = pts.shape[0]
    l = poly.shape[0]
    area2 = np.zeros(n)
    mom6 = np.zeros((n, 2))
    edge_len = np.zeros((n, n))
    h = np.empty((n, n, l))  # tie-shifted offsets, h[b, a] = -h[a, b]
    ot = np.empty(l)
    min_sep2 = np.inf
    for a in range(n):
        xa = pts[a, 0]
        ya = pts[a, 1]
        for b in range(a + 1, n):
            xb = pts[b, 0]
            yb = pts[b, 1]
            dx = xb - xa
            dy = yb - ya
            mx = 0.5 * (xa + xb)
            my = 0.5 * (ya + yb)
            nn = dx * dx + dy * dy
            if nn < min_sep2:
                min_sep2 = nn
            reach = 0.0
            for v in range(l):
                rx = poly[v, 0] - mx
                ry = poly[v, 1] - my
                hv = rx * dx + ry * dy - _TINY  # a < b: a point on the bisector is a's
                h[a, b, v] = hv
                h[b, a, v] = -hv
                t = ry * dx - rx * dy  # (R - m) . t, t = (-dy, dx)
                ot[v] = t
                if abs(t) > reach:
                    reach = abs(t)
            if nn == 0.0:
                continue  # coincident: the caller spreads them apart and calls again
            # Voronoi edge extent in x = 2 s from every other generator k
            xlo = -_BIG
            xhi = _BIG
            for k in range(n):
                if k in (a, b):
                    continue
                vx = xa - pts[k, 0]
                vy = ya - pts[k, 1]
                wx = xb - pts[k, 0]
                wy = yb - pts[k, 1]
                cr = vx * wy - vy * wx
                dt = vx * wx + vy * wy
                if cr > 0.0:
                    xhi = min(xhi, dt / cr)
                elif cr < 0.0:
                    xlo = max(xlo, dt / cr)
                elif dt < 0.0:  # k between a and b on their line: no edge
                    xhi = -_BIG
            r_lo = max(0.5 * nn * xlo, -reach)
            r_hi = min(0.5 * nn * xhi, reach)
            if r_hi <= r_lo:
                continue
            len_r = 0.0
            quad_r = 0.0
            for v in range(l):
                w = v + 1 if v + 1 < l else 0
                h0 = h[a, b, v]
                h1 = h[a, b, w]
                if (h0 > 0.0) != (h1 > 0.0):
                    u = h0 / (h0 - h1)
                    r = ot[v] + u * (ot[w] - ot[v])
                    c = min(max(r, r_lo), r_hi)
                    ws = (r_hi - c) if h1 > 0.0 else (c - r_hi)  # entering towards b: +1
                    len_r += ws
                    quad_r += ws * (r_hi + c)
            if len_r == 0.0:
                continue
            # pieces m + s t, s = r / nn: a traverses them along +t, b along -t; about its
            # own generator each gets cross = 0.5 len_r, moment 0.5 (len_r (+-d) + quad_r/nn t)
            wq = quad_r / nn
            area2[a] += 0.5 * len_r
            area2[b] += 0.5 * len_r
            mom6[a, 0] += 0.5 * (len_r * dx - wq * dy)
            mom6[a, 1] += 0.5 * (len_r * dy + wq * dx)
            mom6[b, 0] += 0.5 * (-len_r * dx - wq * dy)
            mom6[b, 1] += 0.5 * (-len_r * dy + wq * dx)
            length = len_r / np.sqrt(nn)
            edge_len[a, b] = length
            edge_len[b, a] = length
    # outline edge e, owner i: u in [ulo, uhi] where (1 - u) h0 + u h1 < 0 for every j
    for e in range(l):
        w = e + 1 if e + 1 < l else 0
        r0x = poly[e, 0]
        r0y = poly[e, 1]
        sx = poly[w, 0] - r0x
        sy = poly[w, 1] - r0y
        for i in range(n):
            ulo = 0.0
            uhi = 1.0
            for j in range(n):
                if j == i:
                    continue
                h0 = h[i, j, e]
                h1 = h[i, j, w]
                slope = h1 - h0
                if slope > 0.0:
                    uhi = min(uhi, h0 / (h0 - h1))
                elif slope < 0.0:
                    ulo = max(ulo, h0 / (h0 - h1))
                elif h0 > 0.0:
                    uhi = -1.0
                if uhi <= ulo:
                    break
            if uhi <= ulo:
                continue
            rx = r0x - pts[i, 0]
            ry = r0y - pts[i, 1]
            cr = (uhi - ulo) * (rx * sy - ry * sx)
            us = ulo + uhi
            area2[i] += cr
            mom6[i, 0] += cr * (2.0 * rx + us * sx)
            mom6[i, 1] += cr * (2.0 * ry + us * sy)
    return 0.5 * area2, mom6 / 6.0, edge_len, min_sep2


small_kernel = njit_cached(_kernel_py)
