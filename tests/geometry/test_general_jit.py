"""The numba kernels of the general path (n > SMALL_N: Delaunay pairs, Voronoi edge extents,
cell moments) equal their numpy references (`pairs`, `moments`), on random regions and on the
degenerate grids whose bisectors run along outline edges, and are compiled once by warm_up."""

from __future__ import annotations

import numpy as np
import pytest
from geom_strategies import U_SHAPE_B, generators_in_box, place, regions
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from test_degenerate_grids import GRIDS

from gcs_swarm.geometry import jit
from gcs_swarm.geometry.moments import cell_moments
from gcs_swarm.geometry.pairs import SMALL_N, EdgeSet, voronoi_edges
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import partition_swarm


@pytest.fixture(scope="module")
def nb(jit_ready):
    from gcs_swarm.geometry import _general_nb

    return _general_nb


def _assert_same_edges(got: EdgeSet, ref: EdgeSet, size: float) -> None:
    np.testing.assert_array_equal(got.i, ref.i)
    np.testing.assert_array_equal(got.j, ref.j)
    assert got.degenerate == ref.degenerate
    for name in ("mid", "nrm", "tan", "sep"):
        np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0,
                                   atol=1e-12 * size, err_msg=name)
    for name in ("s_lo", "s_hi"):  # +-inf where a Voronoi edge is unbounded or empty
        a, b = getattr(got, name), getattr(ref, name)
        np.testing.assert_array_equal(np.isinf(a), np.isinf(b), err_msg=name)
        fin = np.isfinite(b)
        np.testing.assert_allclose(a[fin], b[fin], rtol=0, atol=1e-12 * size, err_msg=name)


def _assert_same(region: PlanarRegion, pts_b: np.ndarray) -> None:
    """Edges by jit.general_edges against voronoi_edges; moments by the compiled kernel
    against cell_moments on the same (numpy) edges."""
    area, size = region.area_m2, region.scale_m
    ref_edges = voronoi_edges(pts_b)
    _assert_same_edges(jit.general_edges(pts_b), ref_edges, size)
    min_len = 1e-9 * size
    mass_r, moment_r, shared_r = cell_moments(region.polygon_b, pts_b, ref_edges, min_len)
    assert jit.backend() == "numba"
    mass, moment, shared = jit.general_moments(region.polygon_b, pts_b, ref_edges, min_len)
    np.testing.assert_allclose(mass, mass_r, rtol=0, atol=1e-12 * area)
    np.testing.assert_allclose(moment, moment_r, rtol=0, atol=1e-12 * area * size)
    np.testing.assert_array_equal(shared, shared_r)


@settings(max_examples=150, deadline=None)
@given(regions(), st.integers(SMALL_N + 1, 200), st.integers(0, 2**32 - 1))
def test_numba_general_kernels_match_numpy(nb, region, n, seed):
    pts_b = region.project_b(generators_in_box(region, n, np.random.default_rng(seed)))
    _assert_same(region, pts_b)


