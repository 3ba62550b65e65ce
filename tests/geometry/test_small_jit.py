"""The numba small-swarm kernel equals the numpy reference kernel (`small`), is compiled once
(one signature, cached on disk), and the partition falls back to numpy without numba."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from geom_strategies import U_SHAPE_B, generators_in_box, place, regions
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from test_degenerate_grids import GRIDS

from gcs_swarm.geometry import jit, warm_up
from gcs_swarm.geometry.pairs import SMALL_N
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.small import SmallRegion, small_cell_moments
from gcs_swarm.geometry.voronoi import partition_swarm


@pytest.fixture(scope="module")
def nb_kernel(jit_ready):
    from gcs_swarm.geometry._small_nb import small_kernel

    return small_kernel


def _assert_same(kernel, region: PlanarRegion, pts_b: np.ndarray, *, edges: bool = True) -> None:
    reg = SmallRegion(region.polygon_b)
    mass, moment, edge_len, sep2 = kernel(reg.poly_b, np.ascontiguousarray(pts_b))
    mass_r, moment_r, edge_len_r, sep2_r = small_cell_moments(reg, pts_b)
    area, size = region.area_m2, region.scale_m
    np.testing.assert_allclose(mass, mass_r, rtol=0, atol=1e-12 * area)
    np.testing.assert_allclose(moment, moment_r, rtol=0, atol=1e-12 * area * size)
    if edges:
        np.testing.assert_allclose(edge_len, edge_len_r, rtol=0, atol=1e-12 * size)
    assert sep2 == pytest.approx(sep2_r, rel=1e-12)


@settings(max_examples=300, deadline=None)
@given(regions(), st.integers(1, SMALL_N), st.integers(0, 2**32 - 1))
def test_numba_kernel_matches_numpy_kernel(nb_kernel, region, n, seed):
    pts_b = region.project_b(generators_in_box(region, n, np.random.default_rng(seed)))
    _assert_same(nb_kernel, region, pts_b)


@pytest.mark.parametrize("name", list(GRIDS))
def test_numba_kernel_matches_numpy_kernel_on_degenerate_grids(nb_kernel, name):
    """Subsets of the grids whose bisectors run along outline edges, as given (exact ties) and
    in random poses (ties broken by rounding). In a pose, a bisector along an outline edge may
    or may not count that edge as shared length, by a rounding either way, so only masses and
    moments are compared there."""
    outline, grid = GRIDS[name]
    rng = np.random.default_rng(7)
    for trial in range(6):
        rot = Rotation.random(random_state=trial).as_matrix() if trial else np.eye(3)
        offset = rng.uniform(-50.0, 50.0, 3) if trial else np.zeros(3)
        region = PlanarRegion(place(outline, rot, offset))
        all_b = region.project_b(place(grid, rot, offset))
        for n in range(1, SMALL_N + 1):
            pick = np.sort(rng.choice(len(all_b), n, replace=False))
            _assert_same(nb_kernel, region, all_b[pick], edges=trial == 0)


def test_kernel_compiles_once_and_is_cached_on_disk(nb_kernel):
    """Whatever arrays the partition gets (read-only, strided, float32 positions), the kernel
    keeps the one signature warm_up compiled: no JIT inside a control tick."""
    region = PlanarRegion(place(U_SHAPE_B, np.eye(3), np.zeros(3)))
    pos = generators_in_box(region, 9, np.random.default_rng(3))
    pos_ro = pos.copy()
    pos_ro.setflags(write=False)
    for p in (pos, pos_ro, np.asfortranarray(pos), pos.astype(np.float32), pos[::-1]):
        partition_swarm(region, p, want_cells=False)
    assert len(nb_kernel.signatures) == 1
    assert type(nb_kernel._cache).__name__ == "FunctionCache"  # cache=True found a location
    assert jit.backend() == "numba"


@pytest.mark.parametrize("n", [10, 100])
def test_partition_falls_back_to_numpy_without_numba(monkeypatch, n):
    region = PlanarRegion(place(U_SHAPE_B, np.eye(3), np.zeros(3)))
    pos = generators_in_box(region, n, np.random.default_rng(5))
    expected = partition_swarm(region, pos, want_cells=False)
    monkeypatch.setitem(sys.modules, "numba", None)  # `import numba` raises ImportError
    for module in ("_small_nb", "_general_nb", "_nb_cache"):
        monkeypatch.delitem(sys.modules, f"gcs_swarm.geometry.{module}", raising=False)
    monkeypatch.setattr(jit, "_state", {})
    assert jit.backend() == "numpy"
    assert warm_up() >= 0.0
    got = partition_swarm(region, pos, want_cells=False)
    np.testing.assert_allclose(got.mass, expected.mass, rtol=0, atol=1e-12 * region.area_m2)
    np.testing.assert_allclose(got.centroid_b, expected.centroid_b, rtol=0,
                               atol=1e-12 * region.scale_m)
    np.testing.assert_array_equal(got.neighbour_pairs, expected.neighbour_pairs)
