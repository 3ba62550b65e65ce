"""`gcs-swarm plan`: plan.png, plan.geojson and the summary from a survey mission."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pymap3d
import pytest
import shapely
from rich.console import Console

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.domain import (
    ControlConfig,
    Mission,
    Obstacle,
    Origin,
    PathTask,
    SurveyTask,
    VehicleTeam,
)
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.survey.mission_plan import plan_for_mission
from gcs_swarm.survey.plan_command import SITL_ORIGIN, plan_geojson, plan_mission, run_plan

FIELD = np.array([[0, 0], [80, 0], [80, 50], [40, 70], [0, 50]], float)
POND = np.array([[20, 15], [35, 15], [35, 30], [20, 30]], float)


def survey_mission(origin: Origin | None, task: object = None) -> Mission:
    """A survey mission built directly (the fixture the YAML loader would produce)."""
    task = task or SurveyTask(
        field_m=FIELD, altitude_m=30.0, footprint_width_m=12.0, side_overlap=0.25,
        speed_m_s=4.0, exclusions_m=(POND,),
        obstacles=(Obstacle(np.array([[60.0, 40.0]]), 15.0, 3.0),))
    team = VehicleTeam(count=3, initial_positions_m=np.array([[-5, -5, 0], [0, -5, 0],
                                                             [5, -5, 0]], float),
                       max_speed_m_s=8.0, sensing_range_m=10.0, comm_range_m=100.0)
    return Mission(name="plot-7", source="plot-7.yaml", frame="geodetic" if origin else "local",
                   vehicles=team, control=ControlConfig("bounded", (1.0, 1.0, 1.0)),
                   task=task, duration_s=600.0, origin=origin)  # type: ignore[arg-type]


@pytest.mark.parametrize("origin", [Origin(47.3980, 8.5460, 490.0), None])
def test_plan_writes_png_geojson_and_summary(tmp_path: Path, origin: Origin | None) -> None:
    console = Console(record=True, width=200)
    assert plan_mission(survey_mission(origin), str(tmp_path), console) == 0
    png = (tmp_path / "plan.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    doc = json.loads((tmp_path / "plan.geojson").read_text())
    assert doc["type"] == "FeatureCollection"
    roles = [f["properties"]["role"] for f in doc["features"]]
    assert sorted(set(roles)) == ["exclusion", "field", "obstacle", "path"]
    props = doc["properties"]
    assert props["footprint_width_m"] == 12.0 and props["altitude_m"] == 30.0
    used = origin or SITL_ORIGIN
    assert props["origin"] == {"lat": used.lat_deg, "lon": used.lon_deg, "alt": used.alt_m}
    assert ("PX4 SITL" in props["origin_source"]) == (origin is None)
    field = next(f for f in doc["features"] if f["properties"]["role"] == "field")
    ring = np.array(field["geometry"]["coordinates"][0])
    assert ring.shape == (6, 2) and np.allclose(ring[0], ring[-1])
    # the field's second vertex is 80 m east of the origin: back to ENU through pymap3d
    e, n, _ = pymap3d.geodetic2enu(ring[1][1], ring[1][0], used.alt_m, used.lat_deg,
                                   used.lon_deg, used.alt_m)
    assert (e, n) == pytest.approx((80.0, 0.0), abs=1e-3)
    path = next(f for f in doc["features"] if f["properties"]["role"] == "path")
    assert path["geometry"]["type"] == "LineString"
    alts = np.array(path["geometry"]["coordinates"])[:, 2]
    assert alts == pytest.approx(np.full(len(alts), used.alt_m + 30.0), abs=1e-3)
    text = console.export_text()
    for word in ("field area", "lanes", "path length", "duration", "Wh of a 74 Wh pack"):
        assert word in text
    # the lanes pass beside the pond: no detour, no split, and no keep-outs line
    plan = plan_for_mission(survey_mission(origin))
    assert (props["detour_count"], props["keep_outs_split"]) == (plan.detour_count,
                                                                  plan.holes_split) == (0, 0)
    assert "keep-outs" not in text


@pytest.mark.parametrize(("zone", "words"), [
    # (test_keep_outs: a 40 x 30 m zone is detoured round, an 80 x 80 m one split round)
    (np.array([[80, 35], [120, 35], [120, 65], [80, 65]], float),
     "keep-outs         1 detour on the lanes, the field split round 0 keep-outs inside it"),
    (np.array([[10, 10], [90, 10], [90, 90], [10, 90]], float),
     "keep-outs         0 detours on the lanes, the field split round 1 keep-out inside it"),
])
def test_the_summary_says_how_the_keep_outs_inside_the_field_were_passed(
        tmp_path: Path, zone: np.ndarray, words: str) -> None:
    x1 = 200.0 if zone[0, 0] == 80 else 100.0
    task = SurveyTask(field_m=np.array([[0, 0], [x1, 0], [x1, 100], [0, 100]], float),
                      altitude_m=12.0, footprint_width_m=20.0 / 3, side_overlap=0.0,
                      speed_m_s=3.0, exclusions_m=(zone,), lane_heading_deg=90.0)
    console = Console(record=True, width=200)
    assert plan_mission(survey_mission(None, task), str(tmp_path), console) == 0
    assert words in console.export_text()
    props = json.loads((tmp_path / "plan.geojson").read_text())["properties"]
    assert (props["detour_count"], props["keep_outs_split"]) == (
        (1, 0) if "1 detour" in words else (0, 1))


def test_plan_rejects_a_non_survey_task(tmp_path: Path) -> None:
    path_task = PathTask(np.array([[0, 0, 2], [8, 0, 2], [8, 2, 2]], float),
                         np.array([[0, 0, 2], [0, 10, 2]], float), 1.0)
    with pytest.raises(MissionError, match="survey"):
        plan_mission(survey_mission(None, path_task), str(tmp_path), Console(quiet=True))


def test_run_plan_bad_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nframe: local\n")
    assert run_plan(str(bad), str(tmp_path / "out"), quiet=True) == 2
    assert "bad.yaml" in capsys.readouterr().err
    assert not (tmp_path / "out" / "plan.png").exists()


def _lonlat_parts(geometry: dict) -> list[np.ndarray]:
    if geometry["type"] == "MultiPolygon":
        return [np.array(poly[0]) for poly in geometry["coordinates"]]
    return [np.array(line) for line in geometry["coordinates"]]


def test_geojson_is_split_at_the_antimeridian(tmp_path: Path) -> None:
    # issue 16: a field across longitude 180 (Fiji, Taveuni) was drawn round the globe
    origin = Origin(-16.8, 179.9995, 10.0)  # the 80 m field ends 0.00025 deg past 180
    doc = plan_geojson(survey_mission(origin), plan_for_mission(survey_mission(origin)))
    field = next(f for f in doc["features"] if f["properties"]["role"] == "field")
    path = next(f for f in doc["features"] if f["properties"]["role"] == "path")
    assert field["geometry"]["type"] == "MultiPolygon"
    assert path["geometry"]["type"] == "MultiLineString"
    for geometry in (field["geometry"], path["geometry"]):
        parts = _lonlat_parts(geometry)
        sides = set()
        for part in parts:  # RFC 7946 3.1.9: each part on one side, no jump over 180
            lon = part[:, 0]
            assert np.all(np.abs(lon) <= 180.0)
            assert np.all(lon >= 179.0) or np.all(lon <= -179.0)
            sides.add(bool(lon[0] > 0))
        assert sides == {True, False}
    # the parts, back in the mission frame, are the field again (m^2; the 1e-9 deg rounding
    # of the coordinates is ~0.1 mm)
    area = 0.0
    for ring in _lonlat_parts(field["geometry"]):
        e, n, _ = pymap3d.geodetic2enu(ring[:, 1], ring[:, 0], np.full(len(ring), 10.0),
                                       origin.lat_deg, origin.lon_deg, origin.alt_m)
        part = shapely.Polygon(np.column_stack([e, n]))
        assert part.exterior.is_ccw  # RFC 7946 3.1.6
        area += part.area
    assert area == pytest.approx(shapely.Polygon(FIELD).area, rel=1e-5)


def test_geojson_origin_source_says_where_the_origin_came_from(tmp_path: Path) -> None:
    mission = tmp_path / "m.yaml"
    mission.write_text("""\
name: no-origin
frame: geodetic
duration: 300
vehicles:
  {count: 1, initial_positions: [[0, -5, 0]], max_speed: 3.5, sensing_range: 2.0,
   comm_range: 20.0}
control:
  {law: repulsive, gains: [2, 2, 2], repulsion: {gains: [1, 1, 1], distance: 0.5}}
task:
  survey:
    field: [[47.3978, 8.5457], [47.3978, 8.5465], [47.39816, 8.5465], [47.39816, 8.5457]]
    altitude: 5
    camera: {footprint: 6.0}
    speed: 1.5
""")
    loaded = load_mission(str(mission))
    assert loaded.origin is not None and loaded.origin.source == "field"
    doc = plan_geojson(loaded, plan_for_mission(loaded))
    assert doc["properties"]["origin_source"] == "the field's first vertex (no origin in the " \
                                                "mission)"
    given = plan_geojson(survey_mission(Origin(47.398, 8.546, 490.0)),
                         plan_for_mission(survey_mission(Origin(47.398, 8.546, 490.0))))
    assert given["properties"]["origin_source"] == "mission"
