"""Bounded Voronoi partition of a planar region by projected vehicle positions (S1-S4, eq. 14).

Two entry points that give the same answer:

- `partition_swarm`: the whole swarm at once (the coordinator's fast path). Candidate
  neighbour pairs from Delaunay (all pairs for small n), masses and centroids by boundary
  integration (`moments`), cell rings by vectorised half-plane clipping (`clip`) only when
  asked for (`want_cells=True`) or when a density needs them. Pairs, edge extents and
  moments run as numba kernels when numba is available (`jit`; numpy references otherwise).
- `cell_of_vehicle`: one vehicle's cell from only the vehicles within its communication range
  r_c (eq. 2: 3D distance), what an onboard agent would run.

Semantics: with phi = 1 the centroid is the exact centroid of the clipped (possibly
non-convex, possibly multi-piece) cell. A generator whose cell is empty (mass below 1e-12 of
the region's area) gets mass 0 and, as its centroid, the region point nearest to its
projection. Coincident projections are spread apart first (`ties`). All 2D quantities are in
the region frame {B}, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.geometry.clip import clean_ring, clip_rings
from gcs_swarm.geometry.jit import general_edges, general_moments, small_moments
from gcs_swarm.geometry.pairs import SMALL_N, DelaunayCache, EdgeSet
from gcs_swarm.geometry.quadrature import Density, polygon_mass_centroid, ring_moments
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.small import SmallRegion, upper_pairs
from gcs_swarm.geometry.ties import break_ties, tie_tol_m

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["Partition", "cell_of_vehicle", "partition_swarm", "polygon_mass_centroid"]

EMPTY_MASS_REL = 1e-12
_NO_PAIRS = np.zeros((0, 2), dtype=np.intp)


@dataclass(frozen=True)
class Partition:
    """Bounded Voronoi partition of a region among N generators ({B} metres unless noted).

    cell_vertices_b: per generator, its cell ring (m_i, 2), counter-clockwise, (0, 2) if empty;
        a cell that a non-convex region splits into pieces is one ring whose pieces are joined
        by zero-width bridges (`shapely.make_valid(Polygon(ring))` separates them). Empty list
        when the partition was computed with want_cells=False.
    mass: (N,) M_Vi, the cell area (m^2) or, with a density, the phi-weighted mass (eq. 14).
    centroid_b: (N, 2) C_Vi; centroid_world_m: (N, 3) the same in the world frame (S4).
    projected_b: (N, 2) the generators (projections after tie-breaking).
    neighbours: per generator, the indices whose cells share a boundary piece of positive
        length (> 1e-9 x region size) with its cell inside the region (eq. 5); built on first
        access from neighbour_pairs (K, 2), each such pair once.
    """

    cell_vertices_b: list[FloatArray]
    mass: FloatArray
    centroid_b: FloatArray
    centroid_world_m: FloatArray
    projected_b: FloatArray
    neighbour_pairs: IntArray

    @cached_property
    def neighbours(self) -> list[IntArray]:
        return _neighbour_lists(len(self.mass), self.neighbour_pairs[:, 0],
                                self.neighbour_pairs[:, 1])


def _as_positions(pos_m: ArrayLike) -> FloatArray:
    pos = np.asarray(pos_m, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"positions must be an (N, 3) array in metres, got shape {pos.shape}")
    return pos


def _edges_without_ties(region: PlanarRegion, pts_b: FloatArray,
                        cache: DelaunayCache | None) -> tuple[FloatArray, EdgeSet]:
    """Candidate edges of the generators, spreading coincident ones apart first if needed."""
    tol = tie_tol_m(region)
    for _ in range(4):
        edges = general_edges(pts_b, cache)
        if not edges.degenerate and (len(edges.sep) == 0 or edges.sep.min() >= tol):
            return pts_b, edges
        pts_b, _ = break_ties(region, pts_b)
    return pts_b, edges


def _small_region(region: PlanarRegion) -> SmallRegion:
    reg = region.outline_cache.get("small")
    if not isinstance(reg, SmallRegion):
        reg = region.outline_cache["small"] = SmallRegion(region.polygon_b)
    return reg


def _small_moments(
    region: PlanarRegion, pts_b: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Small-swarm path: (generators after tie-breaking, mass, moment, edge length (N, N))."""
    reg = _small_region(region)
    mass, moment, edge_len, min_sep2 = small_moments(reg, pts_b)
    if min_sep2 < tie_tol_m(region) ** 2:  # coincident generators: spread them, recompute
        pts_b, _ = break_ties(region, pts_b)
        mass, moment, edge_len, _ = small_moments(reg, pts_b)
    return pts_b, mass, moment, edge_len


def _neighbour_lists(n: int, i: IntArray, j: IntArray) -> list[IntArray]:
    both_i = np.concatenate([i, j])
    both_j = np.concatenate([j, i])
    order = np.lexsort((both_j, both_i))
    split = np.searchsorted(both_i[order], np.arange(1, n))
    return list(np.split(both_j[order], split))


def _neighbour_matrix(n: int, i: IntArray, j: IntArray) -> IntArray:
    both_i = np.concatenate([i, j])
    both_j = np.concatenate([j, i])
    order = np.argsort(both_i, kind="stable")
    both_i, both_j = both_i[order], both_j[order]
    deg = np.bincount(both_i, minlength=n)
    start = np.concatenate([[0], np.cumsum(deg)[:-1]])
    col = np.arange(len(both_i)) - start[both_i]
    mat = np.full((n, max(int(deg.max(initial=0)), 1)), -1, dtype=np.intp)
    mat[both_i, col] = both_j
    return mat


