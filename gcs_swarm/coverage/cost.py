"""The locational cost H of eq. 8 with phi = 1: H = -sum_i J_{V_i, p_i}."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def polar_moment(vertices_b: ArrayLike, about_b: ArrayLike) -> float:
    """J of a (possibly non-convex) polygon about a point: ∫ |q - p|^2 dq, m^4.

    Uses the signed shoelace sums for the second moments about the origin, then shifts
    them to the point; zero-area bridge edges (from clipping) contribute nothing.
    """
    v = np.asarray(vertices_b, dtype=float)
    if len(v) < 3:
        return 0.0
    p = np.asarray(about_b, dtype=float)
    x, y = v[:, 0] - p[0], v[:, 1] - p[1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    j = np.sum(cross * (x * x + x * xn + xn * xn + y * y + y * yn + yn * yn)) / 12.0
    return float(abs(j))


def locational_cost(
    cells_b: Sequence[ArrayLike], projected_b: ArrayLike, offplane_m: ArrayLike
) -> float:
    """H_V of eq. 8 for vehicles with projections p̃_i and distances z̄_i off the plane.

    |q - p_i|^2 = |q - p̃_i|^2 + z̄_i^2 for q in the plane, so J = J_2D + M z̄^2.
    """
    proj = np.asarray(projected_b, dtype=float)
    off = np.asarray(offplane_m, dtype=float)
    total = 0.0
    for cell, p, z in zip(cells_b, proj, off, strict=True):
        c = np.asarray(cell, dtype=float)
        if len(c) < 3:
            continue
        x, y = c[:, 0], c[:, 1]
        area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
        total += polar_moment(c, p) + area * z * z
    return -total
