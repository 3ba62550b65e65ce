"""The coordinator's partition repairs the last tick's Delaunay triangulation by edge flips
(`pairs.DelaunayCache` + `_general_nb.repair_kernel`) instead of running Qhull every tick: it
gives the partition of a fresh Qhull triangulation, bit for bit, whatever the generators did
since (small steps, jumps, a vehicle dropped, coincident projections, a collinear line), and
the canonical pair order gives the old (Qhull-ordered) partition to rounding."""

from __future__ import annotations

import numpy as np
import pytest
from geom_strategies import generators_in_box, regions
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import Delaunay
from scipy.spatial.transform import Rotation

from gcs_swarm.geometry import jit
from gcs_swarm.geometry.moments import cell_moments
from gcs_swarm.geometry.pairs import SMALL_N, DelaunayCache, EdgeSet, voronoi_edges
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import partition_swarm


@pytest.fixture(scope="module")
def nb(jit_ready):
    from gcs_swarm.geometry import _general_nb

    return _general_nb


def _assert_identical(got, ref) -> None:
    """Two partitions with the same bits (the cache must not change a single result)."""
    np.testing.assert_array_equal(got.projected_b, ref.projected_b)
    np.testing.assert_array_equal(got.mass, ref.mass)
    np.testing.assert_array_equal(got.centroid_b, ref.centroid_b)
    np.testing.assert_array_equal(got.centroid_world_m, ref.centroid_world_m)
    np.testing.assert_array_equal(got.neighbour_pairs, ref.neighbour_pairs)


_MOVES = st.sampled_from(["drift", "jump one", "jump all", "drop", "coincide", "line"])


@settings(max_examples=120, deadline=None)
@given(regions(), st.integers(SMALL_N + 1, 150), st.integers(0, 2**32 - 1),
       st.lists(_MOVES, min_size=1, max_size=25))
def test_repaired_triangulation_gives_the_fresh_partition_exactly(nb, region, n, seed, moves):
    rng = np.random.default_rng(seed)
    pos = generators_in_box(region, n, rng)
    cache = DelaunayCache()
    spacing_m = region.scale_m / np.sqrt(n)
    for move in ["drift", *moves]:
        if move == "drift":  # a swarm between two ticks: a few % of the spacing
            pos = pos + rng.normal(0.0, 0.03 * spacing_m, pos.shape)
        elif move == "jump one":
            pos = pos.copy()
            pos[rng.integers(len(pos))] = generators_in_box(region, 1, rng)[0]
        elif move == "jump all":
            pos = generators_in_box(region, len(pos), rng)
        elif move == "drop" and len(pos) > SMALL_N + 1:
            pos = np.delete(pos, rng.integers(len(pos)), axis=0)
        elif move == "coincide":
            pos = pos.copy()
            pos[0] = pos[1]
        elif move == "line":  # Qhull refuses collinear input: the line's own candidates
            t = np.linspace(0.0, 1.0, len(pos))[:, None]
            pos = region.to_world(np.column_stack([t * region.scale_m, 0.3 * t, 0 * t]))
        got = partition_swarm(region, pos, want_cells=False, delaunay=cache)
        ref = partition_swarm(region, pos, want_cells=False)
        _assert_identical(got, ref)
    assert cache.repaired + cache.rebuilt > 0


