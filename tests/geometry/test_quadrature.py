"""Density-weighted mass and centroid (quadrature) against closed-form integrals."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_swarm.geometry.quadrature import RULE_DEGREE, polygon_mass_centroid
from gcs_swarm.geometry.region import PlanarRegion
from gcs_swarm.geometry.voronoi import cell_of_vehicle, partition_swarm

RECT = np.array([[0, 0], [3, 0], [3, 2], [0, 2]], float)


def test_linear_density_over_a_rectangle():
    # phi = 1 + x: mass = int_0^3 int_0^2 (1 + x) = 2 (3 + 4.5) = 15
    # first moment x: 2 int_0^3 x (1 + x) = 2 (4.5 + 9) = 27; y: int (1 + x) y = 7.5 * 2
    mass, cen = polygon_mass_centroid(RECT, lambda q: 1.0 + q[:, 0])
    assert mass == pytest.approx(15.0, rel=1e-13)
    np.testing.assert_allclose(cen, [27 / 15, 1.0], rtol=1e-13)


def test_quadratic_density_over_a_triangle():
    # triangle (0,0), (1,0), (0,1), phi = x^2 + y: int x^2 = 1/12, int y = 1/6 -> mass 1/4
    # int x (x^2 + y) = 1/20 + 1/24; int y (x^2 + y) = 1/60 + 1/12
    tri = np.array([[0, 0], [1, 0], [0, 1]], float)
    mass, cen = polygon_mass_centroid(tri, lambda q: q[:, 0] ** 2 + q[:, 1])
    assert mass == pytest.approx(0.25, rel=1e-13)
    np.testing.assert_allclose(cen, [(1 / 20 + 1 / 24) / 0.25, (1 / 60 + 1 / 12) / 0.25],
                               rtol=1e-12)


def test_rule_degree_five_is_exact_on_a_non_convex_ring():
    assert RULE_DEGREE == 5
    u_ring = np.array([[0, 0], [10, 0], [10, 10], [7.5, 10], [7.5, 5], [2.5, 5], [2.5, 10],
                       [0, 10]], float)
    phi = lambda q: 1 + q[:, 0] ** 4 / 1e4  # noqa: E731 (degree 4: moments of degree 5)
    rects = [(0, 10, 0, 5), (0, 2.5, 5, 10), (7.5, 10, 5, 10)]
    mass = sum((y1 - y0) * ((x1 - x0) + (x1**5 - x0**5) / 5e4) for x0, x1, y0, y1 in rects)
    mom_x = sum((y1 - y0) * ((x1**2 - x0**2) / 2 + (x1**6 - x0**6) / 6e4)
                for x0, x1, y0, y1 in rects)
    got_mass, got_cen = polygon_mass_centroid(u_ring, phi)
    assert got_mass == pytest.approx(mass, rel=1e-12)
    assert got_cen[0] == pytest.approx(mom_x / mass, rel=1e-12)


def test_subdivision_converges_for_a_smooth_non_polynomial_density():
    phi = lambda q: np.exp(q[:, 0])  # noqa: E731
    exact = 2 * (np.exp(3) - 1)
    err = [abs(polygon_mass_centroid(RECT, phi, s)[0] - exact) for s in (1, 2, 4)]
    assert err[2] < err[1] < err[0] < 1e-2


def test_density_partition_weights_cells_and_matches_per_vehicle():
    region = PlanarRegion([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]])
    pos = np.array([[2, 5, 1], [8, 5, 1]], float)
    phi = lambda q: 1 + q[:, 0]  # noqa: E731
    part = partition_swarm(region, pos, density=phi)
    # left half: int_0^5 (1 + x) * 10 = 175, centroid x = 10 int x(1+x) / 175
    assert part.mass[0] == pytest.approx(175.0, rel=1e-12)
    assert part.mass[1] == pytest.approx(10 * (5 + (100 - 25) / 2), rel=1e-12)
    assert part.centroid_b[0, 0] == pytest.approx(10 * (12.5 + 125 / 3) / 175, rel=1e-12)
    for i in range(2):
        _, mass, cen, _ = cell_of_vehicle(region, i, pos, 100.0, density=phi)
        assert mass == pytest.approx(part.mass[i], rel=1e-12)
        np.testing.assert_allclose(cen, part.centroid_b[i], rtol=1e-12)
