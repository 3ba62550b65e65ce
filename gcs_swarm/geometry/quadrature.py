"""Mass and centroid of polygons (eq. 14), uniform or weighted by a density phi(q).

phi = 1: the signed shoelace sums of eq. 14, valid for any simple or weakly simple ring
(non-convex, or joined by zero-width bridges), either orientation.

phi given: the ring is fan-triangulated from its first vertex into signed triangles and each
triangle is integrated with Radon's 7-point rule (Dunavant's degree-5 rule: exact for
polynomials of total degree <= 5), optionally on a regular s x s subdivision of every triangle.
Signed fan triangles of a non-convex ring overlap outside the ring and cancel, so phi is also
evaluated at points of the ring's convex hull outside it: it must be defined there (a density
over the whole plane of {B}). Mass and first moment are then exact for polynomial phi of
degree <= 5 and <= 4 respectively.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Density = Callable[[FloatArray], ArrayLike]

_SQ15 = np.sqrt(15.0)
_A1, _A2 = (6.0 - _SQ15) / 21.0, (6.0 + _SQ15) / 21.0
_W1, _W2 = (155.0 - _SQ15) / 1200.0, (155.0 + _SQ15) / 1200.0
_BARY = np.array(
    [
        [1 / 3, 1 / 3, 1 / 3],
        [_A1, _A1, 1 - 2 * _A1], [_A1, 1 - 2 * _A1, _A1], [1 - 2 * _A1, _A1, _A1],
        [_A2, _A2, 1 - 2 * _A2], [_A2, 1 - 2 * _A2, _A2], [1 - 2 * _A2, _A2, _A2],
    ]
)
_WEIGHTS = np.array([9 / 40, _W1, _W1, _W1, _W2, _W2, _W2])  # sum 1 (area-normalised)
RULE_DEGREE = 5


@cache
def composite_rule(subdivisions: int) -> tuple[FloatArray, FloatArray]:
    """Barycentric points (K, 3) and weights (K,) (sum 1) of the 7-point rule applied on each
    of the subdivisions^2 congruent sub-triangles of a triangle."""
    s = int(subdivisions)
    if s < 1:
        raise ValueError(f"subdivisions must be >= 1, got {s}")
    subs = []
    for a in range(s):
        for b in range(s - a):
            c = s - 1 - a - b
            up = np.array([[a + 1, b, c], [a, b + 1, c], [a, b, c + 1]]) / s
            subs.append(up)
            if c > 0:
                down = np.array([[a, b + 1, c], [a + 1, b, c], [a + 1, b + 1, c - 1]]) / s
                subs.append(down)
    pts = np.concatenate([_BARY @ tri for tri in subs])
    wts = np.tile(_WEIGHTS, len(subs)) / len(subs)
    pts.setflags(write=False)
    wts.setflags(write=False)
    return pts, wts


def ring_moments(
    rings: FloatArray,
    density: Density | None = None,
    subdivisions: int = 1,
    origin_b: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Mass (N,) and first moment (N, 2) of padded rings (N, W, 2) in {B} metres.

    Padding must repeat a vertex already in the ring (it adds nothing). With density=None
    the mass is the signed area (m^2). The moment is taken about `origin_b` (N, 2)
    (default: each ring's first vertex, which keeps small rings well conditioned)."""
    if origin_b is None:
        origin_b = rings[:, 0, :]
    rings = rings - origin_b[:, None, :]
    nxt = np.roll(rings, -1, axis=1)
    cross = rings[..., 0] * nxt[..., 1] - rings[..., 1] * nxt[..., 0]
    if density is None:
        mass = 0.5 * cross.sum(axis=1)
        moment = np.einsum("nw,nwc->nc", cross, rings + nxt) / 6.0
        return mass, moment
    v0 = rings[:, :1, :]
    va, vb = rings[:, 1:-1, :], rings[:, 2:, :]  # fan triangles (v0, v_k, v_k+1)
    ea, eb = va - v0, vb - v0
    tri_area = 0.5 * (ea[..., 0] * eb[..., 1] - ea[..., 1] * eb[..., 0])  # (N, T) signed
    bary, wts = composite_rule(subdivisions)
    q = (
        bary[None, None, :, 0, None] * v0[:, :, None, :]
        + bary[None, None, :, 1, None] * va[:, :, None, :]
        + bary[None, None, :, 2, None] * vb[:, :, None, :]
    )  # (N, T, K, 2)
    phi_in = (q + origin_b[:, None, None, :]).reshape(-1, 2)
    phi = np.asarray(density(phi_in), dtype=np.float64).reshape(q.shape[:3])
    wphi = phi * wts * tri_area[:, :, None]
    mass = wphi.sum(axis=(1, 2))
    moment = np.einsum("ntk,ntkc->nc", wphi, q)
    return mass, moment


def polygon_mass_centroid(
    vertices_b: ArrayLike, density: Density | None = None, subdivisions: int = 1
) -> tuple[float, FloatArray]:
    """Mass M_V and centroid C_V (2,) of one polygon ring (m, 2) in {B} (eq. 14, general).

    Non-convex rings are fine; orientation does not matter (a clockwise ring is measured as
    its counter-clockwise twin). density: optional phi(q (K, 2)) -> (K,) positive weights.
    An empty or zero-mass ring gives (0.0, [nan, nan])."""
    ring = np.asarray(vertices_b, dtype=np.float64).reshape(-1, 2)
    if len(ring) < 3:
        return 0.0, np.full(2, np.nan)
    mass_arr, mom_arr = ring_moments(ring[None], density, subdivisions)  # about ring[0]
    mass, mom = float(mass_arr[0]), mom_arr[0]
    orientation = mass if density is None else float(ring_moments(ring[None])[0][0])
    if orientation < 0.0:
        mass, mom = -mass, -mom
    if mass == 0.0:
        return 0.0, np.full(2, np.nan)
    centroid: FloatArray = ring[0] + mom / mass
    return mass, centroid
