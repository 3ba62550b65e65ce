"""A planar polygon region placed anywhere in 3D (paper eq. 12-13).

The region is given by its vertices e1..el (l > 2) in the world frame (metres). Its frame {B}
follows eq. 12: origin O_B = e1, a1 along e2 - e1, a2 = h(a1, b) normalised with b pointing from
e1 towards el, a3 = a1 x a2 (the normal). Every Voronoi computation runs in {B}, where the
region is the 2D polygon `polygon_b` (x̄, ȳ) and a position's projection onto the plane is its
(x̄, ȳ) (steps S1-S2); S4 maps {B} points back with `to_world`.

Orientation: `polygon_b` is always counter-clockwise. For a convex outline eq. 12 gives that by
construction; a non-convex outline whose el lies on the far side of the line e1 e2 comes out
clockwise, and then `polygon_b` lists the vertices as e1, el, e(l-1), ..., e2 (same frame, same
origin, reversed order). If el lies on the line e1 e2 (a straight angle at e1), b is taken
from the last vertex off that line instead.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from gcs_swarm.errors import GeometryError

FloatArray = NDArray[np.float64]


def _readonly(arr: FloatArray) -> FloatArray:
    arr.setflags(write=False)
    return arr


def _readonly_int(arr: NDArray[np.intp]) -> NDArray[np.intp]:
    arr.setflags(write=False)
    return arr


def _signed_area(poly_b: FloatArray) -> float:
    x, y = poly_b[:, 0], poly_b[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def first_repeat(pts: FloatArray, tol: float, *, by_later: bool = False
                 ) -> tuple[int, int] | None:
    """Two vertices a < b at most ``tol`` apart, as (a, b): the first such pair in (a, b)
    order, or with ``by_later`` the smallest b and its nearest a; None when all are apart.
    O(n log n): a k-d tree's close pairs, never an (n, n) array of distances (a 40 000-vertex
    outline would need 35 GB)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    if len(pairs) == 0:
        return None
    pairs = np.sort(pairs, axis=1)
    if not by_later:
        a, b = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))[0]]
        return int(a), int(b)
    b = int(pairs[:, 1].min())
    cand = pairs[pairs[:, 1] == b, 0]
    gaps = np.linalg.norm(pts[cand] - pts[b], axis=1)
    return int(cand[int(np.argmin(gaps))]), b


def _check_simple(poly_b: FloatArray, tol_m: float) -> float:
    """Reject zero-area and self-intersecting outlines; return the signed area (m^2)."""
    poly = shapely.Polygon(poly_b)
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        raise GeometryError(f"region outline is self-intersecting or self-touching: {reason}")
    area = _signed_area(poly_b)
    extent = float(np.ptp(poly_b, axis=0).max())
    if abs(area) <= tol_m * max(extent, tol_m):
        raise GeometryError(
            f"region outline is degenerate: its vertices are collinear (area {abs(area):.3g} m^2)"
        )
    return area


