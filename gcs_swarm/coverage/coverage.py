"""How much of a task's target a team's sensors covered (summary.json's coverage_fraction)."""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from gcs_swarm.geometry.region import PlanarRegion


def covered_mask(
    targets_m: ArrayLike, sensor_pos_m: ArrayLike, radius_m: float, *, p: float = 2.0
) -> np.ndarray:
    """(K,) bool: target points within radius_m of any sensor position (p = inf: a square)."""
    targets = np.asarray(targets_m, dtype=float)
    sensors = np.asarray(sensor_pos_m, dtype=float)
    if len(targets) == 0:
        return np.zeros(0, dtype=bool)
    if len(sensors) == 0:
        return np.zeros(len(targets), dtype=bool)
    dist, _ = cKDTree(sensors).query(targets, k=1, p=p, distance_upper_bound=radius_m * (1 + 1e-12))
    return np.asarray(np.isfinite(dist))


def square_covered_mask(targets_xy: ArrayLike, sensor_xy: ArrayLike, half_width_m: float,
                        angle_rad: float = 0.0) -> np.ndarray:
    """(K,) bool: ground targets inside a square footprint of ``half_width_m`` centred on some
    sensor and turned ``angle_rad`` counter-clockwise from north-up (a camera yawed that way;
    a square repeats every 90 degrees)."""
    targets = np.asarray(targets_xy, dtype=float)[:, :2]
    sensors = np.asarray(sensor_xy, dtype=float)[:, :2]
    a = float(angle_rad) % (np.pi / 2)
    if a > 1e-12:  # into the footprint's own axes: rotate everything by -a
        c, s = np.cos(a), np.sin(a)
        rot = np.array([[c, s], [-s, c]])  # row vectors @ rot.T = R(-a) p
        targets, sensors = targets @ rot.T, sensors @ rot.T
    return covered_mask(targets, sensors, half_width_m, p=np.inf)


def region_samples(region: PlanarRegion, spacing_m: float) -> np.ndarray:
    """Grid points (K, 3) inside a planar region at the given spacing (cell centres)."""
    poly = region.polygon_b
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    uu, vv = np.meshgrid(
        np.arange(lo[0] + spacing_m / 2, hi[0], spacing_m),
        np.arange(lo[1] + spacing_m / 2, hi[1], spacing_m),
    )
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    inside = shapely.contains_xy(shapely.Polygon(poly), uv[:, 0], uv[:, 1])
    return region.to_world(uv[inside])


def ground_samples(field_m: ArrayLike, spacing_m: float) -> np.ndarray:
    """Grid points (K, 2) inside a ground polygon (x, y), for footprint coverage."""
    field = np.asarray(field_m, dtype=float)[:, :2]
    lo, hi = field.min(axis=0), field.max(axis=0)
    xx, yy = np.meshgrid(
        np.arange(lo[0] + spacing_m / 2, hi[0], spacing_m),
        np.arange(lo[1] + spacing_m / 2, hi[1], spacing_m),
    )
    xy = np.column_stack([xx.ravel(), yy.ravel()])
    inside = shapely.contains_xy(shapely.Polygon(field), xy[:, 0], xy[:, 1])
    return xy[inside]