def _finish(
    region: PlanarRegion, pts_b: FloatArray, mass: FloatArray, moment: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Centroids from masses and moments about the generators pts_b; empty cells get mass 0
    and the region point nearest to their generator."""
    if float(mass.min()) > EMPTY_MASS_REL * region.area_m2:  # the usual case: no empty cell
        return mass, pts_b + moment / mass[:, None]
    empty = mass <= EMPTY_MASS_REL * region.area_m2
    with np.errstate(divide="ignore", invalid="ignore"):
        centroid = pts_b + moment / mass[:, None]
    if empty.any():
        mass = np.where(empty, 0.0, mass)
        centroid[empty] = region.nearest_point_b(pts_b[empty])
    return mass, centroid


def partition_swarm(
    region: PlanarRegion,
    pos_m: ArrayLike,
    *,
    density: Density | None = None,
    want_cells: bool = True,
    delaunay: DelaunayCache | None = None,
) -> Partition:
    """Whole-swarm fast path for the coordinator (S1-S4 for all vehicles at once).

    pos_m: (N, 3) world positions, metres. density: optional phi(q_b (K, 2)) -> (K,) positive
    weights over the plane of {B} (see `quadrature`). want_cells=False skips building the cell
    rings (the coordinator needs only masses and centroids; that is the fast path).
    delaunay: the triangulation of the previous call of a sequence (a control loop's), to
    repair rather than recompute (`pairs.DelaunayCache`; the same result).
    """
    pos = _as_positions(pos_m)
    n = len(pos)
    pts_b = region.project_b(pos)
    if n == 0:
        return Partition([], np.zeros(0), np.zeros((0, 2)), np.zeros((0, 3)), pts_b, _NO_PAIRS)
    if n == 1:
        mass_1, cen = polygon_mass_centroid(region.polygon_b, density)
        cen_b = cen[None, :]
        return Partition(
            [region.polygon_b.copy()] if want_cells else [],
            np.array([mass_1]), cen_b, region.to_world(cen_b), pts_b, _NO_PAIRS,
        )
    poly = region.polygon_b
    min_len = 1e-9 * region.scale_m
    if n <= SMALL_N:
        pts_b, mass, moment, edge_len = _small_moments(region, pts_b)
        flat_up, ij_up = upper_pairs(n)
        pairs = ij_up[edge_len.take(flat_up) > min_len]
    else:
        pts_b, edges = _edges_without_ties(region, pts_b, delaunay)
        mass, moment, shared = general_moments(poly, pts_b, edges, min_len)
        pairs = np.column_stack([edges.i[shared], edges.j[shared]])
    cells: list[FloatArray] = []
    if want_cells or density is not None:
        if n <= SMALL_N:
            nbr = np.array([np.delete(np.arange(n), k) for k in range(n)], dtype=np.intp)
        else:
            voronoi_pair = edges.s_hi >= edges.s_lo  # neighbours of the unbounded diagram
            nbr = _neighbour_matrix(n, edges.i[voronoi_pair], edges.j[voronoi_pair])
        rings, counts = clip_rings(poly, pts_b, nbr)
        if density is not None:
            mass, moment = ring_moments(rings, density, origin_b=pts_b)
        if want_cells:
            tol = 1e-12 * region.scale_m
            cells = [clean_ring(rings[k, : counts[k]], tol) for k in range(n)]
    mass, centroid_b = _finish(region, pts_b, mass, moment)
    return Partition(cells, mass, centroid_b, region.to_world(centroid_b), pts_b, pairs)


def cell_of_vehicle(
    region: PlanarRegion,
    i: int,
    pos_m: ArrayLike,
    comm_range_m: float,
    *,
    density: Density | None = None,
) -> tuple[FloatArray, float, FloatArray, FloatArray]:
    """Vehicle i's cell from only the vehicles within comm_range_m of it (eq. 2, 3D distance).

    What an onboard agent runs: it clips the region by the bisector half-plane of every vehicle
    it can hear (a superset of its Voronoi neighbours when r_c is large enough, see below) and
    applies eq. 14 to the result. Returns (cell ring (m, 2) in {B}, mass, centroid (2,) in {B},
    centroid (3,) world m). With fewer neighbours than the swarm the cell is a superset of the
    swarm's cell. For a convex region and a projection inside it, it equals the swarm's cell
    once every vehicle whose projection is within 2 R_i is heard, R_i being the largest
    distance from vehicle i's projection to a vertex of its cell (in a non-convex region a
    cell can reach around a notch, so that bound does not suffice there).
    """
    pos = _as_positions(pos_m)
    if not 0 <= i < len(pos):
        raise IndexError(f"vehicle index {i} out of range for {len(pos)} vehicles")
    heard = np.nonzero(np.linalg.norm(pos - pos[i], axis=1) <= comm_range_m)[0]
    heard = np.union1d(heard, [i])  # ascending global order keeps the tie rule consistent
    gens, _ = break_ties(region, region.project_b(pos[heard]))
    me = int(np.searchsorted(heard, i))
    others = np.delete(np.arange(len(heard)), me)
    nbr = others[None, :] if len(others) else np.full((1, 1), -1, dtype=np.intp)
    rings, counts = clip_rings(region.polygon_b, gens, nbr, rows=np.array([me]))
    ring = rings[0, : counts[0]]
    mass_arr, mom_arr = ring_moments(rings[:1], density, origin_b=gens[me : me + 1])
    if counts[0] == 0:
        mass_arr, mom_arr = np.zeros(1), np.zeros((1, 2))
    mass_f, centroid = _finish(region, gens[me : me + 1], mass_arr, mom_arr)
    cen_b = centroid[0]
    cell = clean_ring(ring, 1e-12 * region.scale_m)
    return cell, float(mass_f[0]), cen_b, region.to_world(cen_b[None, :])[0]