class PlanarRegion:
    """A planar polygon placed anywhere in 3D, given by vertices e1..el (l > 2), eq. 12-13.

    Attributes (read-only arrays): `vertices_m` (l, 3) world metres; `polygon_b` (l, 2) the
    outline in {B}, counter-clockwise; `T_world_from_b` / `T_b_from_world` 4x4 homogeneous
    transforms (eq. 13's T_B^I and T_I^B); `normal` a3; `area_m2`.
    """

    vertices_m: FloatArray
    polygon_b: FloatArray
    T_world_from_b: FloatArray
    T_b_from_world: FloatArray
    normal: FloatArray
    area_m2: float

    def __init__(self, vertices_m: ArrayLike, *, planarity_tol_m: float = 1e-6) -> None:
        verts = np.array(vertices_m, dtype=np.float64)
        if verts.ndim != 2 or verts.shape[1] != 3:
            raise GeometryError(f"region vertices must be an (l, 3) array, got shape {verts.shape}")
        l = verts.shape[0]
        if l < 3:
            raise GeometryError(f"a region needs at least 3 vertices, got {l}")
        if not np.all(np.isfinite(verts)):
            raise GeometryError("region vertices must be finite numbers")
        tol = float(planarity_tol_m)
        repeat = first_repeat(verts, tol)
        if repeat is not None:
            a, b = repeat
            hint = " (do not repeat e1 to close the outline)" if a == 0 and b == l - 1 else ""
            raise GeometryError(f"region vertex e{b + 1} repeats vertex e{a + 1}{hint}")

        origin = verts[0]
        a1 = verts[1] - origin
        a1 /= np.linalg.norm(a1)
        a2 = np.zeros(3)
        b_index = -1
        for k in range(l - 1, 1, -1):  # eq. 12 uses el; fall back if el is on the line e1 e2
            b_vec = verts[k] - origin
            h = b_vec - np.dot(a1, b_vec) * a1
            if np.linalg.norm(h) > tol:
                a2 = h / np.linalg.norm(h)
                b_index = k
                break
        if b_index < 0:
            raise GeometryError("region outline is degenerate: all vertices are collinear")
        a3 = np.cross(a1, a2)
        rot = np.column_stack([a1, a2, a3])
        local = (verts - origin) @ rot
        off = np.abs(local[:, 2])
        worst = int(np.argmax(off))
        if off[worst] > tol:
            raise GeometryError(
                f"region vertices are not coplanar: vertex e{worst + 1} is {off[worst]:.3g} m off "
                f"the plane of e1, e2, e{b_index + 1} (tolerance {tol:g} m)"
            )
        poly_b = np.ascontiguousarray(local[:, :2])
        area = _check_simple(poly_b, tol)
        if area < 0.0:  # clockwise in {B}: keep e1 first, reverse the rest
            poly_b = np.vstack([poly_b[:1], poly_b[:0:-1]])
        self._init_parts(verts, poly_b, rot, origin, abs(area))

    @classmethod
    def from_b_polygon(cls, polygon_b: ArrayLike, T_world_from_b: ArrayLike) -> PlanarRegion:
        """A region given by its outline in a frame {B} (k, 2 metres, or a shapely Polygon).

        Unlike the constructor, the frame is taken as given (not rebuilt by eq. 12); its rotation
        block must be orthonormal and right-handed. Useful for cross-sections of volumes.
        """
        if isinstance(polygon_b, shapely.Polygon):
            if len(polygon_b.interiors):
                raise GeometryError("a region cannot have holes")
            poly = np.asarray(polygon_b.exterior.coords, dtype=np.float64)[:-1]
        else:
            poly = np.array(polygon_b, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[1] != 2:
            raise GeometryError(f"polygon_b must be a (k, 2) array, got shape {poly.shape}")
        if poly.shape[0] > 3 and np.allclose(poly[0], poly[-1]):
            poly = poly[:-1]  # accept a closed ring
        if poly.shape[0] < 3:
            raise GeometryError(f"a region needs at least 3 vertices, got {poly.shape[0]}")
        T = np.array(T_world_from_b, dtype=np.float64)
        if T.shape != (4, 4):
            raise GeometryError(f"T_world_from_b must be 4x4, got {T.shape}")
        rot, origin = T[:3, :3], T[:3, 3]
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise GeometryError("T_world_from_b's rotation block is not a proper rotation")
        repeat = first_repeat(poly, 1e-9)
        if repeat is not None:
            raise GeometryError(f"polygon vertex {repeat[1]} repeats vertex {repeat[0]}")
        area = _check_simple(poly, 1e-9)
        if area < 0.0:
            poly = poly[::-1].copy()
        obj = cls.__new__(cls)
        verts = origin + np.column_stack([poly, np.zeros(len(poly))]) @ rot.T
        obj._init_parts(verts, np.ascontiguousarray(poly), rot.copy(), origin.copy(), abs(area))
        return obj

    def _init_parts(
        self, verts: FloatArray, poly_b: FloatArray, rot: FloatArray, origin: FloatArray,
        area_m2: float, outline_cache: dict[str, object] | None = None,
    ) -> None:
        # per-outline constants of the partition code, shared by translated copies
        self.outline_cache: dict[str, object] = {} if outline_cache is None else outline_cache
        self._rot = _readonly(rot)
        self._rot2 = _readonly(np.ascontiguousarray(rot[:, :2]))
        self._rot2_t = _readonly(np.ascontiguousarray(rot[:, :2].T))
        self._origin = _readonly(origin)
        self.vertices_m = _readonly(verts)
        self.polygon_b = _readonly(poly_b)
        T = np.eye(4)
        T[:3, :3] = rot
        T[:3, 3] = origin
        Ti = np.eye(4)
        Ti[:3, :3] = rot.T
        Ti[:3, 3] = -rot.T @ origin
        self.T_world_from_b = _readonly(T)
        self.T_b_from_world = _readonly(Ti)
        self.normal = _readonly(rot[:, 2].copy())
        self.area_m2 = float(area_m2)
        self.next_vertex = _readonly_int(np.roll(np.arange(len(poly_b)), -1))
        self._edge_start = poly_b
        self._edge_vec = np.roll(poly_b, -1, axis=0) - poly_b
        self._edge_len2 = np.einsum("ij,ij->i", self._edge_vec, self._edge_vec)
        self.scale_m = float(np.ptp(poly_b, axis=0).max())  # largest bounding-box side in {B}

    def __repr__(self) -> str:
        return f"PlanarRegion({len(self.polygon_b)} vertices, area {self.area_m2:.6g} m^2)"

    # --- frame transforms (S1, S2, S4) ---------------------------------------------------

    def to_b(self, pos_m: ArrayLike) -> FloatArray:
        """World positions (N, 3) m -> the same points in {B} (N, 3) (S1)."""
        p = np.atleast_2d(np.asarray(pos_m, dtype=np.float64))
        return (p - self._origin) @ self._rot

    def project_b(self, pos_m: ArrayLike) -> FloatArray:
        """World positions (N, 3) m -> their projections onto the plane, in {B} (N, 2) (S1-S2)."""
        p = np.atleast_2d(np.asarray(pos_m, dtype=np.float64))
        return (p - self._origin) @ self._rot2

    def to_world(self, pts_b: ArrayLike) -> FloatArray:
        """{B} points (N, 2) (on the plane) or (N, 3) -> world positions (N, 3) m (S4)."""
        q = np.atleast_2d(np.asarray(pts_b, dtype=np.float64))
        if q.shape[1] == 2:
            return self._origin + q @ self._rot2_t
        return self._origin + q @ self._rot.T

    # --- 2D queries in {B} -----------------------------------------------------------------

    def _closest_on_boundary(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Closest boundary point (N, 2) and distance (N,) for points q (N, 2) in {B}."""
        rel = q[:, None, :] - self._edge_start[None, :, :]
        t = np.einsum("nkj,kj->nk", rel, self._edge_vec) / self._edge_len2
        np.clip(t, 0.0, 1.0, out=t)
        foot = self._edge_start[None, :, :] + t[:, :, None] * self._edge_vec[None, :, :]
        d2 = np.sum((q[:, None, :] - foot) ** 2, axis=2)
        k = np.argmin(d2, axis=1)
        rows = np.arange(len(q))
        return foot[rows, k], np.sqrt(d2[rows, k])

    def _crossings_odd(self, q: FloatArray) -> NDArray[np.bool_]:
        """(N,) bool: a ray from each {B} point q (N, 2) towards +x crosses the outline an odd
        number of times (even-odd rule; the boundary itself is left to the caller)."""
        v0 = self.polygon_b
        v1 = np.roll(v0, -1, axis=0)
        y = q[:, 1:2]
        straddle = (v0[None, :, 1] > y) != (v1[None, :, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = v0[:, 0] + (y - v0[:, 1]) * (v1[:, 0] - v0[:, 0]) / (v1[:, 1] - v0[:, 1])
        odd: NDArray[np.bool_] = np.sum(straddle & (q[:, 0:1] < x_cross), axis=1) % 2 == 1
        return odd

    def contains_b(self, pts_b: ArrayLike) -> NDArray[np.bool_]:
        """(N,) bool: which {B} points (N, 2) lie in the closed region (boundary within 1e-12 of
        the region's size counts as inside)."""
        q = np.atleast_2d(np.asarray(pts_b, dtype=np.float64))[:, :2]
        _, dist = self._closest_on_boundary(q)
        result: NDArray[np.bool_] = self._crossings_odd(q) | (dist <= 1e-12 * self.scale_m)
        return result

    def nearest_point_b(self, pts_b: ArrayLike) -> FloatArray:
        """(N, 2): the closest point of the (closed) region to each {B} point (itself if inside)."""
        q = np.atleast_2d(np.asarray(pts_b, dtype=np.float64))[:, :2]
        foot, dist = self._closest_on_boundary(q)  # once: `contains_b` would find it again
        inside = self._crossings_odd(q) | (dist <= 1e-12 * self.scale_m)
        return np.where(inside[:, None], q, foot)

    def translated(self, offset_m: ArrayLike) -> PlanarRegion:
        """The same region moved rigidly by offset_m (3,) metres (same {B} axes and outline)."""
        off = np.asarray(offset_m, dtype=np.float64).reshape(3)
        obj = PlanarRegion.__new__(PlanarRegion)
        # what depends on the outline and the axes only (read-only arrays, the partition's
        # outline cache) is shared; F(t) is translated every control tick
        obj.__dict__.update(self.__dict__)
        origin = self._origin + off
        obj._origin = _readonly(origin)
        obj.vertices_m = _readonly(self.vertices_m + off)
        T = self.T_world_from_b.copy()
        T[:3, 3] = origin
        Ti = self.T_b_from_world.copy()
        Ti[:3, 3] = -self._rot.T @ origin
        obj.T_world_from_b = _readonly(T)
        obj.T_b_from_world = _readonly(Ti)
        return obj
