"""Generators on regular grids whose bisectors run exactly along outline edges (the notch walls
and floor of the U, the inner corner of the L): every boundary piece is counted once, by both
the general boundary integration (`moments`, any n) and the whole-swarm entry point.

Each case is checked as given (exact ties in floating point) and in a random 3D pose (ties
broken by rounding, a few ulps either way), against an exact overlay of the bisector
half-planes."""

from __future__ import annotations

import numpy as np
import pytest
from geom_strategies import L_SHAPE_B, U_SHAPE_B, place
from scipy.spatial.transform import Rotation

from gcs_swarm.geometry.clip import exact_cells
from gcs_swarm.geometry.moments import cell_moments
from gcs_swarm.geometry.pairs import voronoi_edges
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import partition_swarm


def _grid(xs: list[float], ys: list[float]) -> np.ndarray:
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


_Q = [1.25, 3.75, 6.25, 8.75]  # U cell centres: bisectors x, y = 2.5, 5, 7.5
GRIDS = {
    # bisectors along both notch walls (x = 2.5, 7.5) and the notch floor (y = 5)
    "U 4x4": (U_SHAPE_B, _grid(_Q, _Q)),
    # walls, and one row on the notch's top edge line y = 7.5
    "U 4x4 rows 1 3 6 7.5": (U_SHAPE_B, _grid(_Q, [1.0, 3.0, 6.0, 7.5])),
    # walls, floor (y = 5), the outer top edges (y = 10) and the outer right edge (x = 10)
    "U 5x3": (U_SHAPE_B, _grid([*_Q, 11.25], [2.5, 7.5, 12.5])),
    # generators on the notch corners and walls, bisectors along floor and top edges
    "U 5x3 on the walls": (U_SHAPE_B, _grid([0.0, 2.5, 5.0, 7.5, 10.0], [2.5, 7.5, 12.5])),
    # bisectors x = 1 (inner wall), y = 1 (inner floor), on a 0.5 m lattice
    "L 8x6": (L_SHAPE_B, _grid(list(np.arange(0.25, 4.0, 0.5)), list(np.arange(0.25, 3, 0.5)))),
    # the same lines from a 1 m lattice with a column outside the region
    "L 5x4": (L_SHAPE_B, _grid([-0.5, 0.5, 1.5, 2.5, 3.5], [0.5, 1.5, 2.5, 3.5])),
}


def _posed(name: str, posed: bool) -> tuple[PlanarRegion, np.ndarray]:
    """The case's region and world generator positions, as given or in a fixed 3D pose."""
    outline, pts = GRIDS[name]
    if posed:
        rot = Rotation.from_euler("xyz", [0.3, 0.7, 1.1]).as_matrix()
        offset = np.array([3.0, -7.0, 11.0])
    else:
        rot, offset = np.eye(3), np.zeros(3)
    return PlanarRegion(place(outline, rot, offset)), place(pts, rot, offset)


def _assert_exact(region: PlanarRegion, pts_b: np.ndarray, mass: np.ndarray,
                  centroid_b: np.ndarray) -> None:
    assert abs(mass.sum() - region.area_m2) <= 1e-9
    geoms = exact_cells(region.polygon_b, pts_b)
    np.testing.assert_allclose(mass, [g.area for g in geoms], rtol=0, atol=1e-9)
    for k, g in enumerate(geoms):
        if g.area > 1e-9:
            np.testing.assert_allclose(centroid_b[k], g.centroid.coords[0], rtol=0, atol=1e-9)


@pytest.mark.parametrize("posed", [False, True], ids=["as given", "posed"])
@pytest.mark.parametrize("name", list(GRIDS))
def test_general_path_counts_bisectors_along_outline_edges_once(name, posed):
    region, pos = _posed(name, posed)
    pts_b = region.project_b(pos)
    mass, moment, _ = cell_moments(region.polygon_b, pts_b, voronoi_edges(pts_b), 0.0)
    _assert_exact(region, pts_b, mass, pts_b + moment / np.where(mass > 0, mass, 1.0)[:, None])


@pytest.mark.parametrize("posed", [False, True], ids=["as given", "posed"])
@pytest.mark.parametrize("name", list(GRIDS))
def test_whole_swarm_partition_of_grids(name, posed):
    region, pos = _posed(name, posed)
    part = partition_swarm(region, pos, want_cells=False)
    _assert_exact(region, part.projected_b, part.mass, part.centroid_b)


@pytest.mark.parametrize("name", ["U 4x4", "U 5x3", "L 5x4"])
def test_grid_subsets_on_the_small_path(name):
    """The first 12 (and 7) generators of a grid go through the small-swarm path."""
    region, pos = _posed(name, False)
    for n in (12, 7):
        part = partition_swarm(region, pos[:n], want_cells=False)
        _assert_exact(region, part.projected_b, part.mass, part.centroid_b)
