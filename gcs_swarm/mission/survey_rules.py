"""``task: survey`` rules: boundaries (inline or imported), geodesy, camera, agronomist checks.

Order of work: read every polygon (inline vertices or a GeoJSON/KML/KMZ/.plan file), settle
the origin (given, or the field's first vertex at ``ground_alt``), check latitude/longitude
ranges and distances from the origin, convert to the mission frame (local ENU metres about the
origin, pymap3d's ``geodetic2enu``), check each outline in plain words, then the camera,
altitude, overlap, speed, lane count and battery estimate.

Documented limits (each a MissionError unless marked):
- a geodetic vertex more than ``MAX_DISTANCE_FROM_ORIGIN_M`` (50 km) from the origin;
- an exclusion zone that does not overlap the field, or exclusions that cover all of it;
- side_overlap in [0, 0.9] (schema) and a lane spacing footprint x (1 - overlap) of more than
  ``MIN_LANE_SPACING_M`` (0.5 m) per vehicle;
- altitude above ``ceiling`` (default 120 m AGL); speed above vehicles.max_speed (condition
  26) or, for the bounded laws, not below min(control.gains[0], control.gains[1]);
- more than ``MAX_LANES`` (500) lanes of team width n x footprint x (1 - overlap) across the
  field at the requested heading (at the narrowest heading for ``auto``): too few vehicles
  or too small a footprint for the region;
- a headland that leaves nothing of the field;
- warning: the estimated survey duration exceeds vehicles.endurance (default 1200 s);
- warning: an obstacle at least as tall as the survey altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pymap3d
import shapely
from numpy.typing import NDArray
from pymap3d.vincenty import vdist

from gcs_swarm.mission.domain import (
    Camera,
    ControlConfig,
    FloatArray,
    Obstacle,
    Origin,
    SurveyTask,
    VehicleTeam,
    frozen_array,
)
from gcs_swarm.mission.geo_import import BoundaryImportError, read_boundary
from gcs_swarm.mission.located import Where, num
from gcs_swarm.mission.polygon_words import polygon_problem
from gcs_swarm.mission.schema import BoundaryDoc, OriginDoc, SurveyDoc
from gcs_swarm.mission.yaml_lines import KeyPath

MAX_DISTANCE_FROM_ORIGIN_M = 50_000.0
MIN_LANE_SPACING_M = 0.5
MAX_LANES = 500
DEFAULT_ENDURANCE_S = 1200.0

_BASE: KeyPath = ("task", "survey")


@dataclass(frozen=True)
class _Ring:
    """One outline as given: (a, b) = (lat, lon) degrees if ``geodetic`` else (x, y) metres."""

    points: list[tuple[float, float]]
    geodetic: bool
    key_path: KeyPath  # what messages name
    vertex_paths: list[KeyPath] | None  # the line of each vertex, for inline outlines
    prefix: str  # "fields/north.plan: " for imported outlines, else ""
    what: str  # "field", "exclusion 2", "obstacle 1"

    def line_path(self, index: int) -> KeyPath:
        return self.vertex_paths[index] if self.vertex_paths else self.key_path


@dataclass(frozen=True)
class SurveyBuild:
    """The survey task and the mission origin it settled (None in frame local without one)."""

    task: SurveyTask
    origin: Origin | None


def build_survey(
    doc: SurveyDoc,
    frame: str,
    origin_doc: OriginDoc | None,
    team: VehicleTeam,
    control: ControlConfig,
    where: Where,
    endurance_s: float | None = None,
) -> SurveyBuild:
    """Check every survey rule and build the SurveyTask (raises MissionError, adds warnings).

    ``endurance_s`` is vehicles.endurance (None: ``DEFAULT_ENDURANCE_S``), used for a warning.
    """
    mission_dir = Path(where.file).parent
    field_ring, holes = _boundary(doc.field, (*_BASE, "field"), "field", frame, mission_dir, where)
    exclusion_rings = list(holes)
    for index, exclusion in enumerate(doc.exclusions):
        ring, _ = _boundary(exclusion, (*_BASE, "exclusions", index), f"exclusion {index + 1}",
                            frame, mission_dir, where)
        exclusion_rings.append(ring)
    obstacle_rings = [_obstacle_ring(doc, i, frame) for i in range(len(doc.obstacles))]
    for index, obstacle in enumerate(doc.obstacles):
        if (obstacle.at is None) == (obstacle.polygon is None):
            got = "none" if obstacle.at is None else "both"
            raise where.error((*_BASE, "obstacles", index),
                              f"expected exactly one of at, polygon; got {got}")

    every_ring = [field_ring, *exclusion_rings, *[r for r in obstacle_rings if r is not None]]
    for ring in every_ring:
        if ring.geodetic:
            _check_lat_lon_ranges(ring, where)
    origin = _settle_origin(doc, frame, origin_doc, field_ring, every_ring, where)
    ground_alt_m = doc.ground_alt if doc.ground_alt is not None else (origin.alt_m if origin else 0)
    if origin is not None:
        for ring in every_ring:
            if ring.geodetic:
                _check_distance(ring, origin, where)

    field_m = _outline(field_ring, origin, ground_alt_m, where)
    exclusions_m = tuple(_outline(r, origin, ground_alt_m, where) for r in exclusion_rings)
    _check_exclusions(field_m, exclusions_m, exclusion_rings, where)
    obstacles = _obstacles(doc, obstacle_rings, origin, ground_alt_m, where)

    camera, altitude_m, footprint_m, gsd_cm_px = _camera_and_altitude(doc, where)
    if altitude_m > doc.ceiling:
        at: KeyPath = (*_BASE, "altitude") if doc.altitude is not None else (*_BASE, "gsd")
        how = "" if doc.altitude is not None else f"a GSD of {num(doc.gsd or 0)} cm/px needs "
        raise where.error(at, f"{how}{altitude_m:.4g} m AGL, above the ceiling "
                              f"{num(doc.ceiling)} m (task.survey.ceiling: the legal limit "
                              "where you fly)")
    spacing_m = footprint_m * (1 - doc.side_overlap)
    if spacing_m <= MIN_LANE_SPACING_M:
        raise where.error(
            (*_BASE, "camera"),
            f"a {footprint_m:.3g} m footprint with side_overlap {num(doc.side_overlap)} puts "
            f"neighbouring swaths {spacing_m:.3g} m apart, not more than {num(MIN_LANE_SPACING_M)}"
            " m: fly higher, use a wider lens or lower the overlap",
        )
    _check_speed(doc.speed, team, control, where)
    heading = None if doc.heading == "auto" else float(doc.heading)
    _check_lanes(field_m, heading, team.count, spacing_m, where)
    _check_headland(field_m, doc.headland, where)
    _warn_endurance(doc, field_m, exclusions_m, heading, team, spacing_m, endurance_s, where)
    for index, known in enumerate(obstacles):
        if known.height_m >= altitude_m:
            where.warn((*_BASE, "obstacles", index, "height"),
                       f"obstacle {index + 1} is {num(known.height_m)} m tall, not below the "
                       f"survey altitude {altitude_m:.4g} m: the lanes must keep out of its "
                       f"outline inflated by {num(known.inflate_m)} m")
    task = SurveyTask(
        field_m=field_m,
        altitude_m=altitude_m,
        footprint_width_m=footprint_m,
        side_overlap=doc.side_overlap,
        speed_m_s=doc.speed,
        exclusions_m=exclusions_m,
        obstacles=obstacles,
        lane_heading_deg=heading,
        headland_m=doc.headland,
        max_accel_m_s2=doc.max_accel,
        camera=camera,
        gsd_cm_px=gsd_cm_px,
        ceiling_m=doc.ceiling,
    )
    return SurveyBuild(task, origin)


# --- reading outlines -------------------------------------------------------------------------


def _boundary(
    doc: list[list[float]] | BoundaryDoc,
    path: KeyPath,
    what: str,
    frame: str,
    mission_dir: Path,
    where: Where,
) -> tuple[_Ring, list[_Ring]]:
    """The outline at ``path`` and, for imported polygons, its holes (as more exclusions)."""
    geodetic = frame == "geodetic"
    if isinstance(doc, list):
        return _inline(doc, path, what, geodetic), []
    if (doc.polygon is None) == (doc.file is None):
        got = "none" if doc.polygon is None else "both"
        raise where.error(path, f"expected exactly one of polygon, file; got {got}")
    if doc.polygon is not None:
        if doc.name is not None or doc.role is not None:
            key = "name" if doc.name is not None else "role"
            raise where.error((*path, key), "selects a polygon of a file: only with file")
        return _inline(doc.polygon, (*path, "polygon"), what, geodetic), []
    assert doc.file is not None
    file_path = (*path, "file")
    try:
        imported = read_boundary(mission_dir / doc.file, doc.name, doc.role)
    except BoundaryImportError as exc:
        raise where.error(file_path, f"{doc.file}: {exc}") from None
    prefix = f"{doc.file}: {imported.label}: "
    outer = _Ring(imported.outer, True, file_path, None, prefix, what)
    holes = [
        _Ring(hole, True, file_path, None, f"{doc.file}: {imported.label} hole {k + 1}: ",
              f"{what} hole {k + 1}")
        for k, hole in enumerate(imported.holes)
    ]
    return outer, holes


def _inline(points: list[list[float]], path: KeyPath, what: str, geodetic: bool) -> _Ring:
    pairs = [(float(p[0]), float(p[1])) for p in points]
    paths = [(*path, i) for i in range(len(pairs))]
    if len(pairs) > 3 and pairs[0] == pairs[-1]:
        pairs, paths = pairs[:-1], paths[:-1]  # a closed ring, as GIS tools write them
    return _Ring(pairs, geodetic, path, paths, "", what)


def _obstacle_ring(doc: SurveyDoc, index: int, frame: str) -> _Ring | None:
    obstacle = doc.obstacles[index]
    path: KeyPath = (*_BASE, "obstacles", index)
    if obstacle.at is not None and obstacle.polygon is None:
        return _Ring([(float(obstacle.at[0]), float(obstacle.at[1]))], frame == "geodetic",
                     (*path, "at"), [(*path, "at")], "", f"obstacle {index + 1}")
    if obstacle.polygon is not None and obstacle.at is None:
        return _inline(obstacle.polygon, (*path, "polygon"), f"obstacle {index + 1}",
                       frame == "geodetic")
    return None  # reported by build_survey


# --- geodesy ----------------------------------------------------------------------------------


def _vertex_name(ring: _Ring, index: int) -> str:
    if len(ring.points) == 1:
        return ring.what
    return f"{ring.what} vertex {index + 1} of {len(ring.points)}"


def _check_lat_lon_ranges(ring: _Ring, where: Where) -> None:
    for index, (lat, lon) in enumerate(ring.points):
        bad = None
        if not -90 <= lat <= 90:
            bad = f"latitude {num(lat)} is outside -90..90"
        elif not -180 <= lon <= 180:
            bad = f"longitude {num(lon)} is outside -180..180"
        if bad is not None:
            hint = ": latitude and longitude swapped?" if abs(lon) <= 90 else ""
            order = "[lon, lat] in the file" if ring.prefix else "[lat, lon]"
            raise where.error_at(ring.line_path(index), ring.key_path,
                                 f"{ring.prefix}{_vertex_name(ring, index)} {order}: {bad}{hint}")


def _settle_origin(
    doc: SurveyDoc,
    frame: str,
    origin_doc: OriginDoc | None,
    field_ring: _Ring,
    rings: list[_Ring],
    where: Where,
) -> Origin | None:
    if origin_doc is not None:
        return Origin(origin_doc.lat, origin_doc.lon, origin_doc.alt)
    if frame == "geodetic":
        # The default origin: the field's first vertex, on the ground.
        lat, lon = field_ring.points[0]
        return Origin(lat, lon, doc.ground_alt if doc.ground_alt is not None else 0.0,
                      source="field")
    imported = next((r for r in rings if r.geodetic), None)
    if imported is not None:
        raise where.error(imported.key_path,
                          "a boundary file gives latitude/longitude: use frame: geodetic, or give "
                          "an origin: {lat, lon, alt} for frame: local")
    return None


def _check_distance(ring: _Ring, origin: Origin, where: Where) -> None:
    lat = np.array([p[0] for p in ring.points])
    lon = np.array([p[1] for p in ring.points])
    dist_m, _ = vdist(origin.lat_deg, origin.lon_deg, lat, lon)
    dist_m = np.atleast_1d(np.asarray(dist_m, dtype=float))
    index = int(np.argmax(dist_m))
    if dist_m[index] > MAX_DISTANCE_FROM_ORIGIN_M:
        far = f"{dist_m[index] / 1000:.0f} km"
        raise where.error_at(
            ring.line_path(index), ring.key_path,
            f"{ring.prefix}{_vertex_name(ring, index)} ({lat[index]:.6g}, {lon[index]:.6g}) is "
            f"{far} from the origin ({origin.lat_deg:.6g}, {origin.lon_deg:.6g}): latitude and "
            "longitude swapped?",
        )


def _outline(ring: _Ring, origin: Origin | None, ground_alt_m: float, where: Where, *,
             point_ok: bool = False) -> FloatArray:
    """The ring in the mission frame (k, 2) ENU metres, checked to be a simple polygon (or,
    with ``point_ok``, one point: an obstacle given by where it stands)."""
    xy_m = to_enu_xy(ring.points, origin, ground_alt_m) if ring.geodetic else np.array(ring.points)
    if not (point_ok and len(ring.points) == 1):
        problem = polygon_problem(xy_m)
        if problem is not None:
            raise where.error(ring.key_path, f"{ring.prefix}the {ring.what} outline is not "
                                             f"usable: {problem}")
    return frozen_array(xy_m.reshape(-1, 2), (2,))


def to_enu_xy(
    lat_lon_deg: list[tuple[float, float]], origin: Origin | None, ground_alt_m: float
) -> NDArray[np.float64]:
    """(lat, lon) degrees at ``ground_alt_m`` AMSL -> (k, 2) east, north metres about ``origin``."""
    assert origin is not None
    lat = np.array([p[0] for p in lat_lon_deg], dtype=float)
    lon = np.array([p[1] for p in lat_lon_deg], dtype=float)
    e_m, n_m, _ = pymap3d.geodetic2enu(lat, lon, np.full_like(lat, ground_alt_m),
                                       origin.lat_deg, origin.lon_deg, origin.alt_m)
    return np.column_stack([np.atleast_1d(e_m), np.atleast_1d(n_m)]).astype(float)


# --- zones and obstacles ----------------------------------------------------------------------


def _check_exclusions(
    field_m: FloatArray, exclusions_m: tuple[FloatArray, ...], rings: list[_Ring], where: Where
) -> None:
    field = shapely.Polygon(field_m)
    for ring, outline in zip(rings, exclusions_m, strict=True):
        zone = shapely.Polygon(outline)
        if field.intersection(zone).area < 1e-6 * max(zone.area, 1.0):
            gap_m = field.distance(zone)
            raise where.error(ring.key_path,
                              f"{ring.prefix}{ring.what} lies outside the field "
                              f"({gap_m:.3g} m from its boundary): nothing to exclude")
    if exclusions_m:
        left = field.difference(shapely.union_all([shapely.Polygon(e) for e in exclusions_m]))
        if left.area < 1e-6 * field.area:
            raise where.error((*_BASE, "exclusions"), "the exclusion zones cover the whole field")


def _obstacles(
    doc: SurveyDoc,
    rings: list[_Ring | None],
    origin: Origin | None,
    ground_alt_m: float,
    where: Where,
) -> tuple[Obstacle, ...]:
    out = []
    for obstacle, ring in zip(doc.obstacles, rings, strict=True):
        assert ring is not None  # both/none were reported before
        outline = _outline(ring, origin, ground_alt_m, where, point_ok=True)
        out.append(Obstacle(outline, obstacle.height, obstacle.inflate))
    return tuple(out)


# --- camera, altitude, speed, lanes, battery ---------------------------------------------------


def _camera_and_altitude(doc: SurveyDoc, where: Where) -> tuple[Camera, float, float, float | None]:
    """(camera, altitude AGL m, footprint width m, GSD cm/px or None)."""
    cam = doc.camera
    path: KeyPath = (*_BASE, "camera")
    sensor = {"sensor_width": cam.sensor_width, "focal_length": cam.focal_length,
              "image_width": cam.image_width}
    given = [k for k, v in sensor.items() if v is not None]
    if cam.footprint is not None and given:
        raise where.error((*path, given[0]),
                          "give either footprint or the sensor (sensor_width, focal_length, "
                          "image_width), not both")
    if cam.footprint is None and len(given) != 3:
        missing = [k for k in sensor if k not in given]
        if not given:
            raise where.error(path, "expected {footprint: m} or {sensor_width: mm, "
                                    "focal_length: mm, image_width: px}")
        raise where.error(path, f"the sensor form also needs {', '.join(missing)}")
    if (doc.altitude is None) == (doc.gsd is None):
        got = "none" if doc.altitude is None else "both"
        raise where.error((*_BASE, "altitude") if got == "both" else _BASE,
                          f"expected exactly one of altitude, gsd; got {got}")
    if cam.footprint is not None:
        if doc.gsd is not None:
            raise where.error((*_BASE, "gsd"), "a GSD target needs the sensor form of the camera "
                                               "(sensor_width, focal_length, image_width)")
        assert doc.altitude is not None
        return Camera(footprint_width_m=cam.footprint), doc.altitude, cam.footprint, None
    assert cam.sensor_width and cam.focal_length and cam.image_width
    camera = Camera(sensor_width_mm=cam.sensor_width, focal_length_mm=cam.focal_length,
                    image_width_px=cam.image_width)
    if doc.gsd is not None:
        # QGroundControl's calculator, inverted: footprint = GSD x image width.
        footprint_m = doc.gsd / 100.0 * cam.image_width
        altitude_m = footprint_m * cam.focal_length / cam.sensor_width
        return camera, altitude_m, footprint_m, doc.gsd
    assert doc.altitude is not None
    footprint_m = cam.sensor_width * doc.altitude / cam.focal_length
    return camera, doc.altitude, footprint_m, footprint_m / cam.image_width * 100.0


def _check_speed(speed_m_s: float, team: VehicleTeam, control: ControlConfig, where: Where) -> None:
    path: KeyPath = (*_BASE, "speed")
    if speed_m_s > team.max_speed_m_s:
        raise where.error(path, f"{num(speed_m_s)} m/s exceeds vehicles.max_speed "
                                f"{num(team.max_speed_m_s)} m/s (condition 26)")
    if control.law != "linear":
        limit_m_s = min(control.gain_diag[0], control.gain_diag[1])
        # tanh < 1: the attraction term cannot move a vehicle faster than k along an axis,
        # and lanes may run along x or y.
        if speed_m_s >= limit_m_s:
            raise where.error(path, f"{num(speed_m_s)} m/s is not below the {control.law} law's "
                                    f"horizontal limit min(control.gains[0], control.gains[1]) = "
                                    f"{num(limit_m_s)} m/s: the vehicles could not keep up "
                                    "with F(t)")


def across_width_m(field_m: FloatArray, heading_deg: float) -> float:
    """Width (m) of the field across lanes of compass ``heading_deg`` (0 = north, 90 = east)."""
    h = math.radians(heading_deg)
    across = np.array([math.cos(h), -math.sin(h)])  # ENU unit vector perpendicular to the lanes
    return float(np.ptp(field_m @ across))


def narrowest_heading_deg(field_m: FloatArray) -> float:
    """The lane heading (deg) across which the field is narrowest (fewest lanes)."""
    candidates = np.arange(0.0, 180.0, 0.5)
    widths = [across_width_m(field_m, h) for h in candidates]
    return float(candidates[int(np.argmin(widths))])


def lane_count(field_m: FloatArray, heading_deg: float | None, team_width_m: float) -> int:
    """Lanes of ``team_width_m`` needed across the field (``None`` = the narrowest heading)."""
    heading = narrowest_heading_deg(field_m) if heading_deg is None else heading_deg
    return max(1, math.ceil(across_width_m(field_m, heading) / team_width_m - 1e-9))


def _check_lanes(
    field_m: FloatArray, heading: float | None, count: int, spacing_m: float, where: Where
) -> None:
    team_width_m = count * spacing_m
    lanes = lane_count(field_m, heading, team_width_m)
    if lanes > MAX_LANES:
        at = "auto" if heading is None else f"{num(heading)} deg"
        width = across_width_m(field_m, narrowest_heading_deg(field_m) if heading is None
                               else heading)
        raise where.error(("vehicles", "count"),
                          f"{count} vehicles sweep {team_width_m:.3g} m per lane: the field is "
                          f"{width:.4g} m across (heading {at}), {lanes} lanes, more than "
                          f"{MAX_LANES}: too few vehicles for the region (add vehicles, fly "
                          "higher or split the field)")


def _check_headland(field_m: FloatArray, headland_m: float, where: Where) -> None:
    if headland_m > 0 and shapely.Polygon(field_m).buffer(-headland_m).is_empty:
        raise where.error((*_BASE, "headland"), f"{num(headland_m)} m leaves nothing of the "
                                                "field inside the headland")


def estimate_duration_s(
    area_m2: float, lanes: int, team_width_m: float, speed_m_s: float, max_accel_m_s2: float
) -> tuple[float, float]:
    """(path length m, duration s): area / team width + the steps between lanes, at g0, plus
    a rest-to-rest acceleration cost of speed / max_accel per lane and per step."""
    length_m = area_m2 / team_width_m + (lanes - 1) * team_width_m
    legs = 2 * lanes - 1
    return length_m, length_m / speed_m_s + legs * speed_m_s / max_accel_m_s2


def _warn_endurance(
    doc: SurveyDoc,
    field_m: FloatArray,
    exclusions_m: tuple[FloatArray, ...],
    heading: float | None,
    team: VehicleTeam,
    spacing_m: float,
    endurance_s: float | None,
    where: Where,
) -> None:
    area = shapely.Polygon(field_m)
    for outline in exclusions_m:
        area = area.difference(shapely.Polygon(outline))
    team_width_m = team.count * spacing_m
    lanes = lane_count(field_m, heading, team_width_m)
    length_m, duration_s = estimate_duration_s(area.area, lanes, team_width_m, doc.speed,
                                               doc.max_accel)
    limit_s = DEFAULT_ENDURANCE_S if endurance_s is None else endurance_s
    if duration_s > limit_s:
        path: KeyPath = ("vehicles", "endurance") if endurance_s is not None else _BASE
        source = "vehicles.endurance" if endurance_s is not None else "the default endurance"
        where.warn(path, f"the survey needs about {duration_s:.0f} s of flight ({length_m:.0f} m "
                         f"in {lanes} lanes of {team_width_m:.3g} m at {num(doc.speed)} m/s), "
                         f"more than {source} {limit_s:.0f} s of one battery: plan a "
                         "battery swap, add vehicles, fly faster or split the field")