@pytest.mark.parametrize("posed", [False, True], ids=["mission frame", "rotated frame"])
def test_a_drifting_grid_is_served_by_the_repair(nb, posed):
    """The benchmark's formation (a 2 m grid, exact rows: collinear hull sides, cocircular
    squares broken by a small sway that moves points on and off the hull): the ticks repair
    the last triangulation (flips, hull triangles dropped and added), Qhull runs on the first
    only; every tick equals the fresh partition. In a rotated region the rows reach {B} bent
    by rounding (~1e-15 m): rounded for the triangulation they are straight again, and the
    repair still serves every tick (without it, Qhull ran every other tick)."""
    n, side = 100, 10
    outline = np.array([[0, 0, 2], [20, 0, 2], [20, 20, 2], [0, 20, 2]], float)
    k = np.arange(n)
    grid = np.column_stack([2.0 * (k // side) + 1.0, 2.0 * (k % side) + 1.0, np.full(n, 2.0)])
    rot = (Rotation.from_euler("xyz", [0.3, 0.7, 1.1]).as_matrix() if posed else np.eye(3))
    region = PlanarRegion(outline @ rot.T)
    cache = DelaunayCache()
    for tick in range(200):
        pos = grid.copy()
        pos[:, 0] += 0.01 * np.sin(0.02 * tick + k)
        pos = pos @ rot.T
        _assert_identical(partition_swarm(region, pos, want_cells=False, delaunay=cache),
                          partition_swarm(region, pos, want_cells=False))
    assert cache.rebuilt == 1 and cache.repaired == 199
    assert cache.flips > 0


def _fresh_pairs(pts: np.ndarray) -> set[tuple[int, int]]:
    tri = Delaunay(pts)
    out = set()
    for s in tri.simplices:
        for a, b in ((s[0], s[1]), (s[1], s[2]), (s[2], s[0])):
            out.add((min(a, b), max(a, b)))
    return out


@settings(max_examples=200, deadline=None)
@given(st.integers(4, 120), st.integers(0, 2**32 - 1), st.floats(0.001, 3.0))
def test_repair_kernel_ends_delaunay_or_refuses(nb, n, seed, step):
    """From the triangulation of earlier points, the kernel either refuses (-1) or leaves a
    triangulation of the new points whose edges are Qhull's and whose triangles are all
    counter-clockwise with no point inside any circumcircle of its neighbour."""
    rng = np.random.default_rng(seed)
    before = rng.uniform(0.0, 10.0, (n, 2))
    after = np.ascontiguousarray(before + rng.normal(0.0, step, before.shape))
    cache = DelaunayCache()
    cache.triangulate(before, None)
    simp, nbr = cache._simp.copy(), cache._nbr.copy()
    flips, ntri = nb.repair_kernel(after, simp, nbr, cache._ntri)
    if flips < 0:
        return
    simp, nbr = simp[:ntri], nbr[:ntri]
    pairs = {(min(a, b), max(a, b)) for s in simp
             for a, b in ((s[0], s[1]), (s[1], s[2]), (s[2], s[0]))}
    assert pairs == _fresh_pairs(after)
    p = after[simp]
    cross = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
             - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    assert (cross > 0).all()
    for t, s in enumerate(simp):  # the same neighbour convention as Qhull's
        for k in range(3):
            u = nbr[t, k]
            if u >= 0:
                assert t in nbr[u]
                assert set(simp[u]) & set(s) == set(s) - {s[k]}


_SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [2.0, 2.0], [1.0, 3.0],
                    [2.0, -0.5]])


def _repair(nb, before: np.ndarray, after: np.ndarray
            ) -> tuple[set[tuple[int, int]], int] | None:
    """The edges of the repaired triangulation and how many triangles it gained (None: the
    kernel refused)."""
    cache = DelaunayCache()
    cache.triangulate(before, None)
    simp, nbr = cache._simp.copy(), cache._nbr.copy()
    flips, ntri = nb.repair_kernel(np.ascontiguousarray(after), simp, nbr, cache._ntri)
    if flips < 0:
        return None
    return {(min(a, b), max(a, b)) for s in simp[:ntri]
            for a, b in ((s[0], s[1]), (s[1], s[2]), (s[2], s[0]))}, ntri - cache._ntri


@pytest.mark.parametrize(("vertex", "to", "gained", "what"), [
    (5, (1.0, 4.5), -1, "an inner point crosses a hull edge: its hull triangle goes"),
    (6, (2.0, 0.3), 1, "a hull vertex falls inside its neighbours' line: a triangle closes it"),
    (6, (2.0, -0.01), 0, "a hull vertex just keeps its place on the hull"),
])
def test_repair_follows_the_hull(nb, vertex, to, gained, what):
    after = _SQUARE.copy()
    after[vertex] = to
    assert _repair(nb, _SQUARE, after) == (_fresh_pairs(after), gained), what


@pytest.mark.parametrize(("vertex", "to"), [(5, (3.0, 1.0)), (1, (1.5, 2.5)), (4, (0.5, 3.9))])
def test_repair_refuses_what_the_old_triangulation_no_longer_triangulates(nb, vertex, to):
    """A point that passes another one inverts triangles no flip can mend: Qhull instead."""
    after = _SQUARE.copy()
    after[vertex] = to
    assert _repair(nb, _SQUARE, after) is None
    assert _repair(nb, _SQUARE, _SQUARE) == (_fresh_pairs(_SQUARE), 0)


@settings(max_examples=100, deadline=None)
@given(regions(), st.integers(SMALL_N + 1, 120), st.integers(0, 2**32 - 1))
def test_partition_does_not_depend_on_the_pair_order_beyond_rounding(region, n, seed):
    """The old code took Qhull's pair order; the canonical (i < j, sorted) order only changes
    the order of the same sums: any permutation of the pairs, each either way round, gives
    the same masses and moments to rounding and the same neighbours."""
    rng = np.random.default_rng(seed)
    pts_b = region.project_b(generators_in_box(region, n, rng))
    edges = voronoi_edges(pts_b)
    perm = rng.permutation(len(edges.i))
    swap = rng.random(len(perm)) < 0.5
    i = np.where(swap, edges.j[perm], edges.i[perm])
    j = np.where(swap, edges.i[perm], edges.j[perm])
    # (i, j) -> (j, i): the tangent turns round, the extent along it mirrors
    sgn = np.where(swap, -1.0, 1.0)
    lo = np.where(swap, -edges.s_hi[perm], edges.s_lo[perm])
    hi = np.where(swap, -edges.s_lo[perm], edges.s_hi[perm])
    shuffled = EdgeSet(i, j, edges.mid[perm], edges.nrm[perm] * sgn[:, None],
                       edges.tan[perm] * sgn[:, None], lo, hi, edges.sep[perm],
                       edges.degenerate)
    min_len = 1e-9 * region.scale_m
    mass, moment, shared = cell_moments(region.polygon_b, pts_b, edges, min_len)
    mass_s, moment_s, shared_s = cell_moments(region.polygon_b, pts_b, shuffled, min_len)
    area, size = region.area_m2, region.scale_m
    np.testing.assert_allclose(mass_s, mass, rtol=0, atol=1e-12 * area)
    np.testing.assert_allclose(moment_s, moment, rtol=0, atol=1e-12 * area * size)
    pairs = {(min(a, b), max(a, b)) for a, b in zip(edges.i[shared], edges.j[shared],
                                                    strict=True)}
    pairs_s = {(min(a, b), max(a, b)) for a, b in zip(i[shared_s], j[shared_s], strict=True)}
    assert pairs_s == pairs


def test_numpy_backend_ignores_the_cache(monkeypatch):
    """Without numba there is no repair kernel: Qhull every call, the same partition."""
    region = PlanarRegion(np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], float))
    pos = generators_in_box(region, 40, np.random.default_rng(5))
    monkeypatch.setenv(jit.NO_JIT_ENV, "1")
    monkeypatch.setattr(jit, "_state", {})
    cache = DelaunayCache()
    for _ in range(3):
        _assert_identical(partition_swarm(region, pos, want_cells=False, delaunay=cache),
                          partition_swarm(region, pos, want_cells=False))
    assert cache.repaired == 0
