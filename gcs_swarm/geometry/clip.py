"""Cell rings: the region polygon clipped by each generator's Voronoi half-planes.

Cell i = Q ∩ {q : (q - m_ij) . (p_j - p_i) <= 0 for every neighbour j} (Sutherland-Hodgman
against one half-plane per round, all cells at once on padded (N, W, 2) vertex arrays).
Padding repeats a ring's first vertex, so padded rings have the same shoelace sums. The
neighbours must be the Voronoi neighbours of the unbounded diagram (with a non-convex Q a
neighbour whose shared edge lies outside Q can still cut Q elsewhere). Clipping a non-convex
Q can leave zero-width "bridges" along a clip line; they do not change area or centroid,
and a cell split into pieces by Q stays one weakly simple ring joined by bridges.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def clip_rings(
    poly_b: FloatArray, pts_b: FloatArray, nbr: IntArray, rows: IntArray | None = None
) -> tuple[FloatArray, IntArray]:
    """Clip Q = poly_b (l, 2) for generators pts_b[rows] (default all N) by their neighbours
    nbr (R, D) (indices into pts_b, padded with -1).
    Returns (rings (R, W, 2), vertex counts (R,)); a count of 0 means an empty cell."""
    n, depth = nbr.shape
    gen_rows = np.arange(n) if rows is None else np.asarray(rows)
    deg = (nbr >= 0).sum(axis=1)
    order = np.argsort(-deg, kind="stable")  # rows still active in round r form a prefix
    nbr_sorted = nbr[order]
    gen = pts_b[gen_rows[order]]
    done_rings: list[FloatArray] = []
    done_counts: list[IntArray] = []
    rings = np.broadcast_to(poly_b, (n, len(poly_b), 2)).copy()
    counts = np.full(n, len(poly_b), dtype=np.intp)
    deg_sorted = deg[order]
    for r in range(depth):
        n_act = int(np.count_nonzero(deg_sorted > r))
        if n_act < len(rings):  # finished rows leave the working set
            done_rings.append(rings[n_act:])
            done_counts.append(counts[n_act:])
            rings, counts = rings[:n_act], counts[:n_act]
        if n_act == 0:
            break
        p_i = gen[:n_act]
        p_j = pts_b[nbr_sorted[:n_act, r]]
        normal = p_j - p_i
        offset = 0.5 * np.einsum("nc,nc->n", normal, p_i + p_j)
        rings, counts = _clip_round(rings, counts, normal, offset)
    done_rings.append(rings)
    done_counts.append(counts)
    width = max(rg.shape[1] for rg in done_rings)
    out = np.empty((n, width, 2))
    out_counts = np.empty(n, dtype=np.intp)
    row = 0
    for rg, ct in zip(reversed(done_rings), reversed(done_counts), strict=True):
        # reversed: the last-finished block holds the highest-degree rows (the prefix)
        k = len(rg)
        out[row : row + k, : rg.shape[1]] = rg
        out[row : row + k, rg.shape[1] :] = rg[:, :1]
        out_counts[row : row + k] = ct
        row += k
    result = np.empty_like(out)
    result[order] = out
    counts_out = np.empty_like(out_counts)
    counts_out[order] = out_counts
    return result, counts_out


def _clip_round(
    rings: FloatArray, counts: IntArray, normal: FloatArray, offset: FloatArray
) -> tuple[FloatArray, IntArray]:
    """One Sutherland-Hodgman pass of every ring against its half-plane q . normal <= offset."""
    n, width, _ = rings.shape
    d = np.einsum("nwc,nc->nw", rings, normal) - offset[:, None]
    valid = np.arange(width)[None, :] < counts[:, None]
    inside = d <= 0.0
    d_next = np.roll(d, -1, axis=1)
    crossing = (inside != np.roll(inside, -1, axis=1)) & valid
    keep_v = inside & valid
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(crossing, d / (d - d_next), 0.0)
    cut = rings + t[:, :, None] * (np.roll(rings, -1, axis=1) - rings)
    keep = np.stack([keep_v, crossing], axis=2).reshape(n, 2 * width)
    cand = np.stack([rings, cut], axis=2).reshape(n, 2 * width, 2)
    new_counts = keep.sum(axis=1)
    new_width = max(int(new_counts.max()), 1)
    pick = np.argsort(~keep, axis=1, kind="stable")[:, :new_width]
    out = np.take_along_axis(cand, pick[:, :, None], axis=1)
    pad = np.arange(new_width)[None, :] >= new_counts[:, None]
    out = np.where(pad[:, :, None], out[:, :1], out)
    return out, new_counts


def clean_ring(ring: FloatArray, tol_m: float) -> FloatArray:
    """Drop consecutive (and wrap-around) duplicate vertices of one ring (m, 2)."""
    if len(ring) == 0:
        return ring.reshape(0, 2)
    step = np.linalg.norm(ring - np.roll(ring, 1, axis=0), axis=1)
    keep = step > tol_m
    if not keep.any():
        return ring[:0]
    out = ring[keep]
    return out if len(out) >= 3 else ring[:0]



def exact_cells(
    region_b: FloatArray, pts_b: FloatArray, rows: IntArray | None = None
) -> list[shapely.Geometry]:
    """Each generator's bounded Voronoi cell as a shapely geometry, by plain overlay.

    Q ∩ {q : (q - m_ij) . (p_j - p_i) <= 0 for all j != i}: O(n^2) half-planes, each a convex
    overlay, so it is robust where a clipped ring (bridges, notch passes) is hard to read as a
    point set. For plots and checks, not for the per-tick path (masses and centroids come from
    `moments`). Coincident generators (after tie-breaking there are none) would share a cell.
    ``rows``: only these generators' cells (default all), in that order.
    """
    region = shapely.Polygon(region_b)
    lo, hi = region_b.min(axis=0), region_b.max(axis=0)
    reach = 4.0 * float(np.max(hi - lo)) + 1.0
    cells: list[shapely.Geometry] = []
    for i in range(len(pts_b)) if rows is None else rows:
        p = pts_b[i]
        d = np.delete(pts_b, i, axis=0) - p
        dist = np.hypot(d[:, 0], d[:, 1])
        keep = dist > 0.0
        d, dist = d[keep], dist[keep]
        mids = p + d / 2
        normal = d / dist[:, None]
        along = np.column_stack([-normal[:, 1], normal[:, 0]]) * reach
        back = normal * reach
        halves = shapely.polygons(np.stack(
            [mids + along, mids + along - back, mids - along - back, mids - along], axis=1))
        cell = shapely.intersection_all(np.append(halves, region))
        cells.append(cell)
    return cells
