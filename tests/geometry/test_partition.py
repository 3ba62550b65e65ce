"""Bounded Voronoi partition: it tiles the region, agrees between entry points, handles
degenerate swarms, and gives the closed-form centroids of known polygons."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from geom_strategies import L_SHAPE_B, U_SHAPE_B, generators_in_box, place, regions
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_swarm.geometry.clip import exact_cells
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import cell_of_vehicle, partition_swarm, polygon_mass_centroid

SETTINGS = settings(max_examples=200, deadline=None)


def ring_moments(ring: np.ndarray) -> tuple[float, np.ndarray]:
    """Mass and centroid a cell ring stands for (signed shoelace: bridges and notch passes
    cancel), or (0, nan) for an empty ring."""
    if len(ring) < 3:
        return 0.0, np.full(2, np.nan)
    return polygon_mass_centroid(ring)


def assert_partition(region: PlanarRegion, part, *, check_generators: bool = True) -> None:
    """The cells tile the region: areas sum to its area, masses and centroids match an
    independent overlay of the bisector half-planes, the rings agree, generator in own cell."""
    n = len(part.mass)
    assert part.mass.sum() == pytest.approx(region.area_m2, rel=1e-9)
    assert np.all(part.mass >= 0.0)
    geoms = exact_cells(region.polygon_b, part.projected_b)
    tol_a, tol_l = 1e-7 * region.area_m2, 1e-7 * region.scale_m
    for k, g in enumerate(geoms):
        assert g.area == pytest.approx(part.mass[k], rel=1e-7, abs=tol_a)
        ring_mass, ring_centroid = ring_moments(part.cell_vertices_b[k])
        assert ring_mass == pytest.approx(part.mass[k], rel=1e-9, abs=1e-9 * region.area_m2)
        if g.area > tol_a:
            centroid = np.array(g.centroid.coords[0])
            np.testing.assert_allclose(part.centroid_b[k], centroid, atol=tol_l * 10)
            np.testing.assert_allclose(ring_centroid, centroid, atol=tol_l * 10)
    if check_generators:
        inside = region.contains_b(part.projected_b)
        for k in np.nonzero(inside)[0]:
            assert geoms[k].distance(shapely.Point(part.projected_b[k])) <= 1e-9 * region.scale_m
    assert len(part.centroid_world_m) == n


@SETTINGS
@given(regions(), st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_cells_partition_the_region(region, n, seed):
    pos = generators_in_box(region, n, np.random.default_rng(seed))
    part = partition_swarm(region, pos)
    assert_partition(region, part)
    # centroids of non-empty cells lie in the region's plane and match the cell rings
    full = part.mass > 0
    for k in np.nonzero(full)[0]:
        mass, cen = polygon_mass_centroid(part.cell_vertices_b[k])
        assert mass == pytest.approx(part.mass[k], rel=1e-8, abs=1e-12 * region.area_m2)
        np.testing.assert_allclose(cen, part.centroid_b[k], atol=1e-7 * region.scale_m)
    np.testing.assert_allclose(region.to_b(part.centroid_world_m)[:, 2], 0,
                               atol=1e-9 * (1 + np.abs(region.vertices_m).max()))
    # want_cells=False is the same computation without rings
    fast = partition_swarm(region, pos, want_cells=False)
    assert fast.cell_vertices_b == []
    np.testing.assert_array_equal(fast.mass, part.mass)
    np.testing.assert_array_equal(fast.centroid_b, part.centroid_b)


@SETTINGS
@given(regions(), st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_per_vehicle_and_whole_swarm_agree(region, n, seed):
    pos = generators_in_box(region, n, np.random.default_rng(seed))
    part = partition_swarm(region, pos)
    reach = 10.0 * (region.scale_m + np.ptp(pos, axis=0).max())
    for i in range(n):
        cell, mass, cen_b, cen_m = cell_of_vehicle(region, i, pos, reach)
        assert mass == pytest.approx(part.mass[i], rel=1e-9, abs=1e-9 * region.area_m2)
        np.testing.assert_allclose(cen_b, part.centroid_b[i], rtol=0, atol=1e-9 * region.scale_m)
        np.testing.assert_allclose(cen_m, part.centroid_world_m[i], rtol=0,
                                   atol=1e-9 * (region.scale_m + np.abs(pos).max()))
        ring_mass, ring_centroid = ring_moments(cell)
        assert ring_mass == pytest.approx(part.mass[i], rel=1e-9, abs=1e-9 * region.area_m2)
        if ring_mass > 1e-9 * region.area_m2:
            np.testing.assert_allclose(ring_centroid, part.centroid_b[i],
                                       atol=1e-7 * region.scale_m)


@SETTINGS
@given(st.sampled_from(["rect", "u"]), st.integers(8, 60), st.floats(0.05, 0.8),
       st.integers(0, 2**32 - 1))
def test_limited_range_cell_is_a_superset_then_equal(shape, n, frac, seed):
    """With r_c < swarm size the local cell contains the swarm cell. Rule tested for a convex
    region with the vehicles in its plane and inside it: the local cell equals the swarm cell
    once r_c >= 2 R_i, R_i the farthest vertex of the swarm cell from the vehicle (a non-convex
    region needs more: a cell can reach around a notch)."""
    rng = np.random.default_rng(seed)
    outline = U_SHAPE_B if shape == "u" else np.array([[0, 0], [10, 0], [10, 6], [0, 6.0]])
    region = PlanarRegion(place(outline, np.eye(3), np.zeros(3)))
    pos = generators_in_box(region, n, rng, margin=0.0, off_plane_m=0.0)
    part = partition_swarm(region, pos)
    r_c = frac * region.scale_m
    sample = rng.choice(n, size=min(n, 6), replace=False)  # the overlays are O(n^2): sample
    swarm_cells = dict(zip(sample, exact_cells(region.polygon_b, part.projected_b, sample),
                           strict=True))
    for i in sample:
        cell, mass, *_ = cell_of_vehicle(region, i, pos, r_c)
        heard = np.flatnonzero(np.linalg.norm(pos - pos[i], axis=1) <= r_c)  # eq. 2, incl. i
        me = np.flatnonzero(heard == i)
        local = exact_cells(region.polygon_b, part.projected_b[heard], me)[0]
        assert mass == pytest.approx(local.area, rel=1e-7, abs=1e-9 * region.area_m2)
        assert ring_moments(cell)[0] == pytest.approx(mass, rel=1e-9, abs=1e-9)
        assert shapely.difference(swarm_cells[i], local, grid_size=1e-9).area <= 1e-7
        assert mass >= part.mass[i] - 1e-9 * region.area_m2
        ring = part.cell_vertices_b[i]
        if shape == "rect" and len(ring):
            r_i = np.linalg.norm(ring - part.projected_b[i], axis=1).max()
            _, mass_2r, cen_2r, _ = cell_of_vehicle(region, i, pos, 2.0 * r_i * (1 + 1e-9))
            assert mass_2r == pytest.approx(part.mass[i], rel=1e-9)
            np.testing.assert_allclose(cen_2r, part.centroid_b[i], atol=1e-9 * region.scale_m)


# --- degenerate swarms ----------------------------------------------------------------------

RECT = PlanarRegion([[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]])
U_REGION = PlanarRegion([[10.0, y, z] for y, z in U_SHAPE_B])


@pytest.mark.parametrize("region", [RECT, U_REGION], ids=["rect", "u"])
def test_one_vehicle_owns_the_whole_region(region):
    part = partition_swarm(region, [[3.0, 1.0, 2.0]])
    assert part.mass[0] == pytest.approx(region.area_m2)
    _, expected = polygon_mass_centroid(region.polygon_b)
    np.testing.assert_allclose(part.centroid_b[0], expected)
    _, mass, cen, _ = cell_of_vehicle(region, 0, [[3.0, 1.0, 2.0]], 5.0)
    assert mass == pytest.approx(region.area_m2)
    np.testing.assert_allclose(cen, expected)


def test_two_vehicles_split_the_rectangle_along_their_bisector():
    part = partition_swarm(RECT, [[0, 2, 5], [7, 8, 5]])  # projections (2, 5) and (8, 5)
    np.testing.assert_allclose(part.mass, [50, 50])
    np.testing.assert_allclose(part.centroid_b, [[2.5, 5], [7.5, 5]])
    np.testing.assert_allclose(part.centroid_world_m, [[20, 2.5, 5], [20, 7.5, 5]])
    assert [nb.tolist() for nb in part.neighbours] == [[1], [0]]
    assert_partition(RECT, part)


@pytest.mark.parametrize("n", [3, 7, 12, 13, 40, 200])
def test_collinear_projections_give_strips(n):
    y = np.sort(np.random.default_rng(n).uniform(0, 10, n))
    pos = np.column_stack([np.full(n, 3.0), y, np.full(n, 4.0)])  # all at z = 4
    part = partition_swarm(RECT, pos)
    edges = np.concatenate([[0], 0.5 * (y[1:] + y[:-1]), [10]])
    np.testing.assert_allclose(part.mass, 10 * np.diff(edges), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(part.centroid_b[:, 0], 0.5 * (edges[1:] + edges[:-1]))
    np.testing.assert_allclose(part.centroid_b[:, 1], 5.0)
    assert_partition(RECT, part)


@pytest.mark.parametrize("n_stack", [2, 3, 5])
@pytest.mark.parametrize("n_other", [0, 4, 30])
def test_coincident_projections_are_spread_deterministically(n_stack, n_other):
    rng = np.random.default_rng(n_stack * 100 + n_other)
    stack = np.column_stack([np.arange(n_stack) * 1.0, np.full(n_stack, 4.0),
                             np.full(n_stack, 6.0)])  # same (y, z): Assumption 5 violated
    others = np.column_stack([rng.uniform(0, 5, n_other), rng.uniform(0, 10, (n_other, 2))])
    pos = np.vstack([others, stack])
    part = partition_swarm(RECT, pos)
    again = partition_swarm(RECT, pos)
    np.testing.assert_array_equal(part.centroid_b, again.centroid_b)
    assert np.all(part.mass[n_other:] > 0)
    assert len(np.unique(np.round(part.projected_b, 12), axis=0)) == len(pos)
    np.testing.assert_allclose(part.projected_b[n_other:], [[4.0, 6.0]] * n_stack, atol=1e-3)
    assert_partition(RECT, part)
    for i in range(len(pos)):  # an agent that hears the whole stack computes the same cell
        _, mass, cen, _ = cell_of_vehicle(RECT, i, pos, 100.0)
        assert mass == pytest.approx(part.mass[i], rel=1e-9, abs=1e-9 * RECT.area_m2)
        np.testing.assert_allclose(cen, part.centroid_b[i], atol=1e-9 * RECT.scale_m)


def test_coincident_projections_at_a_corner_keep_non_empty_cells():
    pos = [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [9.0, 0.0, 0.0], [1.0, 7.0, 7.0]]
    part = partition_swarm(RECT, pos)
    assert np.all(part.mass > 0)
    assert_partition(RECT, part)


def test_projections_outside_the_region():
    # one vehicle far outside next to a corner, one just outside an edge, two inside
    pos = [[0, -30, -30], [0, 5, 10.5], [0, 3, 3], [0, 7, 6]]
    part = partition_swarm(RECT, pos)
    assert_partition(RECT, part, check_generators=False)
    assert part.mass[0] == 0.0
    np.testing.assert_allclose(part.centroid_b[0], [0, 0])  # the region point nearest to it
    assert part.mass[1] > 0
    assert RECT.contains_b(part.centroid_b).all()


def test_every_vehicle_outside_on_one_side():
    pos = [[0, 5, -3], [0, 2, -1], [0, 8, -2]]
    part = partition_swarm(RECT, pos)
    assert_partition(RECT, part, check_generators=False)
    assert RECT.contains_b(part.centroid_b).all()


# --- centroids of known polygons (eq. 14 general) ----------------------------------------

@pytest.mark.parametrize(
    ("ring", "area", "centroid"),
    [
        ([[1, 2], [4, 2], [4, 7], [1, 7]], 15.0, [2.5, 4.5]),
        ([[0, 0], [6, 0], [0, 3]], 9.0, [2.0, 1.0]),
        (L_SHAPE_B, 6.0, [(4 * 2 + 2 * 0.5) / 6, (4 * 0.5 + 2 * 2) / 6]),
        (U_SHAPE_B, 75.0, [5.0, (50 * 2.5 + 25 * 7.5) / 75]),
        (U_SHAPE_B[::-1], 75.0, [5.0, (50 * 2.5 + 25 * 7.5) / 75]),
    ],
    ids=["rectangle", "triangle", "L", "U", "U-clockwise"],
)
def test_known_polygon_centroids(ring, area, centroid):
    mass, cen = polygon_mass_centroid(np.asarray(ring, float))
    assert mass == pytest.approx(area, rel=1e-12)
    np.testing.assert_allclose(cen, centroid, rtol=1e-12)
    region = PlanarRegion(place(np.asarray(ring, float), np.eye(3), np.zeros(3)))
    part = partition_swarm(region, [[0.5, 0.5, 2.0]])
    assert part.mass[0] == pytest.approx(area, rel=1e-12)
    np.testing.assert_allclose(part.centroid_b[0], region.to_b(
        np.column_stack([[centroid], [[0]]]))[0, :2], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 30), st.floats(0.1, 30), st.floats(-50, 50), st.floats(-50, 50))
def test_two_vehicles_halves_of_a_rectangle_anywhere(w, h, x0, y0):
    region = PlanarRegion.from_b_polygon([[x0, y0], [x0 + w, y0], [x0 + w, y0 + h],
                                          [x0, y0 + h]], np.eye(4))
    pos = [[x0 + w / 4, y0 + h / 2, 1.0], [x0 + 3 * w / 4, y0 + h / 2, -2.0]]
    part = partition_swarm(region, pos)
    np.testing.assert_allclose(part.mass, [w * h / 2] * 2, rtol=1e-9)
    np.testing.assert_allclose(part.centroid_b[:, 0], [x0 + w / 4, x0 + 3 * w / 4],
                               atol=1e-9 * (abs(x0) + w))