@pytest.mark.parametrize("name", list(GRIDS))
def test_numba_general_kernels_match_numpy_on_degenerate_grids(nb, name):
    """The whole grid and random subsets of more than SMALL_N points, as given (exact ties:
    bisectors along outline edges, several crossings at one outline point) and in random
    poses (ties broken by rounding)."""
    outline, grid = GRIDS[name]
    rng = np.random.default_rng(11)
    for trial in range(6):
        rot = Rotation.random(random_state=trial).as_matrix() if trial else np.eye(3)
        offset = rng.uniform(-50.0, 50.0, 3) if trial else np.zeros(3)
        region = PlanarRegion(place(outline, rot, offset))
        all_b = region.project_b(place(grid, rot, offset))
        _assert_same(region, all_b)
        for n in sorted({SMALL_N + 1, (SMALL_N + 1 + len(all_b)) // 2, len(all_b) - 1}):
            if SMALL_N < n < len(all_b):
                _assert_same(region, all_b[np.sort(rng.choice(len(all_b), n, False))])


def test_numba_general_kernels_match_numpy_on_collinear_generators(nb):
    """Qhull refuses collinear input: the line's candidate pairs (12 constraints) go through
    the same compiled edge kernel."""
    region = PlanarRegion(place(U_SHAPE_B, np.eye(3), np.zeros(3)))
    pts_b = np.column_stack([np.linspace(-1.0, 11.0, 40), np.linspace(0.5, 9.5, 40)])
    _assert_same(region, pts_b)


def test_numba_general_kernels_match_numpy_on_a_comb(nb):
    """A comb of 100 teeth cut by four stacked horizontal Voronoi edges: ~720 crossings on
    Voronoi edges, more than the kernel's first buffer (2 l + E = 439), so it grows; the cells
    still tile the region."""
    teeth = [(k + 1.0 - dx, y) for k in range(99, -1, -1) for dx, y in ((0.0, 1.0), (0.5, 10.0))]
    outline = np.array([(0.0, 0.0), (100.0, 0.0), *teeth, (0.0, 1.0)])
    region = PlanarRegion(place(outline, np.eye(3), np.zeros(3)))
    xs = np.tile([15.0, 50.0, 85.0], 5) + 0.1 * np.arange(15)
    pts_b = np.column_stack([xs, np.repeat([1.5, 3.5, 5.5, 7.5, 9.5], 3)])
    _assert_same(region, pts_b)
    mass, _, _ = jit.general_moments(region.polygon_b, pts_b, jit.general_edges(pts_b), 0.0)
    assert mass.sum() == pytest.approx(region.area_m2, rel=1e-12)


def _partition_both_ways(monkeypatch, region: PlanarRegion, pos: np.ndarray):
    fast = partition_swarm(region, pos, want_cells=False)
    monkeypatch.setenv(jit.NO_JIT_ENV, "1")
    monkeypatch.setattr(jit, "_state", {})
    assert jit.backend() == "numpy"
    ref = partition_swarm(region, pos, want_cells=False)
    return fast, ref


@pytest.mark.parametrize("n", [13, 150, 1500])
def test_partition_with_numba_equals_numpy_fallback(nb, monkeypatch, n):
    region = PlanarRegion(place(U_SHAPE_B, Rotation.from_euler("xyz", [0.2, 0.4, 0.6])
                                .as_matrix(), np.array([5.0, -3.0, 2.0])))
    pos = generators_in_box(region, n, np.random.default_rng(n))
    pos[1] = pos[0]  # coincident projections: ties are spread the same way
    fast, ref = _partition_both_ways(monkeypatch, region, pos)
    np.testing.assert_array_equal(fast.projected_b, ref.projected_b)
    np.testing.assert_allclose(fast.mass, ref.mass, rtol=0, atol=1e-12 * region.area_m2)
    np.testing.assert_allclose(fast.centroid_b, ref.centroid_b, rtol=0,
                               atol=1e-11 * region.scale_m)
    np.testing.assert_array_equal(fast.neighbour_pairs, ref.neighbour_pairs)


def test_general_kernels_compile_once(nb):
    """warm_up compiled every general kernel; whatever arrays the partition gets (read-only,
    strided, float32 positions, collinear), no kernel gains a signature: no JIT in a tick."""
    region = PlanarRegion(place(U_SHAPE_B, np.eye(3), np.zeros(3)))
    pos = generators_in_box(region, 60, np.random.default_rng(3))
    pos_ro = pos.copy()
    pos_ro.setflags(write=False)
    line = np.column_stack([np.linspace(1, 9, 20), np.full(20, 2.0), np.zeros(20)])
    for p in (pos, pos_ro, np.asfortranarray(pos), pos.astype(np.float32), pos[::-1], line):
        partition_swarm(region, p, want_cells=False)
    for kernel in (nb.pairs_kernel, nb.edges_kernel, nb.moments_kernel):
        assert len(kernel.signatures) == 1, kernel
        assert type(kernel._cache).__name__ == "FunctionCache"  # cache=True found a location
    assert jit.backend() == "numba"
