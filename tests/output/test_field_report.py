"""Coverage report of a survey run: summary.json fields, PNGs, a self-contained report.html,
and attitude/thrust read back from a tlog."""

from __future__ import annotations

import base64
import json
import math
import re
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcs_swarm.mavlink import Packer, TlogWriter
from gcs_swarm.mission.domain import Mission, SurveyTask
from gcs_swarm.mission.loader import load_mission
from gcs_swarm.output.metrics import Track
from gcs_swarm.output.report import summarise, write_field_report, write_outputs
from gcs_swarm.output.tlog_reader import read_flight_attitude
from gcs_swarm.task_motion import motion_for

ROOT = Path(__file__).resolve().parents[2]
SURVEY = ROOT / "missions/paper/sitl-crop-field-survey.yaml"
BARRIER = ROOT / "missions/paper/case1-barrier-linear.yaml"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def lawnmower_track(task: SurveyTask, n: int) -> Track:
    """n vehicles side by side sweeping the field's bounding box north/south, lanes one
    footprint apart, 1 m/s, 1 s samples."""
    lo, hi = task.field_m.min(axis=0), task.field_m.max(axis=0)
    w = task.footprint_width_m
    lanes_x = np.arange(lo[0] + w / 2, hi[0] + w / 2, w)
    corners: list[list[float]] = []
    for k, x0 in enumerate(lanes_x[::n]):
        ys = (lo[1], hi[1]) if k % 2 == 0 else (hi[1], lo[1])
        corners += [[x0, ys[0]], [x0, ys[1]]]
    legs = [np.linspace(a, b, max(2, int(np.linalg.norm(np.subtract(b, a)))), endpoint=False)
            for a, b in pairwise(corners)]
    centre = np.vstack([*legs, corners[-1:]])
    pos = np.zeros((len(centre), n, 3))
    for i in range(n):
        pos[:, i, :2] = centre + np.array([i * w, 0.0])
    pos[:, :, 2] = task.altitude_m
    vel = np.gradient(pos, axis=0)
    return Track(np.arange(len(centre), dtype=float), pos, vel,
                 np.ones((len(centre), n), dtype=bool))


def survey_run() -> tuple[Mission, Track, dict[str, Any]]:
    mission = load_mission(SURVEY)
    assert isinstance(mission.task, SurveyTask)
    n = mission.vehicles.count
    track = lawnmower_track(mission.task, n)
    summary = summarise(mission, motion_for(mission.task, n), track, track.pos_m[-1],
                        completed=True)
    return mission, track, summary


def write_tlog(path: Path, n: int) -> None:
    """ATTITUDE from every vehicle; ATTITUDE_TARGET from vehicle 1 and a coordinator
    SET_ATTITUDE_TARGET to the others (as in an attitude-setpoint flight)."""
    gcs = Packer(245, 190)
    vehicles = [Packer(i + 1, 1) for i in range(n)]
    with TlogWriter(path) as tlog:
        for k in range(20):
            t_ms = 1000 + 100 * k
            now = 1.7e9 + k * 0.1
            for i, v in enumerate(vehicles):
                roll, pitch, yaw = 0.01 * k, -0.02 * k * (i + 1), 0.5 + i
                tlog.write(v.pack(v.mav.attitude_encode(t_ms, roll, pitch, yaw, 0, 0, 0)), now)
                if i == 0:
                    msg = v.mav.attitude_target_encode(t_ms, 0, [1, 0, 0, 0], 0, 0, 0,
                                                       0.5 + 0.01 * k)
                    tlog.write(v.pack(msg), now)
                else:
                    msg = gcs.mav.set_attitude_target_encode(t_ms, i + 1, 1, 0, [1, 0, 0, 0],
                                                             0, 0, 0, 0.6)
                    tlog.write(gcs.pack(msg), now)


def test_summary_has_widest_gap_and_distance_per_vehicle() -> None:
    _, track, summary = survey_run()
    # 3 x 4 m footprints side by side over a 32 x 40 m field: full cover, no gap.
    assert summary["coverage_fraction"] == pytest.approx(1.0)
    assert summary["widest_gap_m"] == 0.0
    steps = np.linalg.norm(np.diff(track.pos_m, axis=0), axis=2).sum(axis=0)
    assert summary["distance_flown_m"] == {str(i + 1): pytest.approx(steps[i]) for i in range(3)}
    # The lanes: 32 m / (3 x footprint) passes of 40 m plus the steps across.
    assert 100.0 < steps[0] < 200.0


def test_missing_lane_is_a_gap_in_summary() -> None:
    mission, track, _ = survey_run()
    alive = track.alive.copy()
    alive[:, 1] = False  # vehicle 2 never flew: its lanes are gaps one footprint wide
    broken = Track(track.t_s, track.pos_m, track.vel_m_s, alive)
    summary = summarise(mission, motion_for(mission.task, 3), broken, track.pos_m[-1],
                        completed=False)
    w = mission.task.footprint_width_m  # type: ignore[union-attr]
    assert abs(summary["widest_gap_m"] - w) <= 0.25
    assert summary["distance_flown_m"]["2"] == 0.0
    assert summary["coverage_fraction"] < 0.8


