"""The small-swarm kernel (dense all-pairs, no sorting) agrees with the general boundary
integration (`moments`) on random convex and non-convex regions."""

from __future__ import annotations

import numpy as np
import pytest
from geom_strategies import U_SHAPE_B, generators_in_box, place, regions
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_swarm.geometry.clip import exact_cells
from gcs_swarm.geometry.moments import cell_moments
from gcs_swarm.geometry.pairs import SMALL_N, voronoi_edges
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.small import SmallRegion, small_cell_moments


def _both(region: PlanarRegion, pts_b: np.ndarray):
    small = small_cell_moments(SmallRegion(region.polygon_b), pts_b)
    general = cell_moments(region.polygon_b, pts_b, voronoi_edges(pts_b), 0.0)
    return small, general


def _assert_agree(region: PlanarRegion, pts_b: np.ndarray) -> None:
    (mass, moment, edge_len, _), (mass_g, moment_g, _) = _both(region, pts_b)
    area, size = region.area_m2, region.scale_m
    np.testing.assert_allclose(mass, mass_g, rtol=0, atol=1e-9 * area)
    # centroids (generator + moment / mass) agree to 1e-9 of the region size, plus the
    # rounding a moment divided by a small mass brings: float64 moments carry ~1e-12 of
    # area x size (thousands of ulps summed over a cell's edges), so a cell holding a
    # fraction f of the area has its centroid good to ~1e-12 x size / f
    full = mass_g > 1e-9 * area
    tol = 1e-9 * size + 1e-12 * size * area / mass_g[full]
    err = np.abs(moment[full] / mass[full, None] - moment_g[full] / mass_g[full, None])
    assert np.all(err <= tol[:, None]), (err.max(), mass_g[full] / area)
    np.testing.assert_allclose(mass.sum(), area, rtol=1e-9)
    assert np.all(edge_len >= 0.0)


@settings(max_examples=300, deadline=None)
@given(regions(), st.integers(2, SMALL_N), st.integers(0, 2**32 - 1))
def test_small_kernel_matches_general_path(region, n, seed):
    pts_b = region.project_b(generators_in_box(region, n, np.random.default_rng(seed)))
    _assert_agree(region, pts_b)


@pytest.mark.parametrize("top_y", [7.5, 7.4, 7.0])
def test_small_kernel_on_grid_generators_with_bisectors_along_outline_edges(top_y):
    """A grid in the U: bisectors x = 2.5, 7.5 run along the notch walls and y = 5 along the
    notch floor (top_y = 7.5). Each such piece must be counted once; masses and centroids
    match an independent overlay of the bisector half-planes."""
    region = PlanarRegion(place(U_SHAPE_B, np.eye(3), np.zeros(3)))
    gx, gy = np.meshgrid([1.25, 3.75, 6.25, 8.75], [2.5, top_y])
    pts_b = np.column_stack([gx.ravel(), gy.ravel()])
    mass, moment, _, _ = small_cell_moments(SmallRegion(region.polygon_b), pts_b)
    geoms = exact_cells(region.polygon_b, pts_b)
    np.testing.assert_allclose(mass, [g.area for g in geoms], rtol=0, atol=1e-9)
    for k, g in enumerate(geoms):
        if g.area > 1e-9:
            np.testing.assert_allclose(pts_b[k] + moment[k] / mass[k], g.centroid.coords[0],
                                       atol=1e-9)
