"""Detailed boundaries (issue 16): plan over an outline simplified within a stated tolerance.

A field surveyed on foot or traced from imagery can have thousands of vertices a few
centimetres apart; lanes, cells and routes do not need them. A region of more than
DETAILED_ABOVE vertices is simplified (Douglas-Peucker, topology kept) within SIMPLIFY_TOL_M
and then grown by it when lanes are laid over it (`covering`: it then contains the region, so
covering it covers the region) or shrunk by it where F or its centre must stay inside
(`inside`: routes, the ground F is clipped to). The coverage check is made against the full
outline, and the plan's summary reports the simplification.

ENU metres, shapely geometries.
"""

from __future__ import annotations

import shapely
from shapely.geometry.base import BaseGeometry

from gcs_swarm.survey.cells import polygons_of, region_of

SIMPLIFY_TOL_M = 0.1  # stated tolerance: within GNSS accuracy, far below a footprint
DETAILED_ABOVE = 200  # vertices: a region with more is simplified


def vertex_count(geom: BaseGeometry) -> int:
    """Vertices of a polygonal geometry's rings (each ring's closing repeat not counted)."""
    rings = shapely.get_num_geometries(geom)  # parts; each ring repeats its first vertex
    holes = sum(len(p.interiors) for p in polygons_of(geom))
    return int(shapely.get_num_coordinates(geom)) - int(rings) - holes


def _simplified(geom: BaseGeometry) -> BaseGeometry | None:
    if geom.is_empty or vertex_count(geom) <= DETAILED_ABOVE:
        return None
    return geom.simplify(SIMPLIFY_TOL_M, preserve_topology=True)


def covering(geom: BaseGeometry) -> BaseGeometry:
    """``geom`` itself, or when detailed its simplification grown by the tolerance (mitred
    corners): a region with far fewer vertices that contains ``geom``."""
    simple = _simplified(geom)
    if simple is None:
        return geom
    return region_of(simple.buffer(SIMPLIFY_TOL_M, join_style="mitre", mitre_limit=2.0))


def inside(geom: BaseGeometry) -> BaseGeometry:
    """``geom`` itself, or when detailed its simplification shrunk by the tolerance: a
    region with far fewer vertices inside ``geom`` (``geom`` if that leaves nothing)."""
    simple = _simplified(geom)
    if simple is None:
        return geom
    shrunk = simple.buffer(-SIMPLIFY_TOL_M, join_style="mitre", mitre_limit=2.0)
    return region_of(shrunk) if polygons_of(shrunk) else geom


__all__ = ["DETAILED_ABOVE", "SIMPLIFY_TOL_M", "covering", "inside", "vertex_count"]
