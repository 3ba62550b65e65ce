"""GeoJSON geometries split at the antimeridian (RFC 7946 section 3.1.9).

A line or polygon crossing longitude 180 is cut there into parts that each stay on one side
(a MultiLineString, a MultiPolygon), so GIS tools do not draw it the long way round the
globe. Coordinates are [lon, lat] (or [lon, lat, alt]) degrees, longitudes in [-180, 180].
"""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.affinity import translate
from shapely.geometry import LineString, Polygon, box
from shapely.geometry.polygon import orient

FloatArray = NDArray[np.float64]


def _unwrapped(coords: FloatArray) -> FloatArray:
    """The coordinates with longitudes made continuous (steps of more than 180 deg are the
    short way across the antimeridian), so they may leave [-180, 180]."""
    out = np.array(coords, dtype=float)
    out[:, 0] = np.degrees(np.unwrap(np.radians(out[:, 0])))
    return out


def _sides(geom: shapely.Geometry) -> list[shapely.Geometry]:
    """``geom`` (unwrapped longitudes within one turn of [-180, 180]) cut at +-180 deg, each
    part shifted back into [-180, 180]."""
    parts = []
    for shift in (-360.0, 0.0, 360.0):
        window = box(-180.0 - shift, -90.0, 180.0 - shift, 90.0)
        piece = geom.intersection(window)
        if not piece.is_empty:
            parts.append(translate(piece, xoff=shift))
    return parts


def _rounded(coords: Any) -> list[list[float]]:
    return [[round(float(c), 9) for c in row] for row in np.asarray(coords)]


def line_geometry(coords: list[list[float]]) -> dict[str, Any]:
    """A GeoJSON LineString, or a MultiLineString cut at the antimeridian."""
    pts = _unwrapped(np.asarray(coords, dtype=float))
    if len(pts) < 2 or (pts[:, 0].min() >= -180.0 and pts[:, 0].max() <= 180.0):
        return {"type": "LineString", "coordinates": coords}
    lines = []
    for part in _sides(LineString(pts)):
        lines += [g for g in getattr(part, "geoms", [part]) if isinstance(g, LineString)]
    return {"type": "MultiLineString",
            "coordinates": [_rounded(g.coords) for g in lines if not g.is_empty]}


def polygon_geometry(ring: list[list[float]]) -> dict[str, Any]:
    """A GeoJSON Polygon (closed ``ring``), or a MultiPolygon cut at the antimeridian; the
    exterior rings counter-clockwise (RFC 7946 section 3.1.6)."""
    pts = _unwrapped(np.asarray(ring, dtype=float)[:, :2])
    if pts[:, 0].min() >= -180.0 and pts[:, 0].max() <= 180.0:
        return {"type": "Polygon", "coordinates": [ring]}
    polys = []
    for part in _sides(Polygon(pts)):
        polys += [orient(g, 1.0) for g in getattr(part, "geoms", [part])
                  if isinstance(g, Polygon) and not g.is_empty]
    return {"type": "MultiPolygon",
            "coordinates": [[_rounded(p.exterior.coords)] for p in polys]}


__all__ = ["line_geometry", "polygon_geometry"]