def images_of(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', page)]


def assert_self_contained(page: str) -> None:
    assert "http" not in page
    assert page.count('src="') == page.count('src="data:image/png;base64,')
    assert "<link" not in page and "<script" not in page


def test_simulate_report_is_self_contained_and_says_no_attitude(tmp_path: Path) -> None:
    mission, track, summary = survey_run()
    files = write_outputs(tmp_path, mission, motion_for(mission.task, 3), track, summary)
    names = {f.name for f in files}
    assert {"coverage_map.png", "positions.png", "paths_3d.png", "paths_2d.png", "speeds.png",
            "report.html"} <= names
    assert "attitude.png" not in names and "thrust.png" not in names
    page = (tmp_path / "report.html").read_text()
    assert_self_contained(page)
    images = images_of(page)
    assert len(images) == 5
    assert all(img.startswith(PNG_MAGIC) and len(img) > 5_000 for img in images)
    assert (tmp_path / "coverage_map.png").read_bytes() in images
    assert "No attitude or thrust figures" in page
    assert "coverage_fraction" in page and "widest_gap_m" in page
    for d in summary["distance_flown_m"].values():
        assert f"{d:.4g}" in page
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["widest_gap_m"] == 0.0 and set(on_disk["distance_flown_m"]) == {"1", "2", "3"}


def test_tlog_reader_extracts_attitude_and_thrust(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    write_tlog(path, 3)
    flight = read_flight_attitude(path)
    assert sorted(flight.attitude) == [1, 2, 3]  # the coordinator (245) sends no ATTITUDE
    s2 = flight.attitude[2]
    assert s2.t_s == pytest.approx(1.0 + 0.1 * np.arange(20))
    assert s2.roll_rad == pytest.approx(0.01 * np.arange(20), abs=1e-6)
    assert s2.pitch_rad == pytest.approx(-0.04 * np.arange(20), abs=1e-6)
    assert s2.yaw_rad == pytest.approx(np.full(20, 1.5), abs=1e-6)
    assert sorted(flight.thrust) == [1, 2, 3]
    assert flight.thrust[1].source == "ATTITUDE_TARGET"
    assert flight.thrust[1].thrust == pytest.approx(0.5 + 0.01 * np.arange(20), abs=1e-6)
    assert flight.thrust[3].source == "SET_ATTITUDE_TARGET"
    assert flight.thrust[3].thrust == pytest.approx(np.full(20, 0.6), abs=1e-6)


def test_tlog_reader_reads_other_layouts_as_mavutil_does(tmp_path: Path) -> None:
    """A tlog whose records are not one packet each (here: junk bytes between records, as a
    damaged or foreign log may have) is read with pymavlink's reader: the same series."""
    path = tmp_path / "flight.tlog"
    write_tlog(path, 3)
    raw = path.read_bytes()
    damaged = tmp_path / "damaged.tlog"
    damaged.write_bytes(raw[:4000] + b"\x00\x11\x22" + raw[4000:])
    ours, theirs = read_flight_attitude(path), read_flight_attitude(damaged)
    assert sorted(theirs.attitude) == sorted(ours.attitude) == [1, 2, 3]
    for sys_id, series in ours.attitude.items():
        other = theirs.attitude[sys_id]
        assert len(other.t_s) >= len(series.t_s) - 1  # at most the record the junk hit
        assert set(other.t_s) <= set(series.t_s)
    assert {k: v.source for k, v in theirs.thrust.items()} == {
        k: v.source for k, v in ours.thrust.items()}


def test_fly_report_adds_attitude_and_thrust_from_tlog(tmp_path: Path) -> None:
    mission, track, summary = survey_run()
    write_tlog(tmp_path / "flight.tlog", 3)
    files = write_outputs(tmp_path, mission, motion_for(mission.task, 3), track, summary,
                          tlog_path=tmp_path / "flight.tlog")
    assert {"attitude.png", "thrust.png"} <= {f.name for f in files}
    page = (tmp_path / "report.html").read_text()
    assert_self_contained(page)
    assert len(images_of(page)) == 7
    assert "No attitude" not in page and "No thrust" not in page


def test_no_field_no_report(tmp_path: Path) -> None:
    mission = load_mission(BARRIER)
    n = mission.vehicles.count
    pos = np.zeros((3, n, 3))
    track = Track(np.arange(3.0), pos, pos, np.ones((3, n), dtype=bool))
    assert write_field_report(tmp_path, mission, track, {"mission": mission.name}) == []
    assert not (tmp_path / "report.html").exists()
    summary = summarise(mission, motion_for(mission.task, n), track, pos[-1], completed=True)
    assert "widest_gap_m" not in summary and "distance_flown_m" not in summary
    assert math.isfinite(summary["coverage_fraction"])
