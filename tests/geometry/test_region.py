"""PlanarRegion: frame {B} per eq. 12-13, transforms, validation of bad outlines."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from geom_strategies import L_SHAPE_B, U_SHAPE_B, place, regions
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gcs_swarm.errors import GeometryError
from gcs_swarm.geometry.region import PlanarRegion

BARRIER = [[20, 0, 0], [20, 10, 0], [20, 10, 10], [20, 0, 10]]  # paper case 1-2: x = 20


def test_barrier_frame_follows_eq_12():
    region = PlanarRegion(BARRIER)
    a1, a2, a3, origin = (region.T_world_from_b[:3, k] for k in range(4))
    np.testing.assert_allclose(origin, [20, 0, 0])
    np.testing.assert_allclose(a1, [0, 1, 0])  # along e2 - e1
    np.testing.assert_allclose(a2, [0, 0, 1])  # towards el, orthogonal to a1
    np.testing.assert_allclose(a3, [1, 0, 0])
    np.testing.assert_allclose(region.normal, [1, 0, 0])
    np.testing.assert_allclose(region.polygon_b, [[0, 0], [10, 0], [10, 10], [0, 10]])
    assert region.area_m2 == pytest.approx(100.0)
    np.testing.assert_allclose(region.T_b_from_world @ region.T_world_from_b, np.eye(4))
    # S1-S2: a vehicle at (3, 4, 5) projects to (y, z) = (4, 5), 17 m in front of the plane
    np.testing.assert_allclose(region.to_b([[3, 4, 5]]), [[4, 5, -17]])
    np.testing.assert_allclose(region.project_b([[3, 4, 5]]), [[4, 5]])
    np.testing.assert_allclose(region.to_world([[4, 5]]), [[20, 4, 5]])


@settings(max_examples=200, deadline=None)
@given(regions(), st.integers(0, 2**32 - 1))
def test_transforms_round_trip(region, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-200, 200, (20, 3))
    back = region.to_world(region.to_b(pos))
    np.testing.assert_allclose(back, pos, rtol=0, atol=1e-12 * 400)
    homog = np.column_stack([pos, np.ones(len(pos))])
    np.testing.assert_allclose((region.T_b_from_world @ homog.T).T[:, :3], region.to_b(pos),
                               atol=1e-12 * 400)
    # rotation to 1e-12; the translation to 1e-12 relative to the region's distance from
    # the world origin (its frame's translation is that big)
    scale = 1.0 + float(np.linalg.norm(region.T_world_from_b[:3, 3]))
    np.testing.assert_allclose(region.T_world_from_b @ region.T_b_from_world, np.eye(4),
                               atol=1e-12 * scale)
    # the outline maps back onto the vertices, which lie in the plane z̄ = 0
    np.testing.assert_allclose(np.abs(region.to_b(region.vertices_m)[:, 2]), 0, atol=1e-9)
    assert shapely.Polygon(region.polygon_b).exterior.is_ccw
    assert region.area_m2 == pytest.approx(shapely.Polygon(region.polygon_b).area, rel=1e-12)


def test_clockwise_outline_is_normalised_keeping_e1_first():
    # el = (0, -3) lies on the far side of e1 e2 for this non-convex outline: clockwise in {B}
    outline = np.array([[0, 0], [4, 0], [4, -3], [2, -1], [0, -3]], float)[::-1]
    region = PlanarRegion(place(outline, np.eye(3), np.zeros(3)))
    assert shapely.Polygon(region.polygon_b).exterior.is_ccw
    np.testing.assert_allclose(region.polygon_b[0], [0, 0])
    assert region.area_m2 == pytest.approx(shapely.Polygon(outline).area)


def test_from_b_polygon_keeps_the_given_frame():
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_matrix()
    T[:3, 3] = [1, 2, 3]
    region = PlanarRegion.from_b_polygon(shapely.Polygon(U_SHAPE_B), T)
    np.testing.assert_allclose(region.T_world_from_b, T)
    assert region.area_m2 == pytest.approx(75.0)
    np.testing.assert_allclose(region.to_world(U_SHAPE_B), region.vertices_m)


def test_translated_moves_the_frame_and_keeps_the_outline():
    region = PlanarRegion(BARRIER).translated([1.5, 0, 0])
    np.testing.assert_allclose(region.vertices_m[:, 0], 21.5)
    np.testing.assert_allclose(region.polygon_b, [[0, 0], [10, 0], [10, 10], [0, 10]])
    np.testing.assert_allclose(region.project_b([[0, 4, 5]]), [[4, 5]])


@settings(max_examples=100, deadline=None)
@given(regions(), st.integers(0, 2**32 - 1))
def test_translated_shares_the_outline_and_equals_a_region_built_at_the_new_place(region,
                                                                                  seed):
    """translated copies what only depends on the outline and axes and recomputes the rest:
    every attribute has the bits of the region built from the moved origin and vertices with
    the same axes and outline (what it used to build every tick)."""
    off = np.random.default_rng(seed).uniform(-100.0, 100.0, 3)
    moved = region.translated(off)
    built = PlanarRegion.__new__(PlanarRegion)
    built._init_parts(region.vertices_m + off, region.polygon_b, region._rot,
                      region._origin + off, region.area_m2, region.outline_cache)
    assert vars(moved).keys() == vars(built).keys()
    for name, value in vars(built).items():
        got = getattr(moved, name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(got, value, err_msg=name)
            assert not got.flags.writeable or name.startswith("_edge"), name
        else:
            assert got == value or got is value, name
    assert moved.outline_cache is region.outline_cache
    np.testing.assert_array_equal(region.vertices_m + off, moved.vertices_m)


def test_contains_and_nearest_point_on_the_u_shape():
    region = PlanarRegion(place(U_SHAPE_B, np.eye(3), np.zeros(3)))
    pts = np.array([[5, 2], [5, 7], [1, 9], [12, 5], [2.5, 7]])
    assert region.contains_b(pts).tolist() == [True, False, True, False, True]
    near = region.nearest_point_b(pts)
    np.testing.assert_allclose(near, [[5, 2], [5, 5], [1, 9], [10, 5], [2.5, 7]])


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0.3], [0, 1, 0]],
         "not coplanar: vertex e3 is 0.3 m off the plane of e1, e2, e4"),
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0]], "vertex e4 repeats vertex e1"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [0, 2, 0]], "e4 repeats vertex e2"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], "self-intersecting"),
        ([[0, 0, 0], [1, 0, 0]], "at least 3 vertices, got 2"),
        ([[0, 0, 0], [1, 1, 1], [2, 2, 2]], "collinear"),
        ([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], "collinear"),
        ([[0, 0], [1, 0], [0, 1]], "(l, 3) array"),
        ([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], "finite"),
    ],
)
def test_invalid_regions_raise_clear_geometry_errors(vertices, message):
    with pytest.raises(GeometryError, match=message.replace("(", r"\(").replace(")", r"\)")):
        PlanarRegion(vertices)


def test_geometry_error_is_a_value_error():
    with pytest.raises(ValueError):
        PlanarRegion([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])


def test_l_shape_region_area():
    region = PlanarRegion(place(L_SHAPE_B, np.eye(3), np.zeros(3)))
    assert region.area_m2 == pytest.approx(6.0)
