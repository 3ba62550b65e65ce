"""`gcs-swarm fly` of the example surveys on the built-in simulator (sped up), issue 5
acceptance: from trajectory.csv and the camera footprint, >= 99.5 % of the field minus
exclusions is covered, no uncovered gap is wider than 0.5 m, no vehicle flies over an
exclusion zone or an obstacle's inflated outline once the team has joined F(0); the same with a
vehicle killed mid-survey (the rest of the field re-planned for the two left)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from survey_checks import EXAMPLES, check_survey_flight, with_failure
from test_fly_helpers import fly_args, free_port_bases, read_summary

from gcs_swarm.fly import run_fly
from gcs_swarm.mission.loader import load_mission

pytestmark = pytest.mark.integration

#: the built-in simulator runs in lockstep: as fast as possible, same flight as at 1x
SPEED = "max"
ALTITUDE_TOL_M = 0.5


def _fly(mission_path: Path, out: Path) -> dict:
    mission = load_mission(mission_path)
    code = run_fly(fly_args(mission_path, out, speed=SPEED,
                            sim_ports=free_port_bases(mission.vehicles.count)))
    summary = read_summary(out)
    assert code == 0, "\n".join(summary["events"])
    assert summary["completed"] is True
    assert summary["min_separation_flight_m"] >= mission.control.repulsion_distance_m
    return summary


@pytest.mark.parametrize("name", ["rectangular-plot", "irregular-field"])
def test_fly_example_survey_covers_the_field_safely(name, tmp_path) -> None:
    mission = EXAMPLES / f"{name}.yaml"
    summary = _fly(mission, tmp_path / "out")
    result = check_survey_flight(mission, tmp_path / "out", summary, ALTITUDE_TOL_M)
    if name == "rectangular-plot":  # heading: 75 in the file: the lanes', commanded as yaw
        assert summary["headings_deg"] == [75.0]
        _assert_yaw_on_the_wire(tmp_path / "out", summary, 75.0)
    _assert_no_wide_gap(name, result)


def _assert_no_wide_gap(name: str, result: dict) -> None:
    # issue 5: no uncovered gap wider than 0.5 m; the irregular field's acute corners too
    # (issue 16: lanes run on until F has swept their strip's far corner)
    assert result["gap_m"] <= 0.5, (name, result)


def _assert_yaw_on_the_wire(out: Path, summary: dict, heading_deg: float) -> None:
    """Every SET_POSITION_TARGET_LOCAL_NED of the task carries the heading as yaw (NED rad,
    0 north, + clockwise: the compass heading; the vehicles' frames are within metres of the
    mission origin, so their north is the mission's to well under 1e-4 rad)."""
    from pymavlink import mavutil

    events = summary["events"]
    start = next(float(e.split()[0]) for e in events if e.endswith("phase run"))
    end = next(float(e.split()[0]) for e in events if e.endswith("phase end"))
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    yaws = []
    while (m := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        if start <= m.time_boot_ms / 1000.0 <= end:
            assert m.type_mask & 0x400 == 0  # yaw not ignored
            yaws.append(m.yaw)
    assert yaws and np.allclose(yaws, np.radians(heading_deg), atol=1e-4)


def test_fly_irregular_field_with_a_vehicle_killed_replans_and_covers(tmp_path) -> None:
    mission = with_failure("irregular-field", tmp_path, vehicle=2, kill_at_s=150.0)
    summary = _fly(mission, tmp_path / "out")
    assert summary["vehicles_dropped"] == [2]
    assert any("re-planned for 2 vehicles" in e for e in summary["events"])
    (replan,) = summary["survey_replans"]
    assert replan["vehicles"] == 2
    # asked for as the loss was detected (3 s link timeout), ready once the worker answered
    assert 150.0 < replan["requested_task_s"] <= replan["ready_task_s"] < 200.0
    result = check_survey_flight(mission, tmp_path / "out", summary, ALTITUDE_TOL_M)
    _assert_no_wide_gap("irregular-field", result)
