"""Survey missions: boundary imports (GeoJSON, KML, KMZ, .plan), geodesy, camera, warnings."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pymap3d
import pytest

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.domain import Mission, SurveyTask
from gcs_swarm.mission.loader import load_mission, load_mission_with_warnings

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "missions" / "examples"
FIELDS = EXAMPLES / "fields"

HEAD = """\
name: t
frame: {frame}
{origin}duration: 300
vehicles:
  count: {count}
  initial_positions: {positions}
  max_speed: 3.5
  sensing_range: 2.0
  comm_range: 20.0
{endurance}control:
  {{law: repulsive, gains: [2, 2, 2], repulsion: {{gains: [1, 1, 1], distance: 0.5}}}}
task:
  survey:
"""


def _mission(
    tmp_path: Path,
    survey: str,
    *,
    frame: str = "geodetic",
    origin: str = "",
    count: int = 3,
    endurance: str = "",
) -> Path:
    positions = [[4 * i, -5, 0] for i in range(count)]
    text = HEAD.format(frame=frame, origin=origin, count=count, positions=positions,
                       endurance=endurance) + survey
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _survey(mission: Mission) -> SurveyTask:
    assert isinstance(mission.task, SurveyTask)
    return mission.task


def _enu(lat_lon: list[tuple[float, float]], lat0: float, lon0: float, h0: float) -> np.ndarray:
    lat = np.array([p[0] for p in lat_lon])
    lon = np.array([p[1] for p in lat_lon])
    e, n, _ = pymap3d.geodetic2enu(lat, lon, np.full_like(lat, h0), lat0, lon0, h0)
    return np.column_stack([e, n])


REST = """\
    altitude: 5
    camera: {footprint: 6.0}
    speed: 1.5
