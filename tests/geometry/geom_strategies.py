"""Hypothesis strategies for geometry tests: regions in random 3D poses, generator sets."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gcs_swarm.geometry.region import PlanarRegion

U_SHAPE_B = np.array(
    [[0, 0], [10, 0], [10, 10], [7.5, 10], [7.5, 5], [2.5, 5], [2.5, 10], [0, 10]], float
)
L_SHAPE_B = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], float)


def place(outline_b: np.ndarray, rot: np.ndarray, offset_m: np.ndarray) -> np.ndarray:
    """Outline (k, 2) put into 3D: z = 0, rotated, then translated."""
    pts = np.column_stack([outline_b, np.zeros(len(outline_b))])
    return pts @ rot.T + offset_m


@st.composite
def outlines(draw: st.DrawFn) -> np.ndarray:
    """Convex polygons, U- and L-shapes and star-shaped non-convex polygons, in metres."""
    kind = draw(st.sampled_from(["convex", "u", "l", "star"]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    size = draw(st.floats(0.5, 50.0))
    if kind == "u":
        base = U_SHAPE_B
    elif kind == "l":
        base = L_SHAPE_B
    else:
        k = int(rng.integers(3, 12))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        while np.max(np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))) > 0.9 * np.pi or (
            np.min(np.diff(ang)) < 0.05
        ):
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        radius = np.ones(k) if kind == "convex" else rng.uniform(0.3, 1.0, k)
        base = np.column_stack([radius * np.cos(ang), radius * np.sin(ang)])
    outline = base * size / np.ptp(base, axis=0).max()
    if draw(st.booleans()):
        outline = outline[::-1]  # clockwise input must work too
    shift = int(rng.integers(0, len(outline)))
    return np.roll(outline, shift, axis=0)


@st.composite
def regions(draw: st.DrawFn) -> PlanarRegion:
    """A region from `outlines` in a random rotation and translation."""
    outline = draw(outlines())
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    rot = Rotation.random(random_state=seed).as_matrix()
    return PlanarRegion(place(outline, rot, rng.uniform(-100, 100, 3)))


def generators_in_box(region: PlanarRegion, n: int, rng: np.random.Generator,
                      margin: float = 0.2, off_plane_m: float = 3.0) -> np.ndarray:
    """n world positions whose projections are uniform on the region's bounding box (plus a
    margin, so some fall outside), off the plane by up to off_plane_m."""
    lo, hi = region.polygon_b.min(axis=0), region.polygon_b.max(axis=0)
    span = hi - lo
    pts_b = lo - margin * span + (1 + 2 * margin) * span * rng.random((n, 2))
    z = rng.uniform(-off_plane_m, off_plane_m, n)
    return region.to_world(np.column_stack([pts_b, z]))
