"""A square camera footprint turned with the commanded heading, against shapely's rotated
polygons (the oracle)."""

from __future__ import annotations

import math

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import affinity

from gcs_swarm.coverage.coverage import square_covered_mask


@settings(max_examples=60, deadline=None)
@given(angle_deg=st.floats(-180.0, 180.0), half_m=st.floats(0.5, 3.0),
       seed=st.integers(0, 2**16))
def test_square_footprint_is_shapelys_rotated_square(angle_deg, half_m, seed) -> None:
    rng = np.random.default_rng(seed)
    sensors = rng.uniform(-10.0, 10.0, size=(4, 2))
    targets = rng.uniform(-14.0, 14.0, size=(400, 2))
    got = square_covered_mask(targets, sensors, half_m, math.radians(angle_deg))
    squares = shapely.union_all([
        affinity.rotate(shapely.box(x - half_m, y - half_m, x + half_m, y + half_m),
                        angle_deg, origin=(x, y)) for x, y in sensors])
    inside = shapely.contains_xy(squares, targets[:, 0], targets[:, 1])
    # points within 1e-9 m of an edge may go either way (float rounding of the rotation)
    near_edge = shapely.distance(squares.boundary, shapely.points(targets)) < 1e-9
    assert np.array_equal(got[~near_edge], inside[~near_edge])


def test_a_45_degree_heading_covers_the_diamond_not_the_corners() -> None:
    sensor = np.array([[0.0, 0.0]])
    half = 1.0
    # north-up the corner (0.9, 0.9) is seen; turned 45 degrees it is outside (|p| > 1),
    # while (0, 1.3) on the diagonal of the turned square (half-diagonal 1.41) is inside
    pts = np.array([[0.9, 0.9], [0.0, 1.3]])
    assert square_covered_mask(pts, sensor, half).tolist() == [True, False]
    assert square_covered_mask(pts, sensor, half, math.radians(45.0)).tolist() == [False, True]
    # a square repeats every 90 degrees
    assert square_covered_mask(pts, sensor, half, math.radians(90.0)).tolist() == [True, False]