"""


def _copy_field(tmp_path: Path, name: str) -> None:
    (tmp_path / name).write_bytes((FIELDS / name).read_bytes())


# --- imports, against pymap3d -----------------------------------------------------------------


def test_kml_field_in_enu_about_its_first_vertex(tmp_path: Path) -> None:
    _copy_field(tmp_path, "rectangular-plot.kml")
    mission = load_mission(_mission(tmp_path, "    field: {file: rectangular-plot.kml}\n"
                                              "    ground_alt: 488\n" + REST))
    # The KML lists lon,lat,alt and closes its ring; read them independently of the loader.
    text = (FIELDS / "rectangular-plot.kml").read_text()
    coords = text.split("<coordinates>")[1].split("</coordinates>")[0].split()
    lat_lon = [(float(c.split(",")[1]), float(c.split(",")[0])) for c in coords][:-1]
    assert len(lat_lon) == 4
    assert mission.origin is not None
    assert (mission.origin.lat_deg, mission.origin.lon_deg, mission.origin.alt_m) == (
        lat_lon[0][0], lat_lon[0][1], 488.0)
    expected = _enu(lat_lon, lat_lon[0][0], lat_lon[0][1], 488.0)
    np.testing.assert_allclose(_survey(mission).field_m, expected, atol=1e-6)
    # A 60 x 40 m plot: its sides come out at those lengths in the mission frame.
    sides = np.linalg.norm(np.diff(np.vstack([expected, expected[:1]]), axis=0), axis=1)
    np.testing.assert_allclose(sides, [60, 40, 60, 40], atol=0.05)


def test_kmz_is_the_zipped_kml(tmp_path: Path) -> None:
    with zipfile.ZipFile(tmp_path / "plot.kmz", "w") as archive:
        archive.write(FIELDS / "rectangular-plot.kml", "doc.kml")
    _copy_field(tmp_path, "rectangular-plot.kml")
    from_kmz = load_mission(_mission(tmp_path, "    field: {file: plot.kmz}\n" + REST))
    from_kml = load_mission(_mission(tmp_path, "    field: {file: rectangular-plot.kml}\n" + REST))
    np.testing.assert_array_equal(_survey(from_kmz).field_m, _survey(from_kml).field_m)
    assert _survey(from_kmz).field_m.shape == (4, 2)


def test_plan_survey_polygon_and_geojson_exclusion(tmp_path: Path) -> None:
    _copy_field(tmp_path, "irregular-field.plan")
    _copy_field(tmp_path, "pond.geojson")
    origin = (47.3982816, 8.5440045, 488.0)
    mission = load_mission(_mission(
        tmp_path,
        "    field: {file: irregular-field.plan}\n"
        "    exclusions: [{file: pond.geojson, name: pond}]\n" + REST,
        origin=f"origin: {{lat: {origin[0]}, lon: {origin[1]}, alt: {origin[2]}}}\n",
    ))
    plan = json.loads((FIELDS / "irregular-field.plan").read_text())
    polygon = [tuple(p) for p in plan["mission"]["items"][1]["polygon"]]  # [lat, lon]
    task = _survey(mission)
    np.testing.assert_allclose(task.field_m, _enu(polygon, *origin), atol=1e-6)
    ring = json.loads((FIELDS / "pond.geojson").read_text())["features"][0]["geometry"][
        "coordinates"][0]  # [lon, lat], closed
    pond = [(lat, lon) for lon, lat in ring[:-1]]
    assert len(task.exclusions_m) == 1
    np.testing.assert_allclose(task.exclusions_m[0], _enu(pond, *origin), atol=1e-6)


def test_plan_geofence_polygon_when_there_is_no_survey(tmp_path: Path) -> None:
    fence = [[47.3978, 8.5457], [47.3978, 8.5465], [47.3982, 8.5465], [47.3982, 8.5457]]
    plan = {"fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
            "geoFence": {"circles": [], "version": 2,
                         "polygons": [{"inclusion": True, "polygon": fence, "version": 1}]},
            "mission": {"items": [], "plannedHomePosition": [47.3978, 8.5457, 488],
                        "version": 2},
            "rallyPoints": {"points": [], "version": 2}}
    (tmp_path / "fence.plan").write_text(json.dumps(plan))
    mission = load_mission(_mission(tmp_path, "    field: {file: fence.plan}\n" + REST))
    lat_lon = [(a, b) for a, b in fence]
    np.testing.assert_allclose(_survey(mission).field_m, _enu(lat_lon, 47.3978, 8.5457, 0.0),
                               atol=1e-6)


def test_geojson_selector_multipolygon_and_holes(tmp_path: Path) -> None:
    outer = [[8.5457, 47.3978], [8.5467, 47.3978], [8.5467, 47.3984], [8.5457, 47.3984]]
    hole = [[8.5460, 47.3980], [8.5462, 47.3980], [8.5462, 47.3982], [8.5460, 47.3982]]
    other = [[8.5500, 47.3978], [8.5501, 47.3978], [8.5501, 47.3979]]
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "barn", "role": "obstacle"},
         "geometry": {"type": "Polygon", "coordinates": [[*other, other[0]]]}},
        {"type": "Feature", "properties": {"name": "north", "role": "field"},
         "geometry": {"type": "MultiPolygon",
                      "coordinates": [[[*outer, outer[0]], [*hole, hole[0]]]]}}]}
    (tmp_path / "farm.geojson").write_text(json.dumps(doc))
    by_role = load_mission(_mission(tmp_path, "    field: {file: farm.geojson, role: field}\n"
                                              + REST))
    by_name = load_mission(_mission(tmp_path, "    field: {file: farm.geojson, name: north}\n"
                                              + REST))
    task = _survey(by_role)
    np.testing.assert_array_equal(task.field_m, _survey(by_name).field_m)
    expected = _enu([(lat, lon) for lon, lat in outer], 47.3978, 8.5457, 0.0)
    np.testing.assert_allclose(task.field_m, expected, atol=1e-6)
    # The polygon's hole is flown around like an exclusion zone.
    assert len(task.exclusions_m) == 1
    np.testing.assert_allclose(task.exclusions_m[0],
                               _enu([(lat, lon) for lon, lat in hole], 47.3978, 8.5457, 0.0),
                               atol=1e-6)
    # No selector: the file's first polygon (the barn), far outside nothing: just a triangle.
    first = load_mission(_mission(tmp_path, "    field: {file: farm.geojson}\n" + REST))
    assert _survey(first).field_m.shape == (3, 2)


def test_geodetic_round_trip_inline_field(tmp_path: Path) -> None:
    lat_lon = [(47.3978, 8.5457), (47.3978, 8.546496), (47.39816, 8.546496), (47.39816, 8.5457)]
    field = "".join(f"      - [{a}, {b}]\n" for a, b in lat_lon)
    mission = load_mission(_mission(
        tmp_path, "    field:\n" + field + REST,
        origin="origin: {lat: 47.397742, lon: 8.545594, alt: 488}\n"))
    task = _survey(mission)
    e, n = task.field_m[:, 0], task.field_m[:, 1]
    lat, lon, _ = pymap3d.enu2geodetic(e, n, np.zeros_like(e), 47.397742, 8.545594, 488.0)
    np.testing.assert_allclose(np.column_stack([lat, lon]), lat_lon, atol=1e-9)
    # About 60 x 40 m: 0.000796 deg of longitude and 0.00036 deg of latitude at 47.4 N.
    np.testing.assert_allclose(np.ptp(task.field_m, axis=0), [60.0, 40.0], atol=0.1)


# --- camera, defaults, local frame ------------------------------------------------------------


def test_sensor_camera_footprint_and_gsd_like_qgroundcontrol(tmp_path: Path) -> None:
    cam = "    camera: {sensor_width: 13.2, focal_length: 8.8, image_width: 5472}\n"
    field = "    field: [[0, 0], [60, 0], [60, 40], [0, 40]]\n"
    at_altitude = _survey(load_mission(_mission(
        tmp_path, field + "    altitude: 10\n" + cam + "    speed: 1.5\n", frame="local")))
    assert at_altitude.footprint_width_m == pytest.approx(15.0)  # 13.2 x 10 / 8.8
    assert at_altitude.gsd_cm_px == pytest.approx(15.0 / 5472 * 100)
    from_gsd = _survey(load_mission(_mission(
        tmp_path, field + "    gsd: 0.2\n" + cam + "    speed: 1.5\n", frame="local")))
    assert from_gsd.footprint_width_m == pytest.approx(0.2 / 100 * 5472)
    assert from_gsd.altitude_m == pytest.approx(0.2 / 100 * 5472 * 8.8 / 13.2)
    assert from_gsd.camera.sensor_width_mm == 13.2


def test_local_survey_defaults(tmp_path: Path) -> None:
    mission = load_mission(_mission(
        tmp_path, "    field: {polygon: [[0, 0], [32, 0], [32, 40], [0, 40], [0, 0]]}\n" + REST,
        frame="local"))
    task = _survey(mission)
    assert mission.origin is None and mission.frame == "local"
    np.testing.assert_array_equal(task.field_m, [[0, 0], [32, 0], [32, 40], [0, 40]])
    assert task.side_overlap == 0.2 and task.lane_heading_deg is None
    assert task.ceiling_m == 120.0 and task.max_accel_m_s2 == 0.5 and task.headland_m == 0.0
    assert mission.vehicles.footprint_width_m == 6.0  # the team's footprint is the camera's


def test_obstacles_point_and_polygon(tmp_path: Path) -> None:
    survey = ("    field: [[0, 0], [60, 0], [60, 40], [0, 40]]\n"
              "    obstacles:\n"
              "      - {at: [10, 20], height: 12, inflate: 3}\n"
              "      - {polygon: [[30, 10], [34, 10], [34, 14]], height: 4}\n" + REST)
    mission, warnings = load_mission_with_warnings(_mission(tmp_path, survey, frame="local"))
    first, second = _survey(mission).obstacles
    np.testing.assert_array_equal(first.outline_m, [[10, 20]])
    assert (first.height_m, first.inflate_m) == (12, 3)
    np.testing.assert_array_equal(second.outline_m, [[30, 10], [34, 10], [34, 14]])
    assert second.inflate_m == 2.0
    # The 12 m pole reaches above the 5 m survey altitude: a warning on its height's line.
    assert [str(w) for w in warnings] == [
        f"{tmp_path / 'm.yaml'}:16: task.survey.obstacles[0].height: obstacle 1 is 12.0 m "
        "tall, not below the survey altitude 5 m: the lanes must keep out of its outline "
        "inflated by 3.0 m"]


# --- warnings ---------------------------------------------------------------------------------


def test_survey_longer_than_the_battery_warns_with_the_estimate(tmp_path: Path) -> None:
    # 400 x 300 m, team width 3 x 6 x 0.8 = 14.4 m: 21 lanes; 120000 / 14.4 + 20 x 14.4 =
    # 8621 m at 1.5 m/s = 5748 s, plus 41 legs x 1.5 / 0.5 = 123 s: 5871 s > 1500 s.
    survey = "    field: [[0, 0], [400, 0], [400, 300], [0, 300]]\n" + REST
    path = _mission(tmp_path, survey, frame="local", endurance="  endurance: 1500\n")
    mission, warnings = load_mission_with_warnings(path)
    assert isinstance(mission.task, SurveyTask)
    assert [str(w) for w in warnings] == [
        f"{path}:10: vehicles.endurance: the survey needs about 5871 s of flight (8621 m in 21 "
        "lanes of 14.4 m at 1.5 m/s), more than vehicles.endurance 1500 s of one battery: plan "
        "a battery swap, add vehicles, fly faster or split the field"]
    # The same field with enough vehicles for one battery: no warning; load_mission is silent.
    quick = _mission(tmp_path, survey.replace("speed: 1.5", "speed: 1.9"), frame="local",
                     count=20, endurance="  endurance: 1500\n")
    assert load_mission_with_warnings(quick)[1] == []
    assert isinstance(load_mission(path).task, SurveyTask)


def test_default_endurance_is_1200_s(tmp_path: Path) -> None:
    survey = "    field: [[0, 0], [200, 0], [200, 300], [0, 300]]\n" + REST
    _, warnings = load_mission_with_warnings(_mission(tmp_path, survey, frame="local"))
    assert len(warnings) == 1
    assert warnings[0].key_path == "task.survey"
    assert "more than the default endurance 1200 s" in warnings[0].message


# --- the examples -----------------------------------------------------------------------------


def test_rectangular_plot_example() -> None:
    mission, warnings = load_mission_with_warnings(EXAMPLES / "rectangular-plot.yaml")
    task = _survey(mission)
    assert warnings == []
    assert mission.frame == "geodetic" and mission.vehicles.count == 3
    assert mission.origin is not None
    # Near PX4 SITL's origin (47.397742 N, 8.545594 E): within 100 m of it.
    e, n, _ = pymap3d.geodetic2enu(mission.origin.lat_deg, mission.origin.lon_deg, 488,
                                   47.397742, 8.545594, 488)
    assert np.hypot(e, n) < 100
    assert task.footprint_width_m == pytest.approx(7.5)
    import shapely

    assert shapely.Polygon(task.field_m).area == pytest.approx(2400, rel=1e-3)


def test_irregular_field_example() -> None:
    import shapely

    mission, warnings = load_mission_with_warnings(EXAMPLES / "irregular-field.yaml")
    task = _survey(mission)
    assert warnings == []
    field = shapely.Polygon(task.field_m)
    assert field.is_valid and field.convex_hull.area > field.area * 1.05  # non-convex
    assert len(task.exclusions_m) == 1 and len(task.obstacles) == 1
    pond = shapely.Polygon(task.exclusions_m[0])
    assert field.contains(pond)
    assert field.contains(shapely.Point(task.obstacles[0].outline_m[0]))
    assert task.lane_heading_deg is None  # auto


def test_paper_crop_field_survey() -> None:
    mission = load_mission(REPO / "missions" / "paper" / "sitl-crop-field-survey.yaml")
    task = _survey(mission)
    np.testing.assert_array_equal(task.field_m, [[0, 0], [32, 0], [32, 40], [0, 40]])
    team_width_m = mission.vehicles.count * task.footprint_width_m * (1 - task.side_overlap)
    assert team_width_m == pytest.approx(8.0)  # F(0) is the paper's 8 m wide strip
    assert (task.altitude_m, task.speed_m_s, task.lane_heading_deg) == (2.0, 1.0, 0.0)
    assert mission.vehicles.count == 3


def test_errors_name_the_imported_file(tmp_path: Path) -> None:
    (tmp_path / "bad.geojson").write_text("{not json")
    path = _mission(tmp_path, "    field: {file: bad.geojson}\n" + REST)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert str(info.value) == (f"{path}:14: task.survey.field.file: bad.geojson: not valid "
                               "JSON: Expecting property name enclosed in double quotes at line 1")


def test_check_says_where_the_field_is_and_how_it_is_flown(capsys) -> None:
    """`check` of a survey: the field's size and place, and altitude, footprint and GSD (the
    1-inch 13.2 mm sensor, 8.8 mm lens, 5472 px at 5 m: footprint 13.2 / 8.8 x 5 = 7.5 m,
    GSD 7.5 m / 5472 px = 0.137 cm/px, as QGroundControl's calculator gives)."""
    from gcs_swarm.cli import main

    repo = Path(__file__).resolve().parents[2]
    assert main(["check", str(repo / "missions/examples/rectangular-plot.yaml")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[1].startswith("  field: 0.24 ha, centred at 47.3982")
    assert out[2] == ("  flight: 5 m above the field, footprint 7.5 m, GSD 0.14 cm/px, 20% "
                      "side overlap, 1.5 m/s")
