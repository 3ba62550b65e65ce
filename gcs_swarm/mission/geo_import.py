"""Read a field or zone boundary from the files agronomists already have.

Formats: GeoJSON (Polygon, MultiPolygon, Feature, FeatureCollection), KML and KMZ
(``<Polygon><outerBoundaryIs>`` coordinates ``lon,lat[,alt]``), and QGroundControl ``.plan``
files (a survey item's ``polygon`` or the first geofence polygon). Every reader returns WGS-84
(lat_deg, lon_deg) rings, outer boundary first, closing vertex dropped. Pure: no geodesy here.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

LatLon = tuple[float, float]

SUPPORTED_SUFFIXES = (".geojson", ".json", ".kml", ".kmz", ".plan")
_MAX_FILE_BYTES = 50_000_000


class BoundaryImportError(ValueError):
    """A boundary file that cannot be read, or holds no usable polygon (plain-words message)."""


@dataclass(frozen=True)
class ImportedPolygon:
    """One polygon read from a file: outer ring and holes, (lat_deg, lon_deg) vertices."""

    outer: list[LatLon]
    holes: list[list[LatLon]]
    label: str  # where in the file it came from, e.g. "feature 'north field'"


def read_boundary(path: Path, name: str | None = None, role: str | None = None) -> ImportedPolygon:
    """The polygon of ``path`` (first one, or the one whose ``name``/``role`` matches).

    Raises BoundaryImportError (a ValueError) with a message that does not repeat the path.
    """
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise BoundaryImportError(
            f"unsupported file type {suffix or '(none)'!r} (expected .geojson, .kml, .kmz or .plan)"
        )
    if (name is not None or role is not None) and suffix == ".plan":
        raise BoundaryImportError("name/role selectors apply to GeoJSON and KML files, not .plan")
    if role is not None and suffix in (".kml", ".kmz"):
        raise BoundaryImportError("KML placemarks have no role: select one by name")
    raw = _read_bytes(path)
    if suffix in (".geojson", ".json"):
        return _from_geojson(_json(raw), name, role)
    if suffix == ".plan":
        return _from_plan(_json(raw))
    if suffix == ".kmz":
        raw = _kml_inside_kmz(raw)
    return _from_kml(raw, name)


def _read_bytes(path: Path) -> bytes:
    try:
        if path.exists() and not path.is_dir() and not path.is_file():
            raise BoundaryImportError("is not a regular file (a named pipe or a device)")
        with path.open("rb") as handle:
            raw = handle.read(_MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise BoundaryImportError("file not found") from None
    except IsADirectoryError:
        raise BoundaryImportError("is a directory, not a boundary file") from None
    except OSError as exc:
        raise BoundaryImportError(f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > _MAX_FILE_BYTES:
        raise BoundaryImportError("file is too large for a field boundary (> 50 MB)")
    return raw


def _json(raw: bytes) -> Any:
    try:
        return json.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise BoundaryImportError("not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise BoundaryImportError(f"not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except RecursionError:
        raise BoundaryImportError("JSON nested too deeply for a boundary file") from None


def _number_pair(point: object, order: str, where: str) -> LatLon:
    """(lat, lon) from a coordinate given in ``order`` ('lonlat' or 'latlon')."""
    ok = (
        isinstance(point, list | tuple)
        and len(point) >= 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in point[:2])
    )
    if not ok:
        raise BoundaryImportError(f"{where}: expected a coordinate pair of numbers, got {point!r}")
    a, b = float(point[0]), float(point[1])  # type: ignore[index]
    return (b, a) if order == "lonlat" else (a, b)


def _ring(points: object, order: str, where: str) -> list[LatLon]:
    if not isinstance(points, list):
        raise BoundaryImportError(f"{where}: expected a list of coordinates")
    ring = [_number_pair(p, order, where) for p in points]
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring = ring[:-1]  # GeoJSON and KML close their rings; we do not
    return ring


# --- GeoJSON (RFC 7946: positions are [lon, lat]) ---------------------------------------------


def _geometry_polygons(geometry: object, label: str) -> list[ImportedPolygon]:
    if not isinstance(geometry, dict):
        return []
    kind = geometry.get("type")
    coords = geometry.get("coordinates")
    if kind == "Polygon":
        rings = coords if isinstance(coords, list) else []
        polys = [rings]
    elif kind == "MultiPolygon":
        polys = coords if isinstance(coords, list) else []
    elif kind == "GeometryCollection":
        found: list[ImportedPolygon] = []
        for part in geometry.get("geometries") or []:
            found += _geometry_polygons(part, label)
        return found
    else:
        return []
    out = []
    for rings in polys:
        if not isinstance(rings, list) or not rings:
            raise BoundaryImportError(f"{label}: a polygon without coordinates")
        outer = _ring(rings[0], "lonlat", label)
        holes = [_ring(r, "lonlat", f"{label} hole") for r in rings[1:]]
        out.append(ImportedPolygon(outer, holes, label))
    return out


def _from_geojson(doc: Any, name: str | None, role: str | None) -> ImportedPolygon:
    if not isinstance(doc, dict) or "type" not in doc:
        raise BoundaryImportError("not a GeoJSON object (no 'type')")
    if doc["type"] == "FeatureCollection":
        features = doc.get("features") or []
    elif doc["type"] == "Feature":
        features = [doc]
    else:
        features = [{"type": "Feature", "properties": {}, "geometry": doc}]
    candidates: list[ImportedPolygon] = []
    seen_names: list[str] = []
    for index, feature in enumerate(features):
        if not isinstance(feature, dict):
            continue
        props = feature.get("properties") or {}
        feature_name = props.get("name") if isinstance(props, dict) else None
        feature_role = props.get("role") if isinstance(props, dict) else None
        if isinstance(feature_name, str):
            seen_names.append(feature_name)
        if name is not None and feature_name != name:
            continue
        if role is not None and feature_role != role:
            continue
        label = f"feature {feature_name!r}" if feature_name else f"feature {index + 1}"
        candidates += _geometry_polygons(feature.get("geometry"), label)
    if not candidates:
        raise BoundaryImportError(_nothing_found("GeoJSON polygon", name, role, seen_names))
    return candidates[0]


def _nothing_found(what: str, name: str | None, role: str | None, names: list[str]) -> str:
    if name is not None:
        known = f" (names in the file: {', '.join(map(repr, names))})" if names else ""
        return f"no {what} named {name!r}{known}"
    if role is not None:
        return f"no {what} with role {role!r}"
    return f"no {what} in the file"


# --- KML / KMZ (coordinates are "lon,lat[,alt]" tuples separated by whitespace) ---------------


def _kml_inside_kmz(raw: bytes) -> bytes:
    import io

    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as archive:
            kml_names = [n for n in archive.namelist() if n.lower().endswith(".kml")]
            if not kml_names:
                raise BoundaryImportError("the KMZ archive holds no .kml file")
            # Google Earth writes doc.kml; otherwise the first KML in the archive.
            chosen = "doc.kml" if "doc.kml" in kml_names else kml_names[0]
            with archive.open(chosen) as member:  # bounded: a zip bomb stops at the limit
                kml = member.read(_MAX_FILE_BYTES + 1)
            if len(kml) > _MAX_FILE_BYTES:
                raise BoundaryImportError(f"the KML inside the KMZ is too large for a field "
                                          f"boundary (> {_MAX_FILE_BYTES // 1_000_000} MB)")
            return kml
    except zipfile.BadZipFile:
        raise BoundaryImportError("not a KMZ file (not a zip archive)") from None


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _child(element: ET.Element, name: str) -> ET.Element | None:
    return next((c for c in element if _local(c.tag) == name), None)


def _kml_ring(boundary: ET.Element | None, label: str) -> list[LatLon]:
    ring = _child(boundary, "LinearRing") if boundary is not None else None
    coords = _child(ring, "coordinates") if ring is not None else None
    if coords is None or not (coords.text or "").strip():
        raise BoundaryImportError(f"{label}: a Polygon without LinearRing coordinates")
    points: list[list[float]] = []
    for token in (coords.text or "").split():
        try:
            points.append([float(v) for v in token.split(",")])
        except ValueError:
            raise BoundaryImportError(f"{label}: bad coordinate {token!r}") from None
    return _ring(points, "lonlat", label)


def _from_kml(raw: bytes, name: str | None) -> ImportedPolygon:
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise BoundaryImportError(f"not valid KML (XML): {exc}") from None
    names: list[str] = []
    for index, placemark in enumerate(e for e in root.iter() if _local(e.tag) == "Placemark"):
        name_el = _child(placemark, "name")
        placemark_name = (name_el.text or "").strip() if name_el is not None else ""
        if placemark_name:
            names.append(placemark_name)
        if name is not None and placemark_name != name:
            continue
        label = f"placemark {placemark_name!r}" if placemark_name else f"placemark {index + 1}"
        for polygon in (e for e in placemark.iter() if _local(e.tag) == "Polygon"):
            outer = _kml_ring(_child(polygon, "outerBoundaryIs"), label)
            holes = [
                _kml_ring(b, f"{label} hole") for b in polygon if _local(b.tag) == "innerBoundaryIs"
            ]
            return ImportedPolygon(outer, holes, label)
    raise BoundaryImportError(_nothing_found("KML Polygon", name, None, names))


# --- QGroundControl .plan (JSON; polygons are [lat, lon]) -------------------------------------


def _from_plan(doc: Any) -> ImportedPolygon:
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise BoundaryImportError("not a QGroundControl plan (fileType is not 'Plan')")
    mission = doc.get("mission") or {}
    items = mission.get("items") if isinstance(mission, dict) else None
    for index, item in enumerate(items or []):
        if not isinstance(item, dict) or item.get("type") != "ComplexItem":
            continue
        if item.get("complexItemType") not in ("survey", "CorridorScan", "StructureScan"):
            continue
        transect = item.get("TransectStyleComplexItem")
        polygon = item.get("polygon")
        if polygon is None and isinstance(transect, dict):
            polygon = transect.get("polygon")
        if polygon is not None:
            label = f"mission item {index + 1} ({item.get('complexItemType')})"
            return ImportedPolygon(_ring(polygon, "latlon", label), [], label)
    fence = doc.get("geoFence") or {}
    polygons = fence.get("polygons") if isinstance(fence, dict) else None
    if polygons:
        first = polygons[0]
        if isinstance(first, dict) and "polygon" in first:
            return ImportedPolygon(_ring(first["polygon"], "latlon", "geofence polygon 1"), [],
                                   "geofence polygon 1")
    raise BoundaryImportError("no survey polygon or geofence polygon in the plan")
